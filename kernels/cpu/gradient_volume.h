#pragma once
/// @file gradient_volume.h
/// The CPU backend's gradient volume for shaded frames (host only; PERF_NOTES.md, third session).
///
/// Per voxel, four int16 lanes {Dx, Dy, Dz, v}: D_a the full central difference
/// v(i + e_a) − v(i − e_a) with the neighbours clamped to the volume (clamp-extended faces), v the
/// value. Trilinear interpolation of ½·D is the 6-point central difference ½·(S(p + e_a) −
/// S(p − e_a)) of the trilinear field S with its taps clamped to the box, for every p in the box
/// (per axis: in the interior both are the interpolated voxel differences; in the first and last
/// cell the clamped tap is the face voxel on both sides, e.g. ½·(lerp(v1, v2, f) − v0) =
/// lerp(½(v1 − v0), ½(v2 − v0), f)). So GradientSampler::centralDifference gives the value
/// TrilinearSampler::centralDifference gives, up to the rounding of the float lerps' order, and
/// one 8-byte tap per corner replaces the 32 voxel fetches (48 near faces) of the fused path.
///
/// @warning Only for int16 volumes whose value span max − min is at most 32767 (every D then fits
/// in int16 exactly: CT in HU does); GradientVolume::fits says. 8 bytes a voxel.

#include <array>
#include <cstdint>
#include <cstring>
#include <vector>

#include "vx/core/math.h"
#include "vx/kernels/samplers.h"
#include "vx/volume/volume_view.h"

#if defined(__SSE2__) || defined(_M_X64)
#include <emmintrin.h>
#define VX_GRADIENT_SSE2 1
#endif

namespace vx {

class ThreadPool;

/// The interleaved {Dx, Dy, Dz, v} volume of one int16 volume.
class GradientVolume {
public:
    /// Whether a volume of values in [lo, hi] fits (every difference representable in int16).
    static bool fits(double lo, double hi) { return hi - lo <= 32767.0; }

    GradientVolume() = default;
    /// Builds it from `v` (int16, fits()), slices in parallel on `pool` (nullptr: this thread).
    GradientVolume(const VolumeView<std::int16_t>& v, ThreadPool* pool);

    const std::int16_t* data() const { return mData.data(); }
    bool empty() const { return mData.empty(); }
    std::size_t sizeBytes() const { return mData.size() * sizeof(std::int16_t); }
    int nx = 0, ny = 0, nz = 0;

private:
    std::vector<std::int16_t> mData;  ///< 4 lanes a voxel, x fastest, then y, then z
};

/// TrilinearSampler for int16 volumes whose central differences come from a GradientVolume
/// (shading.h takes centralDifference when a sampler has it). Values are the base sampler's, from
/// the int16 volume: taking them from the fourth lane instead (so that a sample's gradient taps hit
/// the lines its value fetch loaded) was measured 4–7 % slower (PERF_NOTES.md, third session).
template <class Real>
struct GradientSampler : TrilinearSampler<std::int16_t, Real> {
    const std::int16_t* grad = nullptr;  ///< GradientVolume::data() of the same volume

#if defined(VX_GRADIENT_SSE2)
    /// The four lanes {Dx, Dy, Dz, v} interpolated trilinearly at p (clamped as the base sampler
    /// clamps), float, x-lerps first, then y, then z. Needs sx == 1 (the corner pair (x, x + 1)
    /// of a row is then 16 contiguous bytes).
    VX_ALWAYS_INLINE std::array<float, 4> lanes(const Vec3<float>& p) const {
        int i0[3];
        float f[3];
        for (int a = 0; a < 3; ++a) {
            const float c = vxClamp(p[a], 0.0f, this->hi[a]);
            int i = int(c);
            if (i > this->last[a]) i = this->last[a];
            i0[a] = i;
            f[a] = c - float(i);
        }
        const std::int16_t* b =
            grad + 4 * ((std::int64_t(i0[2]) * this->vol.ny + i0[1]) * this->vol.nx + i0[0]);
        const std::int64_t ty = 4 * this->sy, tz = 4 * this->sz;
        auto row = [&](std::int64_t o) {
            const __m128i q = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + o));
            const __m128 lo = _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpacklo_epi16(q, q), 16));
            const __m128 up = _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpackhi_epi16(q, q), 16));
            return _mm_add_ps(lo, _mm_mul_ps(_mm_sub_ps(up, lo), _mm_set1_ps(f[0])));
        };
        const __m128 c00 = row(0), c10 = row(ty), c01 = row(tz), c11 = row(tz + ty);
        const __m128 fy = _mm_set1_ps(f[1]);
        const __m128 c0 = _mm_add_ps(c00, _mm_mul_ps(_mm_sub_ps(c10, c00), fy));
        const __m128 c1 = _mm_add_ps(c01, _mm_mul_ps(_mm_sub_ps(c11, c01), fy));
        const __m128 g = _mm_add_ps(c0, _mm_mul_ps(_mm_sub_ps(c1, c0), _mm_set1_ps(f[2])));
        alignas(16) std::array<float, 4> out;
        _mm_store_ps(out.data(), g);
        return out;
    }
#endif

    /// ½·trilinear(D) at p clamped to the box: the central difference (see the file's note).
    VX_ALWAYS_INLINE Vec3<Real> centralDifference(const Vec3<Real>& p) const {
        int i0[3];
        Real f[3];
        for (int a = 0; a < 3; ++a) {
            const Real c = vxClamp(p[a], Real(0), this->hi[a]);
            int i = int(c);
            if (i > this->last[a]) i = this->last[a];
            i0[a] = i;
            f[a] = c - Real(i);
        }
        const std::int64_t base =
            (std::int64_t(i0[2]) * this->vol.ny + i0[1]) * this->vol.nx + i0[0];
        const std::int16_t* b = grad + 4 * base;
        const std::int64_t tx = 4 * this->sx, ty = 4 * this->sy, tz = 4 * this->sz;  // tap strides
#if defined(VX_GRADIENT_SSE2)
        if constexpr (std::is_same_v<Real, float>) {
            if (tx == 4) {
                const std::array<float, 4> g = lanes(p);
                return Vec3<Real>{g[0] * 0.5f, g[1] * 0.5f, g[2] * 0.5f};
            }
        }
#endif
        Real g[3];
        for (int a = 0; a < 3; ++a) {
            auto at = [&](std::int64_t o) { return Real(b[o + a]); };
            const Real c00 = at(0) + (at(tx) - at(0)) * f[0];
            const Real c10 = at(ty) + (at(ty + tx) - at(ty)) * f[0];
            const Real c01 = at(tz) + (at(tz + tx) - at(tz)) * f[0];
            const Real c11 = at(tz + ty) + (at(tz + ty + tx) - at(tz + ty)) * f[0];
            const Real c0 = c00 + (c10 - c00) * f[1];
            const Real c1 = c01 + (c11 - c01) * f[1];
            g[a] = (c0 + (c1 - c0) * f[2]) * Real(0.5);
        }
        return Vec3<Real>{g[0], g[1], g[2]};
    }
};

}  // namespace vx
