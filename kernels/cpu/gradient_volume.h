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
/// lerp(½(v1 − v0), ½(v2 − v0), f)). CpuGradientSampler::centralDifference uses it in the
/// interior, where it reproduces TrilinearSampler::centralDifference bit for bit (the same
/// differences and lerps), one 8-byte tap per corner replacing the 32 voxel fetches of the fused
/// path; near faces it takes the base's six taps (so the clamp-extended faces are for
/// completeness: tests hold the whole volume to the on-the-fly differences).
///
/// @warning Only for int16 volumes whose value span max − min is at most 32767 (every D then fits
/// in int16 exactly: CT in HU does); CpuGradientVolume::fits says. 8 bytes a voxel.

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

/// The interleaved {Dx, Dy, Dz, v} volume of one int16 volume. (Cpu: the CUDA backend has its own
/// GradientVolume, kernels/cuda/device_textures.h, and both link into one program.)
class CpuGradientVolume {
public:
    /// Whether a volume of values in [lo, hi] fits (every difference representable in int16).
    static bool fits(double lo, double hi) { return hi - lo <= 32767.0; }

    CpuGradientVolume() = default;
    /// Builds it from `v` (int16, fits()), slices in parallel on `pool` (nullptr: this thread).
    CpuGradientVolume(const VolumeView<std::int16_t>& v, ThreadPool* pool);

    const std::int16_t* data() const { return mData.data(); }
    bool empty() const { return mData.empty(); }
    std::size_t sizeBytes() const { return mData.size() * sizeof(std::int16_t); }
    int nx = 0, ny = 0, nz = 0;

private:
    std::vector<std::int16_t> mData;  ///< 4 lanes a voxel, x fastest, then y, then z
};

/// TrilinearSampler for int16 volumes whose central differences come from a CpuGradientVolume
/// (shading.h takes centralDifference when a sampler has it). Values are the base sampler's, from
/// the int16 volume: taking them from the fourth lane instead (so that a sample's gradient taps hit
/// the lines its value fetch loaded) was measured 4–7 % slower (PERF_NOTES.md, third session).
template <class Real>
struct CpuGradientSampler : TrilinearSampler<std::int16_t, Real> {
    using Base = TrilinearSampler<std::int16_t, Real>;
    const std::int16_t* grad = nullptr;  ///< CpuGradientVolume::data() of the same volume

    /// TrilinearSampler::centralDifference, bit for bit: where it interpolates voxel differences
    /// (the interior) the same differences (exact in int16 and in float) go through the same
    /// lerps in the same order per component — x, y, z for the x component; y, x, z for y;
    /// z, x, y for z — four lanes at a time, from 4 × 16-byte loads instead of 32 voxel fetches
    /// and 24 subtractions; near faces, and for double or without SSE2, it is the base's.
    VX_ALWAYS_INLINE Vec3<Real> centralDifference(const Vec3<Real>& p) const {
#if defined(VX_GRADIENT_SSE2)
        if constexpr (std::is_same_v<Real, float>) {
            const Real* in = this->inner;
            if (p.x >= 1.0f && p.y >= 1.0f && p.z >= 1.0f && p.x < in[0] && p.y < in[1] &&
                p.z < in[2]) {  // the base's interior test; inside, sx == 1
                const int ix = int(p.x), iy = int(p.y), iz = int(p.z);
                const __m128 fx = _mm_set1_ps(p.x - float(ix));
                const __m128 fy = _mm_set1_ps(p.y - float(iy));
                const __m128 fz = _mm_set1_ps(p.z - float(iz));
                const std::int16_t* b =
                    grad + 4 * ((std::int64_t(iz) * this->vol.ny + iy) * this->vol.nx + ix);
                const std::int64_t ty = 4 * this->sy, tz = 4 * this->sz;
                // Corner c[x][y][z] of the cell, lanes {Dx, Dy, Dz, v} as float.
                __m128 c[2][2][2];
                auto row = [&](std::int64_t o, int y, int z) {
                    const __m128i q = _mm_loadu_si128(reinterpret_cast<const __m128i*>(b + o));
                    c[0][y][z] = _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpacklo_epi16(q, q), 16));
                    c[1][y][z] = _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpackhi_epi16(q, q), 16));
                };
                row(0, 0, 0);
                row(ty, 1, 0);
                row(tz, 0, 1);
                row(ty + tz, 1, 1);
                auto lerp = [](__m128 a, __m128 e, __m128 f) {
                    return _mm_add_ps(a, _mm_mul_ps(_mm_sub_ps(e, a), f));
                };
                // x: along x, then y, then z (lane 0).
                const __m128 gx = lerp(
                    lerp(lerp(c[0][0][0], c[1][0][0], fx), lerp(c[0][1][0], c[1][1][0], fx), fy),
                    lerp(lerp(c[0][0][1], c[1][0][1], fx), lerp(c[0][1][1], c[1][1][1], fx), fy),
                    fz);
                // y: along y, then x, then z (lane 1).
                const __m128 gy = lerp(
                    lerp(lerp(c[0][0][0], c[0][1][0], fy), lerp(c[1][0][0], c[1][1][0], fy), fx),
                    lerp(lerp(c[0][0][1], c[0][1][1], fy), lerp(c[1][0][1], c[1][1][1], fy), fx),
                    fz);
                // z: along z, then x, then y (lane 2).
                const __m128 gz = lerp(
                    lerp(lerp(c[0][0][0], c[0][0][1], fz), lerp(c[1][0][0], c[1][0][1], fz), fx),
                    lerp(lerp(c[0][1][0], c[0][1][1], fz), lerp(c[1][1][0], c[1][1][1], fz), fx),
                    fy);
                alignas(16) float ox[4], oy[4], oz[4];
                _mm_store_ps(ox, gx);
                _mm_store_ps(oy, gy);
                _mm_store_ps(oz, gz);
                return Vec3<Real>{ox[0] * 0.5f, oy[1] * 0.5f, oz[2] * 0.5f};
            }
        }
#endif
        return Base::centralDifference(p);
    }
};

}  // namespace vx
