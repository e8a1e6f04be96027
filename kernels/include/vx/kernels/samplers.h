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
};

}  // namespace vx
