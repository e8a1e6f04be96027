#pragma once
/// @file integrators.h
/// Integration modes and transfer-function kinds as small functors (STYLE.md G4, G5), plus the
/// opacity correction of DESIGN.md §3. All host/device, no state beyond what a ray carries.

#include "vx/core/hostdev.h"
#include "vx/core/math.h"
#include "vx/kernels/frame_params.h"

namespace vx {

/// α per unitDistance mm → α' for a step of `exponent` = len / unitDistance:
/// α' = 1 − (1 − α)^exponent, evaluated as −expm1(e·log1p(−α)) so small α keeps its digits; the
/// pre-multiplied colour is scaled by α'/α.
template <class Real>
VX_HOSTDEV inline Vec4<Real> correctOpacity(const Vec4<Real>& c, Real exponent) {
    if (!(c.w > Real(0))) return Vec4<Real>{};
    if (c.w >= Real(1)) return c;  // fully opaque for any length
    const Real a = -vxExpm1(exponent * vxLog1p(-c.w));
    const Real s = a / c.w;
    return Vec4<Real>(c.x * s, c.y * s, c.z * s, a);
}

// ---- transfer-function kinds -----------------------------------------------------------------

/// Each kind has `classify` (a table entry; w > 0 iff the sample or segment is visible) and
/// `correct` (that entry → pre-multiplied RGBA α' for a step of `exponent` = len / unitDistance).

/// Classifies each sample through the 1D table.
struct Tf1D {
    static constexpr bool kPreintegrated = false;
    template <class Real>
    VX_HOSTDEV static Vec4<Real> classify(const FrameParams& fp, Real /*prev*/, Real cur) {
        return fp.tf1d.lookup(cur);
    }
    template <class Real>
    VX_HOSTDEV static Vec4<Real> correct(const Vec4<Real>& c, Real exponent) {
        return correctOpacity(c, exponent);
    }
};

/// Classifies the segment between the previous and the current sample through the pre-integrated
/// table (TR §3, [EKE01]), whose entries are {mean σ·ĉ, mean σ} over the segment's value range
/// (tf_lut.h): α' = 1 − exp(−σ̄·exponent) with the σ-weighted mean colour, exact for a linear
/// segment up to self-attenuation inside it (second order in the step).
struct TfPreintegrated {
    static constexpr bool kPreintegrated = true;
    /// Below this |b − a| (table entries) a bilinear T2D lookup blurs the TF near the diagonal
    /// over one entry (8 HU at 512² over a CT range): a step in the TF is smeared over the whole
    /// cell, and a fine-step render (the converged reference included) would converge to that
    /// blur instead of the TF. There the segment's mean is the 1D table's value at its midpoint
    /// (second-order accurate, 1 HU resolution), turned into extinction form.
    static constexpr double kShortSegmentEntries = 1.0;
    /// σ of α = 1, per unitDistance: −ln(TransferFunction::kOpaqueGap), as the 2D table caps it.
    static constexpr double kMaxExtinction = 27.631021115928547;

    template <class Real>
    VX_HOSTDEV static Vec4<Real> classify(const FrameParams& fp, Real prev, Real cur) {
        if (vxAbs(cur - prev) * Real(fp.tf2d.scale) >= Real(kShortSegmentEntries)) {
            return fp.tf2d.lookup(prev, cur);
        }
        const Vec4<Real> c = fp.tf1d.lookup(Real(0.5) * (prev + cur));
        if (!(c.w > Real(0))) return Vec4<Real>{};
        // Below 1, float's α is at most 1 − 2⁻²⁴ (σ ≤ 16.6); α = 1 takes the table's cap.
        const Real sigma = c.w < Real(1) ? vxMin(-vxLog1p(-c.w), Real(kMaxExtinction))
                                         : Real(kMaxExtinction);
        const Real ratio = sigma / c.w;
        return Vec4<Real>(c.x * ratio, c.y * ratio, c.z * ratio, sigma);
    }
    /// `c.w` > 0 (classify's visible case): σ̄·ĉ̄ scaled by α'/σ̄ is the pre-multiplied colour.
    template <class Real>
    VX_HOSTDEV static Vec4<Real> correct(const Vec4<Real>& c, Real exponent) {
        const Real a = -vxExpm1(-c.w * exponent);
        const Real s = a / c.w;
        return Vec4<Real>(c.x * s, c.y * s, c.z * s, a);
    }
};

// ---- integration modes -----------------------------------------------------------------------

/// Front-to-back alpha blending of pre-multiplied colours: c += (1 − c_α)·src (TR §3).
struct Composite {
    static constexpr IntegrationMode kMode = IntegrationMode::Composite;
    static constexpr bool kComposite = true;
    template <class Real>
    struct State {
        Vec4<Real> c{};
    };
    template <class Real>
    VX_HOSTDEV static void blend(State<Real>& s, const Vec4<Real>& src) {
        const Real t = Real(1) - s.c.w;
        s.c.x += t * src.x;
        s.c.y += t * src.y;
        s.c.z += t * src.z;
        s.c.w += t * src.w;
    }
    /// Early ray termination; a threshold of 1 or more never terminates.
    template <class Real>
    VX_HOSTDEV static bool done(const State<Real>& s, float ert) {
        return ert < 1.0f && s.c.w >= Real(ert);
    }
};

/// Scalar modes share one shape: fold the sample values, then classify the result once.
/// `mayChange(state, bmin, bmax)` says whether a brick with that value range could change the
/// result; where it cannot, skipping it is exact.
struct MaximumIntensity {
    static constexpr IntegrationMode kMode = IntegrationMode::MaximumIntensity;
    static constexpr bool kComposite = false;
    static constexpr bool kSkippable = true;
    template <class Real>
    struct State {
        Real v = Real(0);
        int n = 0;
    };
    template <class Real>
    VX_HOSTDEV static void add(State<Real>& s, Real v) {
        s.v = s.n == 0 ? v : vxMax(s.v, v);
        ++s.n;
    }
    template <class Real>
    VX_HOSTDEV static bool mayChange(const State<Real>& s, Real /*bmin*/, Real bmax) {
        return s.n == 0 || bmax > s.v;
    }
    template <class Real>
    VX_HOSTDEV static Real value(const State<Real>& s) {
        return s.v;
    }
};

struct MinimumIntensity {
    static constexpr IntegrationMode kMode = IntegrationMode::MinimumIntensity;
    static constexpr bool kComposite = false;
    static constexpr bool kSkippable = true;
    template <class Real>
    struct State {
        Real v = Real(0);
        int n = 0;
    };
    template <class Real>
    VX_HOSTDEV static void add(State<Real>& s, Real v) {
        s.v = s.n == 0 ? v : vxMin(s.v, v);
        ++s.n;
    }
    template <class Real>
    VX_HOSTDEV static bool mayChange(const State<Real>& s, Real bmin, Real /*bmax*/) {
        return s.n == 0 || bmin < s.v;
    }
    template <class Real>
    VX_HOSTDEV static Real value(const State<Real>& s) {
        return s.v;
    }
};

/// The mean of all samples: every sample counts, so nothing inside the box may be skipped.
struct AverageIntensity {
    static constexpr IntegrationMode kMode = IntegrationMode::AverageIntensity;
    static constexpr bool kComposite = false;
    static constexpr bool kSkippable = false;
    template <class Real>
    struct State {
        Real sum = Real(0);
        int n = 0;
    };
    template <class Real>
    VX_HOSTDEV static void add(State<Real>& s, Real v) {
        s.sum += v;
        ++s.n;
    }
    template <class Real>
    VX_HOSTDEV static bool mayChange(const State<Real>&, Real, Real) {
        return true;
    }
    template <class Real>
    VX_HOSTDEV static Real value(const State<Real>& s) {
        return s.sum / Real(s.n);
    }
};

}  // namespace vx
