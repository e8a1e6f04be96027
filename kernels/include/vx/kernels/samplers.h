#pragma once
/// @file samplers.h
/// Software trilinear sampling, exact and shared by CPU and GPU (STYLE.md G8). `Real` selects the
/// arithmetic: float for serving, double for the float64 reference.

#include <cstdint>
#include <cstring>
#include <type_traits>

#include "vx/core/hostdev.h"
#include "vx/core/math.h"
#include "vx/tf/tf_lut.h"  // VX_ALWAYS_INLINE
#include "vx/volume/volume_view.h"

// Plain host code (not nvcc's passes) vectorises the int16 float trilinear lerps with SSE2, the
// x86-64 baseline; the operations and their order are the scalar path's, so the value is the same
// bit for bit.
#if !defined(__CUDACC__) && (defined(__SSE2__) || defined(_M_X64))
#include <emmintrin.h>
#define VX_SAMPLER_SSE2 1
#endif

namespace vx {

#if defined(VX_SAMPLER_SSE2)
namespace detail {
/// The trilinear value of the cell at b (strides 1, sy, sz; weights f) of an int16 volume, with
/// the scalar path's lerps four and two at a time.
VX_ALWAYS_INLINE inline float trilinearInt16Sse2(const std::int16_t* b, std::int64_t sy, std::int64_t sz,
                                const float* f) {
    std::int32_t p00, p10, p01, p11;  // the voxel pairs (x, x + 1) of the cell's four rows
    std::memcpy(&p00, b, sizeof p00);
    std::memcpy(&p10, b + sy, sizeof p10);
    std::memcpy(&p01, b + sz, sizeof p01);
    std::memcpy(&p11, b + sz + sy, sizeof p11);
    const __m128i q = _mm_setr_epi32(p00, p10, p01, p11);
    // Sign-extended to int32, then float: {c000 c100 c010 c110} and {c001 c101 c011 c111}.
    const __m128 lo = _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpacklo_epi16(q, q), 16));
    const __m128 hi = _mm_cvtepi32_ps(_mm_srai_epi32(_mm_unpackhi_epi16(q, q), 16));
    const __m128 e = _mm_shuffle_ps(lo, hi, _MM_SHUFFLE(2, 0, 2, 0));  // c000 c010 c001 c011
    const __m128 o = _mm_shuffle_ps(lo, hi, _MM_SHUFFLE(3, 1, 3, 1));  // c100 c110 c101 c111
    const __m128 x = _mm_add_ps(e, _mm_mul_ps(_mm_sub_ps(o, e), _mm_set1_ps(f[0])));  // c00 c10 c01 c11
    const __m128 xe = _mm_shuffle_ps(x, x, _MM_SHUFFLE(2, 0, 2, 0));  // c00 c01
    const __m128 xo = _mm_shuffle_ps(x, x, _MM_SHUFFLE(3, 1, 3, 1));  // c10 c11
    const __m128 y = _mm_add_ps(xe, _mm_mul_ps(_mm_sub_ps(xo, xe), _mm_set1_ps(f[1])));  // c0 c1
    const float c0 = _mm_cvtss_f32(y);
    const float c1 = _mm_cvtss_f32(_mm_shuffle_ps(y, y, _MM_SHUFFLE(1, 1, 1, 1)));
    return c0 + (c1 - c0) * f[2];
}
}  // namespace detail
#endif

/// Trilinear interpolation of voxel values, voxel centres at integers; positions are clamped to
/// the box [0, n−1] per axis (clipping keeps rays inside up to rounding; gradient taps may poke
/// out).
template <class T, class Real>
struct TrilinearSampler {
    using RealType = Real;
    VolumeView<T> vol;
    // Derived from `vol` once, by default member initializers (so `TrilinearSampler{view}` fills
    // them): the per-sample work is then the clamp, the cell and the 8 taps, not n − 1 conversions
    // and stride products per call.
    Real hi[3] = {Real(vol.nx - 1), Real(vol.ny - 1), Real(vol.nz - 1)};  ///< n − 1 per axis
    int last[3] = {vol.nx > 1 ? vol.nx - 2 : 0, vol.ny > 1 ? vol.ny - 2 : 0,
                   vol.nz > 1 ? vol.nz - 2 : 0};  ///< the last cell's lower corner per axis
    /// Tap strides; 0 along an axis of one voxel.
    std::int64_t sx = vol.nx > 1 ? 1 : 0;
    std::int64_t sy = vol.ny > 1 ? std::int64_t(vol.nx) : 0;
    std::int64_t sz = vol.nz > 1 ? std::int64_t(vol.nx) * vol.ny : 0;
    /// n − 2 per axis: below it (and at or above 1) the central difference's taps stay inside.
    Real inner[3] = {Real(vol.nx - 2), Real(vol.ny - 2), Real(vol.nz - 2)};

    VX_HOSTDEV VX_ALWAYS_INLINE Real operator()(const Vec3<Real>& p) const {
        int i0[3];
        Real f[3];
        for (int a = 0; a < 3; ++a) {
            const Real c = vxClamp(p[a], Real(0), hi[a]);
            int i = int(c);  // c ≥ 0, so truncation is floor
            if (i > last[a]) i = last[a];  // at the far face use the last cell with weight 1
            i0[a] = i;
            f[a] = c - Real(i);
        }
        // One base pointer and three strides instead of eight full index computations.
        const T* b = vol.voxels + (std::int64_t(i0[2]) * vol.ny + i0[1]) * vol.nx + i0[0];
#if defined(VX_SAMPLER_SSE2)
        if constexpr (std::is_same_v<T, std::int16_t> && std::is_same_v<Real, float>) {
            if (sx == 1) return detail::trilinearInt16Sse2(b, sy, sz, f);  // b[1] exists
        }
#endif
        const Real c000 = Real(b[0]), c100 = Real(b[sx]);
        const Real c010 = Real(b[sy]), c110 = Real(b[sy + sx]);
        const Real c001 = Real(b[sz]), c101 = Real(b[sz + sx]);
        const Real c011 = Real(b[sz + sy]), c111 = Real(b[sz + sy + sx]);
        const Real c00 = c000 + (c100 - c000) * f[0];
        const Real c10 = c010 + (c110 - c010) * f[0];
        const Real c01 = c001 + (c101 - c001) * f[0];
        const Real c11 = c011 + (c111 - c011) * f[0];
        const Real c0 = c00 + (c10 - c00) * f[1];
        const Real c1 = c01 + (c11 - c01) * f[1];
        return c0 + (c1 - c0) * f[2];
    }

    /// The 6-point central difference ½·(S(p + e_a) − S(p − e_a)) per axis a, S this sampler.
    /// Where the 4 × 4 × 4 voxels around p lie inside the volume, the six trilinear taps share
    /// their fractional weights, so the differences are taken voxel by voxel first and then
    /// interpolated: 32 fetches instead of 48, the same value up to rounding. Near a face (where
    /// the taps' clamping matters) it takes the six taps themselves.
    VX_HOSTDEV Vec3<Real> centralDifference(const Vec3<Real>& p) const {
        const Real h = Real(0.5);
        if (!(p.x >= Real(1) && p.y >= Real(1) && p.z >= Real(1) && p.x < inner[0] &&
              p.y < inner[1] && p.z < inner[2])) {
            const TrilinearSampler& s = *this;
            return Vec3<Real>{
                (s(Vec3<Real>(p.x + 1, p.y, p.z)) - s(Vec3<Real>(p.x - 1, p.y, p.z))) * h,
                (s(Vec3<Real>(p.x, p.y + 1, p.z)) - s(Vec3<Real>(p.x, p.y - 1, p.z))) * h,
                (s(Vec3<Real>(p.x, p.y, p.z + 1)) - s(Vec3<Real>(p.x, p.y, p.z - 1))) * h};
        }
        const int ix = int(p.x), iy = int(p.y), iz = int(p.z);  // p ≥ 1: truncation is floor
        const Real fx = p.x - Real(ix), fy = p.y - Real(iy), fz = p.z - Real(iz);
        // Inside, every axis has ≥ 4 voxels: the strides are the full ones.
        const T* b = vol.voxels + (std::int64_t(iz) * vol.ny + iy) * vol.nx + ix;
        auto at = [&](std::int64_t o) { return Real(b[o]); };
        auto lerp = [](Real a, Real c, Real f) { return a + (c - a) * f; };
        // Along axis s (stride) at the cell corner o: the difference at voxel o, and at o + s.
        auto diff = [&](std::int64_t o, std::int64_t s, Real f) {
            return lerp(at(o + s) - at(o - s), at(o + 2 * s) - at(o), f);
        };
        auto bilerp = [&](Real d00, Real d10, Real d01, Real d11, Real u, Real v) {
            return lerp(lerp(d00, d10, u), lerp(d01, d11, u), v);
        };
        const Real gx = bilerp(diff(0, sx, fx), diff(sy, sx, fx), diff(sz, sx, fx),
                               diff(sy + sz, sx, fx), fy, fz);
        const Real gy = bilerp(diff(0, sy, fy), diff(sx, sy, fy), diff(sz, sy, fy),
                               diff(sx + sz, sy, fy), fx, fz);
        const Real gz = bilerp(diff(0, sz, fz), diff(sx, sz, fz), diff(sy, sz, fz),
                               diff(sx + sy, sz, fz), fx, fy);
        return Vec3<Real>{gx * h, gy * h, gz * h};
    }
};

}  // namespace vx
