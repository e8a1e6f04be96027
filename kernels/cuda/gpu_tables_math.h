#pragma once
/// @file gpu_tables_math.h
/// The arithmetic of gpu_tables.cu's kernels, host and device alike, so that the host tests hold
/// it to the host functions it mirrors (TransferFunction::evaluate / extinctionIntegral /
/// maxOpacity / minOpacity, buildLut2D, TfRangeTable, SkipPyramid::classify) on any machine, and
/// the device runs exactly this code. Each function repeats its host original operation for
/// operation, in the same order, in double; compiled without FMA contraction (gpu_tables.cu is
/// built with -fmad=false; the host build has no FMA), results are bit-identical to the host's,
/// but for the device's log1p (within an ulp of glibc's) in the extinction densities.

#include <cstdint>
#include <vector>

#include "vx/core/hostdev.h"
#include "vx/core/math.h"
#include "vx/kernels/frame_params.h"
#include "vx/tf/transfer_function.h"

namespace vx::gputables {

/// TfRangeTable's bins in CpuRenderer (kRangeBins there); the tests hold the device
/// classification to the CPU backend's, so a change there shows.
inline constexpr int kRangeBins = 256;
inline constexpr int kRangeLevels = 9;  ///< sparse-table levels: spans of 1, 2, …, 256 bins
static_assert((1 << (kRangeLevels - 1)) == kRangeBins);

/// A keypoint with the extinction integral up to it (TransferFunction's prefix, read through the
/// public extinctionIntegral at the point's x, which returns exactly the stored prefix there).
struct DevTfPoint {
    double x, a, r, g, b;
    double er, eg, eb, ea;  ///< ∫ σ·ĉ (r, g, b) and ∫ σ from the first point to x
};

struct D4 {
    double x, y, z, w;
};

struct DevTf {
    const DevTfPoint* p;
    int n;
};

/// The keypoints of `tf` as the device reads them.
inline std::vector<DevTfPoint> packPoints(const TransferFunction& tf) {
    std::vector<DevTfPoint> out;
    out.reserve(tf.points().size());
    for (const TfPoint& p : tf.points()) {
        const Vec4d e = tf.extinctionIntegral(p.x);
        out.push_back(DevTfPoint{p.x, p.a, p.r, p.g, p.b, e.x, e.y, e.z, e.w});
    }
    return out;
}

// The host's Vec4d helpers (transfer_function.cpp), operation for operation.
VX_HOSTDEV inline D4 rgbaOf(const DevTfPoint& p) { return {p.r, p.g, p.b, p.a}; }
VX_HOSTDEV inline D4 add(D4 a, D4 b) { return {a.x + b.x, a.y + b.y, a.z + b.z, a.w + b.w}; }
VX_HOSTDEV inline D4 scale(D4 a, double s) { return {a.x * s, a.y * s, a.z * s, a.w * s}; }
VX_HOSTDEV inline D4 lerp(D4 a, D4 b, double f) { return add(a, scale(add(b, scale(a, -1.0)), f)); }
// std::max / std::min as the host evaluates them.
template <class T>
VX_HOSTDEV inline T stdMax(T a, T b) {
    return (a < b) ? b : a;
}
template <class T>
VX_HOSTDEV inline T stdMin(T a, T b) {
    return (b < a) ? b : a;
}

/// The last keypoint k with p[k].x ≤ x, for p[0].x ≤ x < p[n−1].x (std::upper_bound − 1).
VX_HOSTDEV inline int pieceOf(const DevTf& tf, double x) {
    int k = 0;
    for (int i = 1; i < tf.n - 1 && tf.p[i].x <= x; ++i) k = i;
    return k;
}

/// TransferFunction::evaluate.
VX_HOSTDEV inline D4 evaluate(const DevTf& tf, double x) {
    if (x < tf.p[0].x) return rgbaOf(tf.p[0]);
    if (x >= tf.p[tf.n - 1].x) return rgbaOf(tf.p[tf.n - 1]);
    const int k = pieceOf(tf, x);
    const DevTfPoint& p0 = tf.p[k];
    const DevTfPoint& p1 = tf.p[k + 1];
    return lerp(rgbaOf(p0), rgbaOf(p1), (x - p0.x) / (p1.x - p0.x));
}

/// TransferFunction::evaluate(x).w alone (the same operations on the α component).
VX_HOSTDEV inline double alphaAt(const DevTf& tf, double x) {
    if (x < tf.p[0].x) return tf.p[0].a;
    if (x >= tf.p[tf.n - 1].x) return tf.p[tf.n - 1].a;
    const int k = pieceOf(tf, x);
    const DevTfPoint& p0 = tf.p[k];
    const DevTfPoint& p1 = tf.p[k + 1];
    const double f = (x - p0.x) / (p1.x - p0.x);
    return p0.a + (p1.a + p0.a * -1.0) * f;
}

/// TransferFunction::extinctionDensity.
VX_HOSTDEV inline D4 extinctionDensity(const DevTf& tf, double x) {
    constexpr double kAlphaCap = 1.0 - TransferFunction::kOpaqueGap;
    const D4 t = evaluate(tf, x);
    const double a = stdMin(t.w, kAlphaCap);
    const double sigma = -vxLog1p(-a);
    const double ratio = a > 1e-12 ? sigma / a : 1.0;
    return {t.x * ratio, t.y * ratio, t.z * ratio, sigma};
}

// TransferFunction::integratePiece's 8-point Gauss–Legendre rule on 8 sub-intervals.
inline constexpr int kPieceSub = 8;
inline constexpr int kPieceTerms = 32;  ///< 8 sub-intervals × 4 node pairs: one warp
VX_HOSTDEV inline double glNode(int q) {
    switch (q) {
        case 0: return 0.1834346424956498;
        case 1: return 0.5255324099163290;
        case 2: return 0.7966664774136267;
        default: return 0.9602898564975363;
    }
}
VX_HOSTDEV inline double glWeight(int q) {
    switch (q) {
        case 0: return 0.3626837833783620;
        case 1: return 0.3137066458778873;
        case 2: return 0.2223810344533745;
        default: return 0.1012285362903763;
    }
}

/// Term t = 4·s + q of integratePiece(x0, x1) (x1 > x0): node pair q of sub-interval s. The host
/// adds the 32 terms, from zero, in the order t = 0 … 31.
VX_HOSTDEV inline D4 pieceTerm(const DevTf& tf, double x0, double x1, int t) {
    const double h = (x1 - x0) / kPieceSub;
    const int s = t >> 2, q = t & 3;
    const double mid = x0 + (s + 0.5) * h, half = 0.5 * h;
    return scale(add(extinctionDensity(tf, mid - half * glNode(q)), extinctionDensity(tf, mid + half * glNode(q))),
                 glWeight(q) * half);
}

/// TransferFunction::extinctionIntegral; `piece(x0, x1)` returns integratePiece(x0, x1) (the sum of
/// pieceTerm in order; the device has a warp compute the terms).
template <class Piece>
VX_HOSTDEV inline D4 extinctionIntegral(const DevTf& tf, double x, const Piece& piece) {
    const DevTfPoint& first = tf.p[0];
    if (x <= first.x) return scale(extinctionDensity(tf, first.x - 1.0), x - first.x);
    const DevTfPoint& last = tf.p[tf.n - 1];
    if (x >= last.x) {
        return add(D4{last.er, last.eg, last.eb, last.ea}, scale(extinctionDensity(tf, last.x + 1.0), x - last.x));
    }
    const int k = pieceOf(tf, x);
    const DevTfPoint& pk = tf.p[k];
    const D4 integral = x > pk.x ? piece(pk.x, x) : D4{0.0, 0.0, 0.0, 0.0};
    return add(D4{pk.er, pk.eg, pk.eb, pk.ea}, integral);
}

/// buildLut2D's grid (gridX there).
VX_HOSTDEV inline double gridX(double lo, double hi, int n, int k) {
    return k == n - 1 ? hi : lo + (hi - lo) * double(k) / double(n - 1);
}

/// buildLut2D's entry (i, j) from the grid's x, prefix integrals and densities (the diagonal is
/// meanExtinctionOver(x, x), the density at x), converted to float as the host does.
VX_HOSTDEV inline Vec4f table2DEntry(const double* xs, const D4* prefix, const D4* diag, int i, int j) {
    D4 v;
    if (i == j) {
        v = diag[i];
    } else {
        const double w = xs[j] - xs[i];
        v = scale(add(prefix[j], scale(prefix[i], -1.0)), 1.0 / w);
    }
    return Vec4f(float(v.x), float(v.y), float(v.z), float(v.w));
}

/// TfRangeTable's bin b over a 1D table of n entries: entries e0 … e1.
VX_HOSTDEV inline void binEntries(int b, int n, int& e0, int& e1) {
    const int bins = kRangeBins;
    e0 = int(vxFloor(double(b) * (n - 1) / bins));
    e1 = stdMin(n - 1, int(vxCeil(double(b + 1) * (n - 1) / bins)));
}

/// TfRangeTable's mapping of a value to its bin.
struct RangeMap {
    double lo = 0.0, scale = 0.0;  ///< mLo, mScale
    int entries = 0;               ///< mEntries
};

/// TfRangeTable::binOf.
VX_HOSTDEV inline int binOf(const RangeMap& m, double v) {
    const double top = double(m.entries - 1);
    const double t = (v - m.lo) * m.scale;
    const double u = (t < 0.0) ? 0.0 : (top < t) ? top : t;  // std::clamp(t, 0, top)
    return stdMin(kRangeBins - 1, int(vxFloor(u * kRangeBins / top)));
}

/// ⌊log2 v⌋ for 1 ≤ v ≤ kRangeBins.
VX_HOSTDEV inline int floorLog2(int v) {
    int l = 0;
    while ((2 << l) <= v) ++l;
    return l;
}

/// Max and min over bins i … j (i ≤ j) from the sparse tables st[L][k] over bins k … k + 2^L − 1.
VX_HOSTDEV inline float spanMax(const float* st, int i, int j) {
    const int level = floorLog2(j - i + 1);
    return stdMax(st[level * kRangeBins + i], st[level * kRangeBins + j - (1 << level) + 1]);
}
VX_HOSTDEV inline float spanMin(const float* st, int i, int j) {
    const int level = floorLog2(j - i + 1);
    return stdMin(st[level * kRangeBins + i], st[level * kRangeBins + j - (1 << level) + 1]);
}

/// TransferFunction::maxOpacity / minOpacity.
VX_HOSTDEV inline double tfMaxOpacity(const DevTf& tf, double lo, double hi) {
    if (lo > hi) {
        const double t = lo;
        lo = hi;
        hi = t;
    }
    double m = stdMax(alphaAt(tf, lo), alphaAt(tf, hi));
    for (int k = 0; k < tf.n; ++k) {
        const DevTfPoint& p = tf.p[k];
        if (p.x > lo && p.x < hi) m = stdMax(m, p.a);
        if (p.x == hi) m = stdMax(m, p.a);
    }
    return m;
}
VX_HOSTDEV inline double tfMinOpacity(const DevTf& tf, double lo, double hi) {
    if (lo > hi) {
        const double t = lo;
        lo = hi;
        hi = t;
    }
    double m = stdMin(alphaAt(tf, lo), alphaAt(tf, hi));
    for (int k = 0; k < tf.n; ++k) {
        const DevTfPoint& p = tf.p[k];
        if (p.x > lo && p.x <= hi) m = stdMin(m, p.a);
    }
    return m;
}

/// What SkipPyramid::classify computes for one brick of range [mn, mx]: its class and its
/// minOpacity (the lower α bound when visible, the upper bound rounded up when transparent).
struct BrickClassification {
    std::uint8_t occupancy;
    float minOpacity;
};
VX_HOSTDEV inline BrickClassification classifyBrick(const DevTf& tf, const RangeMap& m, const float* stMax,
                                                    const float* stMin, double widen, float theta, float mn, float mx) {
    const double lo = double(mn) - widen;
    const double hi = double(mx) + widen;
    // TfRangeTable::maxOpacity / minOpacity: swap when vmin > vmax, then the table at the bins.
    const double vmin = lo > hi ? hi : lo, vmax = lo > hi ? lo : hi;
    const int bi = binOf(m, vmin), bj = binOf(m, vmax);
    const double maxAlpha = stdMax(double(spanMax(stMax, bi, bj)), tfMaxOpacity(tf, lo, hi));
    const bool transparent = maxAlpha < double(theta);
    const double minAlpha = stdMin(double(spanMin(stMin, bi, bj)), tfMinOpacity(tf, lo, hi));
    BrickClassification c;
    c.occupancy = transparent ? std::uint8_t(kBrickTransparent) : std::uint8_t(kBrickVisible);
    c.minOpacity = transparent ? ::nextafterf(float(maxAlpha), 1.0f) : float(minAlpha);
    return c;
}

}  // namespace vx::gputables
