#pragma once
/// @file samplers.h
/// Software trilinear sampling, exact and shared by CPU and GPU (STYLE.md G8). `Real` selects the
/// arithmetic: float for serving, double for the float64 reference.

#include <cstdint>

#include "vx/core/hostdev.h"
#include "vx/core/math.h"
#include "vx/volume/volume_view.h"

namespace vx {

/// Trilinear interpolation of voxel values, voxel centres at integers; positions are clamped to
/// the box [0, n−1] per axis (clipping keeps rays inside up to rounding; gradient taps may poke
/// out).
template <class T, class Real>
struct TrilinearSampler {
    using RealType = Real;
    VolumeView<T> vol;

    VX_HOSTDEV Real operator()(const Vec3<Real>& p) const {
        const int n[3] = {vol.nx, vol.ny, vol.nz};
        int i0[3];
        Real f[3];
        for (int a = 0; a < 3; ++a) {
            const Real c = vxClamp(p[a], Real(0), Real(n[a] - 1));
            int i = int(c);  // c ≥ 0, so truncation is floor
            const int last = n[a] > 1 ? n[a] - 2 : 0;
            if (i > last) i = last;  // at the far face use the last cell with weight 1
            i0[a] = i;
            f[a] = c - Real(i);
        }
        // One base pointer and three strides instead of eight full index computations; a stride
        // is 0 along an axis of one voxel.
        const std::int64_t sx = n[0] > 1 ? 1 : 0;
        const std::int64_t sy = n[1] > 1 ? std::int64_t(n[0]) : 0;
        const std::int64_t sz = n[2] > 1 ? std::int64_t(n[0]) * n[1] : 0;
        const T* b = vol.voxels + (std::int64_t(i0[2]) * n[1] + i0[1]) * n[0] + i0[0];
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
        if (!(p.x >= Real(1) && p.y >= Real(1) && p.z >= Real(1) && p.x < Real(vol.nx - 2) &&
              p.y < Real(vol.ny - 2) && p.z < Real(vol.nz - 2))) {
            const TrilinearSampler& s = *this;
            return Vec3<Real>{
                (s(Vec3<Real>(p.x + 1, p.y, p.z)) - s(Vec3<Real>(p.x - 1, p.y, p.z))) * h,
                (s(Vec3<Real>(p.x, p.y + 1, p.z)) - s(Vec3<Real>(p.x, p.y - 1, p.z))) * h,
                (s(Vec3<Real>(p.x, p.y, p.z + 1)) - s(Vec3<Real>(p.x, p.y, p.z - 1))) * h};
        }
        const int ix = int(p.x), iy = int(p.y), iz = int(p.z);  // p ≥ 1: truncation is floor
        const Real fx = p.x - Real(ix), fy = p.y - Real(iy), fz = p.z - Real(iz);
        const std::int64_t sx = 1, sy = vol.nx, sz = std::int64_t(vol.nx) * vol.ny;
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
