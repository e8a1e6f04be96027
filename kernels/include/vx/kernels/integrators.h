#pragma once
/// @file integrators.h
/// Integration modes and transfer-function kinds as small functors (STYLE.md G4, G5), plus the
/// opacity correction of DESIGN.md §3. All host/device, no state beyond what a ray carries.

#include <cstdint>
#include <cstring>
#include <type_traits>

#include "vx/core/hostdev.h"
#include "vx/core/math.h"
#include "vx/kernels/frame_params.h"

namespace vx {

namespace detail {

#if !defined(__CUDA_ARCH__)
/// Inline float versions of log1p and expm1 for the opacity correction on the CPU (glibc's are
/// calls with errno wrappers: ≈ 20 % of an unshaded frame). Both stay within a few float ulp of
/// the exact value over their whole domain (checked against the double functions over every float
/// α, docs/PERF_NOTES.md); the float64 path and device code keep the library functions.

/// log(u) for a normal u > 0: u = m·2^e with m ∈ [√½, √2), log(m) = 2·atanh(s), s = (m−1)/(m+1),
/// |s| ≤ 0.1716, by its series to s⁹ (truncation < 3e-9 relative).
VX_ALWAYS_INLINE inline float fastLogPositive(float u) {
    std::uint32_t bits;
    std::memcpy(&bits, &u, sizeof bits);
    int e = int(bits >> 23) - 127;
    bits = (bits & 0x007fffffu) | 0x3f800000u;  // m ∈ [1, 2)
    float m;
    std::memcpy(&m, &bits, sizeof m);
    if (m > 1.41421356f) {
        m *= 0.5f;
        ++e;
    }
    const float f = m - 1.0f;  // exact
    const float sv = f / (2.0f + f);
    const float z = sv * sv;
    const float series =
        1.0f + z * (1.0f / 3.0f + z * (1.0f / 5.0f + z * (1.0f / 7.0f + z * (1.0f / 9.0f))));
    return float(e) * 0.693147181f + 2.0f * sv * series;
}

/// log1p(x) for x ∈ (−1, 0]: log(u)·x/(u − 1) with u = 1 + x rounded (Goldberg's correction,
/// as accurate as the log; u − 1 is exact here).
VX_ALWAYS_INLINE inline float fastLog1pNonPositive(float x) {
    const float u = 1.0f + x;
    if (u == 1.0f) return x;
    return fastLogPositive(u) * (x / (u - 1.0f));
}

/// expm1(y) for y ≤ 0 (NaN passes through as NaN): a Taylor polynomial to y⁸ near 0 (truncation
/// < 7e-9 relative), else exp(y) − 1 by Cody–Waite reduction (no cancellation: exp(y) < 0.71).
VX_ALWAYS_INLINE inline float fastExpm1NonPositive(float y) {
    if (y > -0.35f) {
        return y * (1.0f +
                    y * (1.0f / 2 +
                         y * (1.0f / 6 +
                              y * (1.0f / 24 +
                                   y * (1.0f / 120 +
                                        y * (1.0f / 720 + y * (1.0f / 5040 + y * (1.0f / 40320))))))));
    }
    if (!(y >= -87.0f)) return y < -87.0f ? -1.0f : y;  // exp(−87) < 2⁻¹²⁵: −1 in float
    const int k = -int(0.5f - y * 1.44269504f);          // round(y / ln 2), y < 0
    const float kf = float(k);
    const float r = (y - kf * 0.693145752f) - kf * 1.42860677e-6f;  // |r| ≤ 0.35
    const float p =
        1.0f + r * (1.0f + r * (1.0f / 2 +
                                r * (1.0f / 6 +
                                     r * (1.0f / 24 +
                                          r * (1.0f / 120 + r * (1.0f / 720 + r * (1.0f / 5040)))))));
    const std::uint32_t bits = std::uint32_t(k + 127) << 23;  // 2^k, k ≥ −126
    float scale;
    std::memcpy(&scale, &bits, sizeof scale);
    return p * scale - 1.0f;
}
#endif

/// log1p(x) for x ∈ (−1, 0] and expm1(y) for y ≤ 0: the inline float versions on the host,
/// the library functions otherwise.
template <class Real>
VX_HOSTDEV VX_ALWAYS_INLINE inline Real log1pNonPositive(Real x) {
#if !defined(__CUDA_ARCH__)
    if constexpr (std::is_same_v<Real, float>) return fastLog1pNonPositive(x);
#endif
    return vxLog1p(x);
}
template <class Real>
VX_HOSTDEV VX_ALWAYS_INLINE inline Real expm1NonPositive(Real y) {
#if !defined(__CUDA_ARCH__)
    if constexpr (std::is_same_v<Real, float>) return fastExpm1NonPositive(y);
#endif
    return vxExpm1(y);
}

}  // namespace detail

/// α per unitDistance mm → α' for a step of `exponent` = len / unitDistance:
/// α' = 1 − (1 − α)^exponent, evaluated as −expm1(e·log1p(−α)) so small α keeps its digits; the
/// pre-multiplied colour is scaled by α'/α.
template <class Real>
VX_HOSTDEV VX_ALWAYS_INLINE inline Vec4<Real> correctOpacity(const Vec4<Real>& c, Real exponent) {
    if (!(c.w > Real(0))) return Vec4<Real>{};
    if (c.w >= Real(1)) return c;  // fully opaque for any length
    const Real a = -detail::expm1NonPositive(exponent * detail::log1pNonPositive(-c.w));
    const Real s = a / c.w;
    return Vec4<Real>(c.x * s, c.y * s, c.z * s, a);
}

// ---- transfer-function kinds -----------------------------------------------------------------

/// Each kind has `classify` (a table entry; w > 0 iff the sample or segment is visible) and
/// `correct` (that entry → pre-multiplied RGBA α' for a step of `exponent` = len / unitDistance).

/// Classifies each sample through the 1D table.
struct Tf1D {
    static constexpr bool kPreintegrated = false;
    static constexpr bool kSegmented = false;
    /// The sample lies where the TF's α is 0 (FrameParams::transparentBelow/Above): transparent
    /// without a table read.
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static bool culls(const FrameParams& fp, Real /*prev*/, Real cur) {
        return cur < Real(fp.transparentBelow) || cur > Real(fp.transparentAbove);
    }
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static Vec4<Real> classify(const FrameParams& fp, Real prev, Real cur) {
        if (culls(fp, prev, cur)) return Vec4<Real>{};
        return classifyWith(fp.tf1d, fp.tf2d, prev, cur);
    }
    /// classify() with the given tables (TfSegmented passes a segment's).
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static Vec4<Real> classifyWith(const TfLut1DView& tf1d, const TfLut2DView&,
                                                               Real /*prev*/, Real cur) {
        return tf1d.lookup(cur);
    }
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static Vec4<Real> correct(const Vec4<Real>& c, Real exponent) {
        return correctOpacity(c, exponent);
    }
};

/// Classifies the segment between the previous and the current sample through the pre-integrated
/// table (TR §3, [EKE01]), whose entries are {mean σ·ĉ, mean σ} over the segment's value range
/// (tf_lut.h): α' = 1 − exp(−σ̄·exponent) with the σ-weighted mean colour, exact for a linear
/// segment up to self-attenuation inside it (second order in the step).
struct TfPreintegrated {
    static constexpr bool kPreintegrated = true;
    static constexpr bool kSegmented = false;
    /// Below this |b − a| (table entries) a bilinear T2D lookup blurs the TF near the diagonal
    /// over one entry (8 HU at 512² over a CT range): a step in the TF is smeared over the whole
    /// cell, and a fine-step render (the converged reference included) would converge to that
    /// blur instead of the TF. There the segment's mean is the 1D table's value at its midpoint
    /// (second-order accurate, 1 HU resolution), turned into extinction form.
    static constexpr double kShortSegmentEntries = 1.0;
    /// σ of α = 1, per unitDistance: −ln(TransferFunction::kOpaqueGap), as the 2D table caps it.
    static constexpr double kMaxExtinction = 27.631021115928547;

    /// Both ends in one of the TF's zero-opacity ranges: the whole segment is (the midpoint too),
    /// so it is transparent without a table read.
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static bool culls(const FrameParams& fp, Real prev, Real cur) {
        return vxMax(prev, cur) < Real(fp.transparentBelow) || vxMin(prev, cur) > Real(fp.transparentAbove);
    }
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static Vec4<Real> classify(const FrameParams& fp, Real prev, Real cur) {
        if (culls(fp, prev, cur)) return Vec4<Real>{};
        return classifyWith(fp.tf1d, fp.tf2d, prev, cur);
    }
    /// classify() with the given tables (TfSegmented passes a segment's).
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static Vec4<Real> classifyWith(const TfLut1DView& tf1d, const TfLut2DView& tf2d,
                                                               Real prev, Real cur) {
        if (vxAbs(cur - prev) * Real(tf2d.scale) >= Real(kShortSegmentEntries)) {
            return tf2d.lookup(prev, cur);
        }
        const Vec4<Real> c = tf1d.lookup(Real(0.5) * (prev + cur));
        if (!(c.w > Real(0))) return Vec4<Real>{};
        // Below 1, float's α is at most 1 − 2⁻²⁴ (σ ≤ 16.6); α = 1 takes the table's cap.
        const Real sigma = c.w < Real(1)
                               ? vxMin(-detail::log1pNonPositive(-c.w), Real(kMaxExtinction))
                                         : Real(kMaxExtinction);
        const Real ratio = sigma / c.w;
        return Vec4<Real>(c.x * ratio, c.y * ratio, c.z * ratio, sigma);
    }
    /// `c.w` > 0 (classify's visible case): σ̄·ĉ̄ scaled by α'/σ̄ is the pre-multiplied colour.
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static Vec4<Real> correct(const Vec4<Real>& c, Real exponent) {
        const Real a = -detail::expm1NonPositive(-c.w * exponent);
        const Real s = a / c.w;
        return Vec4<Real>(c.x * s, c.y * s, c.z * s, a);
    }
};

/// Segments (TR §7): classifies through the tables of the segments around the sample, with the
/// kind `BaseT` (Tf1D or TfPreintegrated) per segment. Boundaries are smoothed by the trilinear
/// weights of the label indicators: with w_k the trilinear weight of corner voxel k of the sample's
/// cell and s_k its segment, the entry is Σ_s W_s·T_s(prev, cur), W_s = Σ_{k: s_k = s} w_k, T_s
/// the segment's table entry (zero when it is hidden). The mix is linear in what the tables hold:
/// pre-multiplied RGBA per unit distance (Tf1D) or the extinction form {σ·ĉ, σ} (TfPreintegrated),
/// a mixture of media in the cell. A segment thus reaches at most one voxel past its own voxels,
/// and W_s ≤ 1 keeps every brick bound of skipping valid (the mix lies between its parts).
/// @warning Positions are clamped to the box as TrilinearSampler clamps them, so the weights are
/// that sampler's: a sample and its segment mix come from the same cell.
template <class BaseT>
struct TfSegmented {
    static constexpr bool kPreintegrated = BaseT::kPreintegrated;
    static constexpr bool kSegmented = true;

    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static Vec4<Real> classify(const FrameParams& fp, Real prev, Real cur,
                                                           const Vec3<Real>& p) {
        const SegmentsView& sv = fp.segments;
        const int n[3] = {fp.nx, fp.ny, fp.nz};
        int i0[3];
        Real f[3];
        std::int64_t stride[3];
        for (int a = 0; a < 3; ++a) {
            const Real c = vxClamp(p[a], Real(0), Real(n[a] - 1));
            int i = int(c);  // c ≥ 0: truncation is floor
            const int last = n[a] > 1 ? n[a] - 2 : 0;
            if (i > last) i = last;
            i0[a] = i;
            f[a] = c - Real(i);
        }
        stride[0] = fp.nx > 1 ? 1 : 0;
        stride[1] = fp.ny > 1 ? std::int64_t(fp.nx) : 0;
        stride[2] = fp.nz > 1 ? std::int64_t(fp.nx) * fp.ny : 0;
        const std::uint8_t* b = sv.index + (std::int64_t(i0[2]) * fp.ny + i0[1]) * fp.nx + i0[0];
        int seg[8];
        Real w[8];
        bool uniform = true;
        for (int k = 0; k < 8; ++k) {
            const int dx = k & 1, dy = (k >> 1) & 1, dz = k >> 2;
            seg[k] = b[dx * stride[0] + dy * stride[1] + dz * stride[2]];
            w[k] = (dx ? f[0] : Real(1) - f[0]) * (dy ? f[1] : Real(1) - f[1]) *
                   (dz ? f[2] : Real(1) - f[2]);
            uniform = uniform && seg[k] == seg[0];
        }
        if (uniform) {  // inside a segment (most samples): one table, weight 1
            const int t = sv.table[seg[0]];
            if (t < 0) return Vec4<Real>{};
            return BaseT::classifyWith(sv.lut1D(t), sv.lut2D(t), prev, cur);
        }
        Vec4<Real> acc{};
        for (int k = 0; k < 8; ++k) {
            bool first = true;  // each segment once, at its first corner
            for (int j = 0; j < k; ++j) first = first && seg[j] != seg[k];
            if (!first) continue;
            Real weight = Real(0);
            for (int j = k; j < 8; ++j) weight += seg[j] == seg[k] ? w[j] : Real(0);
            const int t = sv.table[seg[k]];
            if (t < 0 || !(weight > Real(0))) continue;
            const Vec4<Real> c = BaseT::classifyWith(sv.lut1D(t), sv.lut2D(t), prev, cur);
            acc = Vec4<Real>(acc.x + weight * c.x, acc.y + weight * c.y, acc.z + weight * c.z,
                             acc.w + weight * c.w);
        }
        return acc;
    }
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static Vec4<Real> correct(const Vec4<Real>& c, Real exponent) {
        return BaseT::correct(c, exponent);
    }
};

/// The table entry of a sample at p (value cur, previous value prev): the one call site of
/// classification, so that only segmented kinds see the position.
template <class Tf, class Real>
VX_HOSTDEV VX_ALWAYS_INLINE inline Vec4<Real> classifySample(const FrameParams& fp, Real prev, Real cur,
                                                             const Vec3<Real>& p) {
    if constexpr (Tf::kSegmented) {
        return Tf::classify(fp, prev, cur, p);
    } else {
        (void)p;
        return Tf::classify(fp, prev, cur);
    }
}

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
    VX_HOSTDEV VX_ALWAYS_INLINE static void blend(State<Real>& s, const Vec4<Real>& src) {
        const Real t = Real(1) - s.c.w;
        s.c.x += t * src.x;
        s.c.y += t * src.y;
        s.c.z += t * src.z;
        s.c.w += t * src.w;
    }
    /// Early ray termination; a threshold of 1 or more never terminates.
    template <class Real>
    VX_HOSTDEV VX_ALWAYS_INLINE static bool done(const State<Real>& s, float ert) {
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
