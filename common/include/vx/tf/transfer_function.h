#pragma once
/// @file transfer_function.h
/// The host transfer-function model (DESIGN.md §3, TR §3): keypoints (x, α, r, g, b), colours
/// pre-multiplied, piecewise linear in the scalar value x, constant outside the end points; two
/// points may share an x (a step; the function takes the later point's value at the step). JSON
/// format `voxcast.tf/1`. Builds the tables the kernels read (tf_lut.h).

#include <array>
#include <filesystem>
#include <string>
#include <vector>

#include "vx/core/math.h"
#include "vx/tf/tf_lut.h"

namespace vx {

/// One keypoint. Colours are pre-multiplied: 0 ≤ r, g, b ≤ a ≤ 1.
struct TfPoint {
    double x = 0.0;  ///< scalar value (HU for CT)
    double a = 0.0;  ///< opacity per unitDistance mm
    double r = 0.0, g = 0.0, b = 0.0;
    bool operator==(const TfPoint&) const = default;
};

/// The JSON schema tag this code reads and writes.
inline constexpr const char* kTfSchema = "voxcast.tf/1";

class TransferFunction {
public:
    /// A transparent function (one point at 0 with α = 0).
    TransferFunction();
    /// Validates and stores the points. Throws std::invalid_argument naming the first bad point:
    /// no points, x not sorted ascending, a value not finite, a outside [0, 1], r, g or b outside
    /// [0, a], or unitDistance not positive and finite.
    explicit TransferFunction(std::vector<TfPoint> points, double unitDistance = 1.0,
                              std::string name = {});

    /// Parses a `voxcast.tf/1` document. Throws std::invalid_argument (bad JSON, wrong schema,
    /// missing fields, or any error of the constructor).
    static TransferFunction fromJson(const std::string& text);
    /// Reads a `voxcast.tf/1` file. Throws std::invalid_argument naming the file.
    static TransferFunction load(const std::filesystem::path& path);
    std::string toJson() const;
    void save(const std::filesystem::path& path) const;

    const std::vector<TfPoint>& points() const { return mPoints; }
    double unitDistance() const { return mUnitDistance; }
    const std::string& name() const { return mName; }
    /// [first x, last x] of the keypoints.
    double xMin() const { return mPoints.front().x; }
    double xMax() const { return mPoints.back().x; }

    /// T(x) as {r, g, b, a}.
    Vec4d evaluate(double x) const;
    /// ∫ T from xMin() to x (negative below xMin()), exact for the piecewise-linear function.
    Vec4d integral(double x) const;
    /// The mean of T over [a, b] (either order); T(a) when a ≈ b (no division by a tiny width).
    Vec4d meanOver(double a, double b) const;
    /// Extinction σ(x) = −ln(1 − α(x)) per unitDistance mm (α capped at 1 − kOpaqueGap, so an
    /// opaque point has a large finite σ). The continuous model every renderer converges to: a
    /// step of len mm has α' = 1 − exp(−σ·len/unit), emitting the un-premultiplied colour ĉ = rgb/α.
    double extinction(double x) const;
    /// {∫ σ·ĉ (r, g, b), ∫ σ} from xMin() to x: the emission and extinction densities integrated
    /// over the value (negative below xMin()). σ is not piecewise linear, so each linear piece is
    /// integrated by Gauss–Legendre quadrature (relative error ~1e-12 on the presets' pieces).
    Vec4d extinctionIntegral(double x) const;
    /// The mean of {σ·ĉ, σ} over [a, b] (either order); the values at the midpoint when a ≈ b.
    Vec4d meanExtinctionOver(double a, double b) const;
    /// 1 − α below which extinction is capped: σ ≤ −ln(1e-12) ≈ 27.6 per unitDistance (the
    /// kernels' TfPreintegrated::kMaxExtinction).
    static constexpr double kOpaqueGap = 1e-12;

    /// The exact maximum (or minimum) of α over [lo, hi].
    double maxOpacity(double lo, double hi) const;
    double minOpacity(double lo, double hi) const;
    /// {lo, hi} with α(x) = 0 for every x < lo and every x > hi (so colour 0 too: colours are
    /// pre-multiplied): −∞ / +∞ where α > 0 reaches that end; {+∞, −∞} when α is 0 everywhere.
    std::array<double, 2> zeroOpacityBounds() const;

    bool operator==(const TransferFunction& o) const {
        return mPoints == o.mPoints && mUnitDistance == o.mUnitDistance;
    }

private:
    std::vector<TfPoint> mPoints;
    std::vector<Vec4d> mPrefix;  ///< ∫ T from xMin() to points[k].x
    std::vector<Vec4d> mExtPrefix;  ///< extinctionIntegral(points[k].x)
    /// {σ·ĉ, σ} at x, on the piece that starts at point k (k = −1: before the first point).
    Vec4d extinctionDensity(double x) const;
    /// ∫ {σ·ĉ, σ} over [x0, x1] ⊂ one linear piece.
    Vec4d integratePiece(double x0, double x1) const;
    double mUnitDistance = 1.0;
    std::string mName;
};

/// `tf` with every point's opacity and (pre-multiplied) colour times `factor` ∈ [0, 1]: the same
/// colours, fainter; unitDistance kept, so it can serve as a segment TF beside `tf` (a faded
/// segment in one-click navigation, navigate.h). Throws std::invalid_argument for another factor.
TransferFunction withOpacityScaled(const TransferFunction& tf, double factor);

/// Host owner of a 1D table (see TfLut1DView).
struct TfLut1D {
    std::vector<Vec4f> rgba;
    double lo = 0.0, hi = 1.0;
    float unitDistance = 1.0f;
    TfLut1DView view() const;
};

/// Host owner of a pre-integrated 2D table (see TfLut2DView).
struct TfLut2D {
    std::vector<Vec4f> rgba;
    int n = 0;
    double lo = 0.0, hi = 1.0;
    float unitDistance = 1.0f;
    TfLut2DView view() const;
};

/// Samples T at n ≥ 2 points spanning [lo, hi] (lo < hi; a degenerate range is widened by ±0.5).
TfLut1D buildLut1D(const TransferFunction& tf, double lo, double hi, int n);
/// The pre-integrated table on an n × n grid over [lo, hi], from prefix integrals in double (grid
/// points are distinct off the diagonal, so no entry divides by less than one grid spacing).
/// @warning The entries are in extinction form, not T2D's mean RGBA: {mean σ·ĉ (r, g, b), mean σ}
/// over [a, b] (see TransferFunction::meanExtinctionOver). Averaging α itself underestimates a
/// segment's opacity wherever α varies within it (1 − α is not linear in optical depth); this
/// form makes a segment's α' = 1 − exp(−mean σ · len/unit) exact for a linear segment.
TfLut2D buildLut2D(const TransferFunction& tf, double lo, double hi, int n);

/// The widest-opacity-in-range table used to classify bricks (OSPRay's maxOpacityInRange):
/// `bins` bins over a 1D table's entries; the answer bounds the table's interpolated α over a value
/// range from above (max) or below (min), never the other way.
class TfRangeTable {
public:
    TfRangeTable() = default;
    TfRangeTable(const TfLut1D& lut, int bins);
    /// An upper bound of the 1D table's α over [vmin, vmax].
    float maxOpacity(double vmin, double vmax) const;
    /// A lower bound of the 1D table's α over [vmin, vmax].
    float minOpacity(double vmin, double vmax) const;
    int bins() const { return mBins; }

private:
    int binOf(double v) const;
    std::vector<float> mMax, mMin;  ///< bins × bins, [i][j] for i ≤ j
    int mBins = 0;
    int mEntries = 0;
    double mLo = 0.0, mScale = 0.0;
};

}  // namespace vx
