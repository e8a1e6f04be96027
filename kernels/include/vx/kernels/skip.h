#pragma once
/// @file skip.h
/// Empty-space skipping traversal (TR §4.2, STYLE.md G6): a 3D DDA over one level of bricks that
/// yields [enter, exit] parameter intervals along a ray, and the per-level interval tightening.
/// @warning Traversal only decides which samples are taken; it never moves one (march.h anchors the
/// sample grid at the clipped λ_near).

#include "vx/core/hostdev.h"
#include "vx/core/math.h"
#include "vx/geometry/clip.h"
#include "vx/kernels/frame_params.h"
#include "vx/kernels/integrators.h"

namespace vx {

/// Amanatides–Woo walk over the bricks of one level, front to back, within [t0, t1].
/// The per-axis state lives in named members, never in arrays indexed by the stepping axis: on the
/// GPU a run-time index would put the walk in local memory (a stack frame per thread).
template <class Real>
class BrickDda {
public:
    VX_HOSTDEV BrickDda(const Ray<Real>& r, const SkipLevelView& lv, Real t0, Real t1)
        : mT(t0), mT1(t1) {
        const Real b = Real(lv.brickSize);
        const Vec3<Real> p = r.origin + r.dir * t0;
        mN = Vec3<int>{lv.nbx, lv.nby, lv.nbz};
#if defined(__CUDA_ARCH__)
#pragma unroll
#endif
        for (int a = 0; a < 3; ++a) {
            int c = int(vxFloor(p[a] / b));
            c = vxClamp(c, 0, mN[a] - 1);
            mCell[a] = c;
            const Real d = r.dir[a];
            if (d > Real(0)) {
                mStep[a] = 1;
                mNext[a] = (Real(c + 1) * b - r.origin[a]) / d;
                mDelta[a] = b / d;
            } else if (d < Real(0)) {
                mStep[a] = -1;
                mNext[a] = (Real(c) * b - r.origin[a]) / d;
                mDelta[a] = -b / d;
            } else {
                mStep[a] = 0;
                mNext[a] = kHuge<Real>();
                mDelta[a] = kHuge<Real>();
            }
        }
        mDone = !(t0 <= t1);
    }

    /// The next brick: its linear index and the part [enter, exit] of [t0, t1] inside it.
    VX_HOSTDEV bool next(const SkipLevelView& lv, int& brick, Real& enter, Real& exit) {
        if (mDone) return false;
        // The axis whose next crossing comes first (ties: x before y before z).
        const bool yFirst = mNext.y < mNext.x;
        Real crossing = yFirst ? mNext.y : mNext.x;
        const bool zFirst = mNext.z < crossing;
        if (zFirst) crossing = mNext.z;
        enter = mT;
        // Rounding can put the first crossing a hair before t0; never walk backwards.
        exit = vxMax(enter, vxMin(crossing, mT1));
        brick = lv.index(mCell.x, mCell.y, mCell.z);
        if (exit >= mT1) {
            mDone = true;
        } else {
            mT = exit;
            if (zFirst) {
                mCell.z += mStep.z;
                mNext.z += mDelta.z;
                mDone = mCell.z < 0 || mCell.z >= mN.z;
            } else if (yFirst) {
                mCell.y += mStep.y;
                mNext.y += mDelta.y;
                mDone = mCell.y < 0 || mCell.y >= mN.y;
            } else {
                mCell.x += mStep.x;
                mNext.x += mDelta.x;
                mDone = mCell.x < 0 || mCell.x >= mN.x;
            }
        }
        return true;
    }

private:
    Real mT, mT1;
    Vec3<Real> mNext, mDelta;
    Vec3<int> mCell, mStep, mN;
    bool mDone;
};

/// Whether compositing through [enter, exit] of a brick whose α is at least `minAlpha` per
/// unitDistance is sure to reach the early-termination threshold `ert` by the brick's exit: the
/// chord holds at least ⌊(exit − enter)/Δ⌋ − 1 whole segments, each of corrected opacity
/// α' = 1 − (1 − minAlpha)^exponent, whatever the sample phase, and earlier samples only add.
template <class Real>
VX_HOSTDEV inline bool brickEndsRay(float minAlpha, Real enter, Real exit, Real step,
                                    Real exponent, float ert) {
    if (!(ert < 1.0f) || !(minAlpha > 0.0f)) return false;
    // Less one: the first sample's pre-integrated segment may begin outside the brick.
    const Real samples = vxFloor((exit - enter) / step) - Real(1);
    if (samples < Real(1)) return false;
    // Transmittance after the chord: (1 − α')^samples = (1 − minAlpha)^(exponent·samples).
    const Real logT =
        exponent * samples * detail::log1pNonPositive(-Real(vxMin(minAlpha, 0.999999f)));
    // A margin of 1e-3 in α absorbs float rounding of the accumulated colour.
    return -detail::expm1NonPositive(logT) >= Real(ert) + Real(1e-3);
}

/// The most optical depth a ray's skipped samples may hold together (DESIGN.md §4: images with
/// skipping on and off agree to 1/255). A transparent brick is one whose α is below θ, not zero:
/// along a long chord of such bricks the left-out samples add up (a ball in air whose air has
/// α = 0.0019 lost 0.07 of α), so each ray spends this budget on the transparent bricks it skips,
/// and takes the samples of those it cannot afford as the walk without skipping does. Leaving out
/// samples of optical depth τ changes the pre-multiplied colour and α by at most 1 − e^(−τ) ≤ τ
/// (a sample's colour never exceeds its α, shaded or not); half of 1/255 leaves the rest to ERT.
inline constexpr double kSkipOpticalDepthBudget = 0.5 / 255.0;

/// A transparent brick's α bound at or below this (the smallest float, std::nextafter(0, 1)) is
/// the classification's rounding-up of a TF that is exactly 0 over the brick: its samples hold
/// less optical depth than any budget left could register (the budget is ~2e-3; this times any
/// sample count is far below its ulp), so such bricks cost nothing and need no sample count.
inline constexpr float kZeroAlphaBound = 1.40129846e-45f;

/// What a walk reads of one brick: its class and its α bound (SkipLevelView::minOpacity), read
/// together — every brick needs both (a visible one for brickEndsRay, a transparent one for the
/// skip budget), and on the GPU reading the bound only after the class is known puts two dependent
/// global loads in each step of the walk.
struct BrickState {
    bool transparent = false;
    bool hasBound = false;  ///< the level carries α bounds
    float bound = 0.0f;     ///< lv.minOpacity[brick] where it does
};

VX_HOSTDEV VX_ALWAYS_INLINE inline BrickState readBrick(const SkipLevelView& lv, int brick) {
    BrickState b;
    b.hasBound = lv.minOpacity != nullptr;
    b.bound = b.hasBound ? lv.minOpacity[brick] : 0.0f;
    b.transparent = lv.occupancy[brick] == kBrickTransparent;
    return b;
}

/// Whether skipping a transparent brick costs nothing from the skip budget.
VX_HOSTDEV inline bool skipsForFree(const BrickState& b) { return !b.hasBound || !(b.bound > kZeroAlphaBound); }

/// An upper bound of the optical depth of `samples` samples in a transparent brick: each has
/// α' ≤ 1 − (1 − maxα)^exponent, i.e. depth ≤ −exponent·ln(1 − maxα), maxα being the brick's bound
/// (what minOpacity holds for a transparent brick, see SkipLevelView). Zero where the level
/// carries no bounds (minOpacity null): the budget is then not enforced.
template <class Real>
VX_HOSTDEV inline Real skippedDepth(const BrickState& b, Real samples, Real exponent) {
    if (skipsForFree(b)) return Real(0);
    return -samples * exponent * detail::log1pNonPositive(-Real(vxMin(b.bound, 0.999999f)));
}

/// Whether a visible brick is sure to end the ray by its exit (brickEndsRay with its bound).
template <class Real>
VX_HOSTDEV inline bool endsRay(const BrickState& b, Real enter, Real exit, Real step, Real exponent, float ert) {
    return !b.transparent && b.hasBound && brickEndsRay(b.bound, enter, exit, step, exponent, ert);
}

/// Tightens [t0, t1] to the span from the first to the last non-transparent brick of `lv` (TR
/// §4.2: λ_near := λ_f of the first, λ_far := λ_b of the last), and ends it at the first brick
/// that is opaque enough to trigger early ray termination (`ert` < 1; `step` and `exponent` as in
/// marchRay). Returns false when every brick along the ray is transparent (and affordable).
/// `depthLeft` (optional): the ray's remaining skip budget (kSkipOpticalDepthBudget), charged
/// with the transparent bricks cut off; one it cannot afford counts as visible (the leading run)
/// or leaves the far end untightened (the trailing run).
template <class Real>
VX_HOSTDEV inline bool tightenInterval(const Ray<Real>& r, const SkipLevelView& lv, Real& t0,
                                       Real& t1, Real step = Real(1), Real exponent = Real(1),
                                       float ert = 1.0f, Real* depthLeft = nullptr) {
    BrickDda<Real> dda(r, lv, t0, t1);
    int brick = 0;
    Real enter = t0, exit = t0;
    bool any = false;
    Real first = t0, last = t1;
    const Real left = depthLeft != nullptr ? *depthLeft : Real(0);
    Real lead = 0, trail = 0;  // the depth of the leading and of the trailing transparent run
    while (dda.next(lv, brick, enter, exit)) {
        const BrickState b = readBrick(lv, brick);
        if (b.transparent) {
            // The chord [enter, exit] holds at most ⌊(exit − enter)/Δ⌋ + 1 samples.
            const Real d =
                depthLeft != nullptr ? skippedDepth(b, vxFloor((exit - enter) / step) + Real(1), exponent) : Real(0);
            if (any) {
                trail += d;
                continue;
            }
            if (lead + d <= left || depthLeft == nullptr) {
                lead += d;
                continue;
            }
            // Too much depth to skip: this brick's samples are taken, as a visible brick's are.
        }
        if (!any) first = enter;
        last = exit;
        any = true;
        trail = Real(0);
        if (endsRay(b, enter, exit, step, exponent, ert)) {
            break;  // TR §4.2: "When an opaque brick is encountered, the ray may terminate."
        }
    }
    if (!any) {
        if (depthLeft != nullptr) *depthLeft = left - lead;
        return false;
    }
    t0 = first;
    if (depthLeft == nullptr || lead + trail <= left) {
        t1 = last;
        if (depthLeft != nullptr) *depthLeft = left - lead - trail;
    } else {
        *depthLeft = left - lead;  // the trailing run stays in the interval for the finer levels
    }
    return true;
}

}  // namespace vx
