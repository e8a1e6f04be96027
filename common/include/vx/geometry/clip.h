#pragma once
/// @file clip.h
/// Rays in volume (index) space and their clipping against the volume box and user half-spaces
/// (DESIGN.md §3 "Clip planes", STYLE.md G7). Shared host/device code.

#include "vx/core/hostdev.h"
#include "vx/core/math.h"

namespace vx {

/// The most user clip planes a request may carry (VTK's GPU mapper supports 8; we allow more).
inline constexpr int kMaxClipPlanes = 16;

/// A ray r(λ) = origin + λ·dir in volume index space; `dir` is unit length (index units).
template <class Real>
struct Ray {
    Vec3<Real> origin;
    Vec3<Real> dir;
};

/// A closed parameter interval [t0, t1]; empty when t0 > t1 (a single point t0 == t1 is not empty).
template <class Real>
struct Interval {
    Real t0 = Real(0);
    Real t1 = Real(-1);
    VX_HOSTDEV bool empty() const { return !(t0 <= t1); }
};

/// Intersects `t` with the closed half-space {p : π·(p, 1) ≥ 0} along `r`.
/// @warning The boundary counts as inside (DESIGN.md §3). A direction component of exactly zero
/// (rays parallel to the plane) is handled without dividing: the ray is then entirely in or out.
template <class Real>
VX_HOSTDEV inline Interval<Real> clipHalfSpace(const Ray<Real>& r, const Vec4<Real>& plane,
                                               Interval<Real> t) {
    const Real num = plane.x * r.origin.x + plane.y * r.origin.y + plane.z * r.origin.z + plane.w;
    const Real den = plane.x * r.dir.x + plane.y * r.dir.y + plane.z * r.dir.z;
    if (den == Real(0)) {
        if (!(num >= Real(0))) t.t1 = t.t0 - Real(1);  // parallel and outside (or NaN): empty
        return t;
    }
    const Real hit = -num / den;
    if (den > Real(0)) {
        t.t0 = vxMax(t.t0, hit);  // entering the half-space
    } else {
        t.t1 = vxMin(t.t1, hit);  // leaving it
    }
    return t;
}

/// Clips `t` to the sampled box [0, w−1] × [0, h−1] × [0, d−1] of a volume with dims (w, h, d)
/// and to `n` user planes (a point p is visible iff π·(p, 1) > 0; the boundary counts as inside).
/// The box faces are axis-aligned planes, so each needs one division at most.
template <class Real>
VX_HOSTDEV inline Interval<Real> clipRay(const Ray<Real>& r, int nx, int ny, int nz,
                                         const Vec4<Real>* planes, int n, Interval<Real> t) {
    const Real hi[3] = {Real(nx - 1), Real(ny - 1), Real(nz - 1)};
    for (int a = 0; a < 3; ++a) {
        Vec4<Real> lo4{};
        lo4[a] = Real(1);  // p_a ≥ 0
        t = clipHalfSpace(r, lo4, t);
        Vec4<Real> hi4{};
        hi4[a] = Real(-1);  // hi_a − p_a ≥ 0
        hi4.w = hi[a];
        t = clipHalfSpace(r, hi4, t);
    }
    for (int i = 0; i < n; ++i) t = clipHalfSpace(r, planes[i], t);
    return t;
}

}  // namespace vx
