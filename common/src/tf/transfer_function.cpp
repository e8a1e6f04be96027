#include "vx/tf/transfer_function.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

namespace vx {

namespace {

Vec4d rgbaOf(const TfPoint& p) { return {p.r, p.g, p.b, p.a}; }
Vec4d add(Vec4d a, Vec4d b) { return {a.x + b.x, a.y + b.y, a.z + b.z, a.w + b.w}; }
Vec4d scale(Vec4d a, double s) { return {a.x * s, a.y * s, a.z * s, a.w * s}; }
Vec4d lerp(Vec4d a, Vec4d b, double f) { return add(a, scale(add(b, scale(a, -1.0)), f)); }

std::string pointLabel(std::size_t i) { return "transfer-function point " + std::to_string(i); }

// Pre-multiplied colours may exceed α by rounding in hand-written files (e.g. 0.9 · 0.98).
constexpr double kPremultipliedSlack = 1e-6;

}  // namespace

TransferFunction::TransferFunction() : TransferFunction({TfPoint{}}, 1.0, "transparent") {}

TransferFunction::TransferFunction(std::vector<TfPoint> points, double unitDistance,
                                   std::string name)
    : mPoints(std::move(points)), mUnitDistance(unitDistance), mName(std::move(name)) {
    if (mPoints.empty()) {
        throw std::invalid_argument("A transfer function needs at least one point.");
    }
    if (!(unitDistance > 0.0) || !std::isfinite(unitDistance)) {
        throw std::invalid_argument(
            "The transfer function's unitDistance must be a positive, "
            "finite length in mm.");
    }
    for (std::size_t i = 0; i < mPoints.size(); ++i) {
        const TfPoint& p = mPoints[i];
        for (double v : {p.x, p.a, p.r, p.g, p.b}) {
            if (!std::isfinite(v)) {
                throw std::invalid_argument(pointLabel(i) + " has a value that is not finite.");
            }
        }
        if (p.a < 0.0 || p.a > 1.0) {
            throw std::invalid_argument(pointLabel(i) + " has opacity a outside [0, 1].");
        }
        for (double c : {p.r, p.g, p.b}) {
            if (c < 0.0 || c > p.a + kPremultipliedSlack) {
                throw std::invalid_argument(pointLabel(i) +
                                            " has a colour outside [0, a]; colours "
                                            "must be pre-multiplied (r, g, b <= a).");
            }
        }
        if (i > 0 && p.x < mPoints[i - 1].x) {
            throw std::invalid_argument(pointLabel(i) +
                                        " is not sorted: its x is below the "
                                        "previous point's.");
        }
    }
    mExtPrefix.resize(mPoints.size());
    mExtPrefix[0] = Vec4d{};
    for (std::size_t k = 1; k < mPoints.size(); ++k) {
        mExtPrefix[k] = add(mExtPrefix[k - 1], integratePiece(mPoints[k - 1].x, mPoints[k].x));
    }
    mPrefix.resize(mPoints.size());
    mPrefix[0] = Vec4d{};
    for (std::size_t k = 1; k < mPoints.size(); ++k) {
        const double w = mPoints[k].x - mPoints[k - 1].x;  // 0 at a step: no area
        mPrefix[k] =
            add(mPrefix[k - 1], scale(add(rgbaOf(mPoints[k - 1]), rgbaOf(mPoints[k])), 0.5 * w));
    }
}

TransferFunction TransferFunction::fromJson(const std::string& text) {
    nlohmann::json j;
    try {
        j = nlohmann::json::parse(text);
    } catch (const nlohmann::json::exception& e) {
        throw std::invalid_argument(std::string("The transfer function is not valid JSON: ") +
                                    e.what());
    }
    if (!j.is_object()) throw std::invalid_argument("A transfer function must be a JSON object.");
    if (!j.contains("schema") || !j["schema"].is_string() || j["schema"] != kTfSchema) {
        throw std::invalid_argument(std::string("The transfer function's schema must be \"") +
                                    kTfSchema + "\".");
    }
    double unit = 1.0;
    if (j.contains("unitDistance")) {
        if (!j["unitDistance"].is_number()) {
            throw std::invalid_argument("The transfer function's unitDistance must be a number.");
        }
        unit = j["unitDistance"].get<double>();
    }
    std::string name;
    if (j.contains("name")) {
        if (!j["name"].is_string()) {
            throw std::invalid_argument("The transfer function's name must be a string.");
        }
        name = j["name"].get<std::string>();
    }
    if (!j.contains("points") || !j["points"].is_array()) {
        throw std::invalid_argument("The transfer function needs a \"points\" array.");
    }
    std::vector<TfPoint> points;
    std::size_t i = 0;
    for (const auto& p : j["points"]) {
        if (!p.is_object()) throw std::invalid_argument(pointLabel(i) + " is not an object.");
        TfPoint tp;
        double* fields[5] = {&tp.x, &tp.a, &tp.r, &tp.g, &tp.b};
        const char* names[5] = {"x", "a", "r", "g", "b"};
        for (int f = 0; f < 5; ++f) {
            if (!p.contains(names[f]) || !p[names[f]].is_number()) {
                throw std::invalid_argument(pointLabel(i) + " needs a number \"" + names[f] +
                                            "\".");
            }
            *fields[f] = p[names[f]].get<double>();
        }
        points.push_back(tp);
        ++i;
    }
    return TransferFunction(std::move(points), unit, std::move(name));
}

TransferFunction TransferFunction::load(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) {
        throw std::invalid_argument("Cannot open the transfer-function file " + path.string() +
                                    ".");
    }
    std::stringstream ss;
    ss << in.rdbuf();
    try {
        return fromJson(ss.str());
    } catch (const std::invalid_argument& e) {
        throw std::invalid_argument(path.string() + ": " + e.what());
    }
}

std::string TransferFunction::toJson() const {
    nlohmann::ordered_json j;
    j["schema"] = kTfSchema;
    j["name"] = mName;
    j["unitDistance"] = mUnitDistance;
    nlohmann::ordered_json pts = nlohmann::ordered_json::array();
    for (const TfPoint& p : mPoints) {
        pts.push_back({{"x", p.x}, {"a", p.a}, {"r", p.r}, {"g", p.g}, {"b", p.b}});
    }
    j["points"] = pts;
    return j.dump(2);
}

void TransferFunction::save(const std::filesystem::path& path) const {
    std::ofstream out(path, std::ios::binary);
    if (!out) {
        throw std::invalid_argument("Cannot write the transfer-function file " + path.string() +
                                    ".");
    }
    out << toJson() << '\n';
}

Vec4d TransferFunction::evaluate(double x) const {
    if (x < mPoints.front().x) return rgbaOf(mPoints.front());
    if (x >= mPoints.back().x) return rgbaOf(mPoints.back());
    // The last point with x_k <= x: at a step this picks the later point (right-continuous).
    const auto it = std::upper_bound(mPoints.begin(), mPoints.end(), x,
                                     [](double v, const TfPoint& p) { return v < p.x; });
    const std::size_t k = std::size_t(it - mPoints.begin()) - 1;
    const TfPoint& p0 = mPoints[k];
    const TfPoint& p1 = mPoints[k + 1];  // p1.x > x >= p0.x, so the width is positive
    return lerp(rgbaOf(p0), rgbaOf(p1), (x - p0.x) / (p1.x - p0.x));
}

Vec4d TransferFunction::integral(double x) const {
    const TfPoint& first = mPoints.front();
    if (x <= first.x) return scale(rgbaOf(first), x - first.x);
    const TfPoint& last = mPoints.back();
    if (x >= last.x) return add(mPrefix.back(), scale(rgbaOf(last), x - last.x));
    const auto it = std::upper_bound(mPoints.begin(), mPoints.end(), x,
                                     [](double v, const TfPoint& p) { return v < p.x; });
    const std::size_t k = std::size_t(it - mPoints.begin()) - 1;
    // Trapezoid from the right-hand value at x_k to T(x): exact for a linear piece.
    return add(mPrefix[k], scale(add(rgbaOf(mPoints[k]), evaluate(x)), 0.5 * (x - mPoints[k].x)));
}

namespace {

/// The mean of f over [a, b] (a < b) from the pieces between the keypoints inside it: each piece
/// [s, e] weighs f's value at its midpoint (exact for a linear piece) by (e − s)/(b − a). No prefix
/// difference, so no cancellation however narrow the interval (a step inside it included).
template <class F>
Vec4d meanOverPieces(const std::vector<TfPoint>& pts, double a, double b, const F& f) {
    Vec4d sum{};
    double s = a;
    auto piece = [&](double e) {
        if (e > s) sum = add(sum, scale(f(0.5 * (s + e)), (e - s) / (b - a)));
        s = std::max(s, e);
    };
    for (const TfPoint& p : pts) {
        if (p.x > a && p.x < b) piece(p.x);
    }
    piece(b);
    return sum;
}

}  // namespace

Vec4d TransferFunction::meanOver(double a, double b) const {
    if (a > b) std::swap(a, b);
    if (a == b) return evaluate(a);
    const double span = std::max({1.0, std::abs(a), std::abs(b), xMax() - xMin()});
    // Below ~1e-3 of the scale, I(b) − I(a) loses digits to cancellation; sum the pieces.
    if (b - a <= 1e-3 * span) {
        return meanOverPieces(mPoints, a, b, [&](double x) { return evaluate(x); });
    }
    return scale(add(integral(b), scale(integral(a), -1.0)), 1.0 / (b - a));
}

Vec4d TransferFunction::extinctionDensity(double x) const {
    const Vec4d t = evaluate(x);
    const double a = std::min(t.w, 1.0 - kOpaqueGap);
    // σ/α → 1 as α → 0, so σ·ĉ = rgb·(σ/α) has no singularity where the TF fades out.
    const double sigma = -std::log1p(-a);
    const double ratio = a > 1e-12 ? sigma / a : 1.0;
    return {t.x * ratio, t.y * ratio, t.z * ratio, sigma};
}

Vec4d TransferFunction::integratePiece(double x0, double x1) const {
    if (!(x1 > x0)) return Vec4d{};
    // 8-point Gauss–Legendre on 8 sub-intervals: σ = −ln(1 − α) with α linear is analytic on the
    // piece; the nodes never touch the ends, so the TF's value at a step is never evaluated.
    static constexpr double kNode[4] = {0.1834346424956498, 0.5255324099163290,
                                        0.7966664774136267, 0.9602898564975363};
    static constexpr double kWeight[4] = {0.3626837833783620, 0.3137066458778873,
                                          0.2223810344533745, 0.1012285362903763};
    constexpr int kSub = 8;
    Vec4d sum{};
    const double h = (x1 - x0) / kSub;
    for (int s = 0; s < kSub; ++s) {
        const double mid = x0 + (s + 0.5) * h, half = 0.5 * h;
        for (int q = 0; q < 4; ++q) {
            sum = add(sum, scale(add(extinctionDensity(mid - half * kNode[q]),
                                     extinctionDensity(mid + half * kNode[q])),
                                 kWeight[q] * half));
        }
    }
    return sum;
}

double TransferFunction::extinction(double x) const { return extinctionDensity(x).w; }

Vec4d TransferFunction::extinctionIntegral(double x) const {
    const TfPoint& first = mPoints.front();
    if (x <= first.x) return scale(extinctionDensity(first.x - 1.0), x - first.x);
    const TfPoint& last = mPoints.back();
    if (x >= last.x) {
        return add(mExtPrefix.back(), scale(extinctionDensity(last.x + 1.0), x - last.x));
    }
    const auto it = std::upper_bound(mPoints.begin(), mPoints.end(), x,
                                     [](double v, const TfPoint& p) { return v < p.x; });
    const std::size_t k = std::size_t(it - mPoints.begin()) - 1;
    return add(mExtPrefix[k], integratePiece(mPoints[k].x, x));
}

Vec4d TransferFunction::meanExtinctionOver(double a, double b) const {
    if (a > b) std::swap(a, b);
    const double span = std::max({1.0, std::abs(a), std::abs(b), xMax() - xMin()});
    if (a == b) return extinctionDensity(a);
    // σ is not linear on a piece, but over an interval this narrow the midpoint rule is exact to
    // float precision.
    if (b - a <= 1e-6 * span) {
        return meanOverPieces(mPoints, a, b, [&](double x) { return extinctionDensity(x); });
    }
    return scale(add(extinctionIntegral(b), scale(extinctionIntegral(a), -1.0)), 1.0 / (b - a));
}

double TransferFunction::maxOpacity(double lo, double hi) const {
    if (lo > hi) std::swap(lo, hi);
    double m = std::max(evaluate(lo).w, evaluate(hi).w);
    for (std::size_t k = 0; k < mPoints.size(); ++k) {
        const TfPoint& p = mPoints[k];
        // At a step the left-hand value p.a is reached just below x = p.x.
        if (p.x > lo && p.x < hi) m = std::max(m, p.a);
        if (p.x == hi) m = std::max(m, p.a);
    }
    return m;
}

double TransferFunction::minOpacity(double lo, double hi) const {
    if (lo > hi) std::swap(lo, hi);
    double m = std::min(evaluate(lo).w, evaluate(hi).w);
    for (const TfPoint& p : mPoints) {
        if (p.x > lo && p.x <= hi) m = std::min(m, p.a);
    }
    return m;
}

std::array<double, 2> TransferFunction::zeroOpacityBounds() const {
    constexpr double kInf = std::numeric_limits<double>::infinity();
    const std::size_t n = mPoints.size();
    std::size_t first = 0;
    while (first < n && !(mPoints[first].a > 0.0)) ++first;
    if (first == n) return {kInf, -kInf};
    std::size_t last = n - 1;
    while (!(mPoints[last].a > 0.0)) --last;
    // Below the point before the first visible one every piece joins two points of α = 0 (and
    // below xMin() α is the first point's); above the point after the last, likewise.
    return {first == 0 ? -kInf : mPoints[first - 1].x, last + 1 == n ? kInf : mPoints[last + 1].x};
}

TransferFunction withOpacityScaled(const TransferFunction& tf, double factor) {
    if (!(factor >= 0.0 && factor <= 1.0))
        throw std::invalid_argument("An opacity scale must lie in [0, 1] (got " + std::to_string(factor) + ").");
    std::vector<TfPoint> points = tf.points();
    for (TfPoint& p : points) {
        p.a *= factor;
        p.r *= factor;
        p.g *= factor;
        p.b *= factor;
    }
    return TransferFunction(std::move(points), tf.unitDistance(), tf.name());
}

TfLut1DView TfLut1D::view() const {
    TfLut1DView v;
    v.rgba = rgba.data();
    v.n = int(rgba.size());
    v.lo = lo;
    v.scale = double(v.n - 1) / (hi - lo);
    v.unitDistance = unitDistance;
    return v;
}

TfLut2DView TfLut2D::view() const {
    TfLut2DView v;
    v.rgba = rgba.data();
    v.n = n;
    v.lo = lo;
    v.scale = double(n - 1) / (hi - lo);
    v.unitDistance = unitDistance;
    return v;
}

namespace {

void checkTableArgs(double& lo, double& hi, int n, const char* what) {
    if (n < 2 || n > 65536) {
        throw std::invalid_argument(std::string(what) + " needs between 2 and 65536 entries.");
    }
    if (!std::isfinite(lo) || !std::isfinite(hi) || hi < lo) {
        throw std::invalid_argument(std::string(what) + " needs a finite range with lo <= hi.");
    }
    if (hi == lo) {
        lo -= 0.5;
        hi += 0.5;
    }
}

Vec4f toFloat(const Vec4d& v) { return {float(v.x), float(v.y), float(v.z), float(v.w)}; }

double gridX(double lo, double hi, int n, int k) {
    return k == n - 1 ? hi : lo + (hi - lo) * double(k) / double(n - 1);
}

}  // namespace

TfLut1D buildLut1D(const TransferFunction& tf, double lo, double hi, int n) {
    checkTableArgs(lo, hi, n, "A 1D transfer-function table");
    TfLut1D lut;
    lut.lo = lo;
    lut.hi = hi;
    lut.unitDistance = float(tf.unitDistance());
    lut.rgba.resize(std::size_t(n));
    for (int k = 0; k < n; ++k)
        lut.rgba[std::size_t(k)] = toFloat(tf.evaluate(gridX(lo, hi, n, k)));
    return lut;
}

TfLut2D buildLut2D(const TransferFunction& tf, double lo, double hi, int n) {
    checkTableArgs(lo, hi, n, "A pre-integrated transfer-function table");
    if (n > 4096) {
        throw std::invalid_argument("A pre-integrated table is limited to 4096 × 4096 entries.");
    }
    TfLut2D lut;
    lut.n = n;
    lut.lo = lo;
    lut.hi = hi;
    lut.unitDistance = float(tf.unitDistance());
    std::vector<double> xs(static_cast<std::size_t>(n));
    std::vector<Vec4d> prefix(static_cast<std::size_t>(n));
    for (int k = 0; k < n; ++k) {
        xs[std::size_t(k)] = gridX(lo, hi, n, k);
        prefix[std::size_t(k)] = tf.extinctionIntegral(xs[std::size_t(k)]);
    }
    lut.rgba.resize(std::size_t(n) * std::size_t(n));
    for (int i = 0; i < n; ++i) {
        for (int j = 0; j < n; ++j) {
            Vec4d v;
            if (i == j) {
                v = tf.meanExtinctionOver(xs[std::size_t(i)], xs[std::size_t(i)]);
            } else {
                // Off the diagonal |x_j − x_i| ≥ one grid spacing: the division is
                // well-conditioned.
                const double w = xs[std::size_t(j)] - xs[std::size_t(i)];
                v = scale(add(prefix[std::size_t(j)], scale(prefix[std::size_t(i)], -1.0)),
                          1.0 / w);
            }
            lut.rgba[std::size_t(i) * std::size_t(n) + std::size_t(j)] = toFloat(v);
        }
    }
    return lut;
}

TfRangeTable::TfRangeTable(const TfLut1D& lut, int bins) {
    const int n = int(lut.rgba.size());
    if (n < 2) throw std::invalid_argument("A range table needs a 1D table of 2 or more entries.");
    if (bins < 1 || bins > 1024) {
        throw std::invalid_argument("A range table needs between 1 and 1024 bins.");
    }
    mBins = bins;
    mEntries = n;
    mLo = lut.lo;
    mScale = double(n - 1) / (lut.hi - lut.lo);
    // Bin b covers entry coordinates [b·(n−1)/B, (b+1)·(n−1)/B]; linear interpolation inside it
    // reads entries floor(lower) … ceil(upper).
    std::vector<float> binMax(static_cast<std::size_t>(bins)),
        binMin(static_cast<std::size_t>(bins));
    for (int b = 0; b < bins; ++b) {
        const int e0 = int(std::floor(double(b) * (n - 1) / bins));
        const int e1 = std::min(n - 1, int(std::ceil(double(b + 1) * (n - 1) / bins)));
        float mx = lut.rgba[std::size_t(e0)].w, mn = mx;
        for (int e = e0; e <= e1; ++e) {
            mx = std::max(mx, lut.rgba[std::size_t(e)].w);
            mn = std::min(mn, lut.rgba[std::size_t(e)].w);
        }
        binMax[std::size_t(b)] = mx;
        binMin[std::size_t(b)] = mn;
    }
    mMax.assign(std::size_t(bins) * std::size_t(bins), 0.0f);
    mMin.assign(std::size_t(bins) * std::size_t(bins), 0.0f);
    for (int i = 0; i < bins; ++i) {
        float mx = binMax[std::size_t(i)], mn = binMin[std::size_t(i)];
        for (int j = i; j < bins; ++j) {
            mx = std::max(mx, binMax[std::size_t(j)]);
            mn = std::min(mn, binMin[std::size_t(j)]);
            mMax[std::size_t(i) * std::size_t(bins) + std::size_t(j)] = mx;
            mMin[std::size_t(i) * std::size_t(bins) + std::size_t(j)] = mn;
        }
    }
}

int TfRangeTable::binOf(double v) const {
    const double u = std::clamp((v - mLo) * mScale, 0.0, double(mEntries - 1));
    return std::min(mBins - 1, int(std::floor(u * mBins / double(mEntries - 1))));
}

float TfRangeTable::maxOpacity(double vmin, double vmax) const {
    if (vmin > vmax) std::swap(vmin, vmax);
    return mMax[std::size_t(binOf(vmin)) * std::size_t(mBins) + std::size_t(binOf(vmax))];
}

float TfRangeTable::minOpacity(double vmin, double vmax) const {
    if (vmin > vmax) std::swap(vmin, vmax);
    return mMin[std::size_t(binOf(vmin)) * std::size_t(mBins) + std::size_t(binOf(vmax))];
}

}  // namespace vx
