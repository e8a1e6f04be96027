// Transfer-function model and tables: evaluation, steps, pre-integration (a == b, a ≈ b), range
// tables, JSON load/save and its errors.

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include "render_test_util.h"
#include "vx/tf/transfer_function.h"

namespace vx {
namespace {

TransferFunction stepTf() {
    // α jumps from 0 to 1 at x = 100 (two points share x), colour white pre-multiplied.
    return TransferFunction(
        {{0, 0, 0, 0, 0}, {100, 0, 0, 0, 0}, {100, 1, 1, 1, 1}, {200, 1, 1, 1, 1}});
}

TEST(TransferFunction, PiecewiseLinearAndConstantOutside) {
    const TransferFunction tf({{0, 0, 0, 0, 0}, {10, 0.5, 0.2, 0.3, 0.4}, {20, 0.1, 0.1, 0, 0}});
    EXPECT_DOUBLE_EQ(tf.evaluate(-5).w, 0.0);
    EXPECT_DOUBLE_EQ(tf.evaluate(5).w, 0.25);
    EXPECT_DOUBLE_EQ(tf.evaluate(5).x, 0.1);
    EXPECT_DOUBLE_EQ(tf.evaluate(15).w, 0.3);
    EXPECT_DOUBLE_EQ(tf.evaluate(20).w, 0.1);
    EXPECT_DOUBLE_EQ(tf.evaluate(1e6).w, 0.1);
    EXPECT_DOUBLE_EQ(tf.evaluate(1e6).x, 0.1);
}

TEST(TransferFunction, StepIsRightContinuous) {
    const TransferFunction tf = stepTf();
    EXPECT_DOUBLE_EQ(tf.evaluate(99.999).w, 0.0);
    EXPECT_DOUBLE_EQ(tf.evaluate(100.0).w, 1.0);
    EXPECT_DOUBLE_EQ(tf.evaluate(100.001).w, 1.0);
    EXPECT_DOUBLE_EQ(tf.maxOpacity(0, 99.5), 0.0);
    EXPECT_DOUBLE_EQ(tf.maxOpacity(0, 100), 1.0);
    EXPECT_DOUBLE_EQ(tf.minOpacity(100, 200), 1.0);
}

TEST(TransferFunction, MeanOverStepAndDegenerateIntervals) {
    const TransferFunction tf = stepTf();
    EXPECT_NEAR(tf.meanOver(50, 150).w, 0.5, 1e-12);
    EXPECT_NEAR(tf.meanOver(150, 50).w, 0.5, 1e-12);  // order does not matter
    EXPECT_NEAR(tf.meanOver(0, 400).w, 0.75, 1e-12);  // constant 1 beyond the last point
    EXPECT_NEAR(tf.meanOver(-100, 100).w, 0.0, 1e-12);
    // a == b is T(a) exactly; at the step itself, the right-hand value.
    EXPECT_DOUBLE_EQ(tf.meanOver(42, 42).w, 0.0);
    EXPECT_DOUBLE_EQ(tf.meanOver(100, 100).w, 1.0);
    // a ≈ b on a ramp: T at the midpoint, no blow-up from dividing by a tiny width.
    const TransferFunction ramp({{0, 0, 0, 0, 0}, {1000, 1, 0.5, 0.5, 0.5}});
    for (double eps : {1e-15, 1e-12, 1e-9, 1e-6, 1e-3}) {
        const Vec4d m = ramp.meanOver(300.0, 300.0 + eps);
        EXPECT_NEAR(m.w, 0.3 + 0.5e-3 * eps, 1e-9) << "width " << eps;
        EXPECT_NEAR(m.x, 0.15 + 0.25e-3 * eps, 1e-9) << "width " << eps;
    }
    // Straddling the step with a tiny width stays inside [0, 1].
    const Vec4d s = tf.meanOver(100.0 - 1e-10, 100.0 + 1e-10);
    EXPECT_GE(s.w, 0.0);
    EXPECT_LE(s.w, 1.0);
}

TEST(TransferFunction, Lut1DMatchesEvaluate) {
    const TransferFunction tf({{-1024, 0, 0, 0, 0},
                               {150, 0, 0, 0, 0},
                               {400, 0.15, 0.138, 0.1275, 0.108},
                               {3071, 0.95, 0.95, 0.95, 0.95}});
    const TfLut1D lut = buildLut1D(tf, -1024, 3071, 4096);
    const TfLut1DView v = lut.view();
    for (int k = 0; k < 4096; k += 97) {
        const double x = -1024.0 + 4095.0 * k / 4095.0;
        EXPECT_NEAR(v.lookup(x).w, tf.evaluate(x).w, 1e-6);
        EXPECT_NEAR(v.lookup(float(x)).x, tf.evaluate(x).x, 1e-6);
    }
    // Clamped outside the table.
    EXPECT_FLOAT_EQ(v.lookup(-5000.0f).w, 0.0f);
    EXPECT_FLOAT_EQ(v.lookup(9000.0f).w, 0.95f);
}

TEST(TransferFunction, Lut1DStepResolvesWithinOneEntry) {
    const TfLut1D lut = buildLut1D(stepTf(), 0, 200, 201);  // one entry per unit
    const TfLut1DView v = lut.view();
    EXPECT_FLOAT_EQ(v.lookup(99.0f).w, 0.0f);
    EXPECT_FLOAT_EQ(v.lookup(100.0f).w, 1.0f);
    EXPECT_NEAR(v.lookup(99.5f).w, 0.5f, 1e-6);  // the table ramps over one entry
    EXPECT_FLOAT_EQ(v.lookup(150.0f).w, 1.0f);
}

TEST(TransferFunction, Lut2DIsTheMeanExtinctionAndDiagonalIsSigma) {
    const TransferFunction tf({{0, 0, 0, 0, 0},
                               {40, 0.8, 0.4, 0.2, 0.1},
                               {40, 0.1, 0.1, 0, 0},
                               {100, 0.6, 0.3, 0.3, 0.3}});
    const int n = 101;
    const TfLut2D lut = buildLut2D(tf, 0, 100, n);
    auto sigma = [&](double x) { return -std::log1p(-tf.evaluate(x).w); };
    for (int i = 0; i < n; i += 7) {
        for (int j = 0; j < n; j += 5) {
            const Vec4f& e = lut.rgba[std::size_t(i) * n + j];
            const Vec4d ref = tf.meanExtinctionOver(i, j);
            EXPECT_NEAR(e.w, ref.w, 1e-6) << i << "," << j;
            EXPECT_NEAR(e.x, ref.x, 1e-6) << i << "," << j;
            // Symmetric: the mean does not depend on the direction of the segment.
            EXPECT_FLOAT_EQ(e.w, lut.rgba[std::size_t(j) * n + i].w);
        }
        EXPECT_NEAR(lut.rgba[std::size_t(i) * n + i].w, sigma(i), 1e-6);
    }
    // Exact: α linear from 0.1 to 0.6 over [40, 100]: ∫ −ln(1 − α) dx = (60/0.5)·[u − u ln u]
    // from u = 0.4 to 0.9.
    auto g = [](double u) { return u - u * std::log(u); };
    EXPECT_NEAR(tf.meanExtinctionOver(40, 100).w, (g(0.9) - g(0.4)) / 0.5, 1e-10);
    // Colour: ĉ = r/α, so σ·ĉ on the piece [40, 100] is r·σ/α; at a point it is r·σ/α.
    EXPECT_NEAR(tf.meanExtinctionOver(70, 70).x, 0.2 * sigma(70) / 0.35, 1e-12);
    // The mean extinction exceeds the extinction of the mean α (Jensen): the flaw of averaging α.
    EXPECT_GT(tf.meanExtinctionOver(40, 100).w, -std::log1p(-tf.meanOver(40, 100).w) + 0.01);
    // The view's bilinear lookup on grid points returns the entries.
    const TfLut2DView v = lut.view();
    EXPECT_NEAR(v.lookup(10.0, 70.0).w, tf.meanExtinctionOver(10, 70).w, 1e-6);
    EXPECT_NEAR(v.lookup(55.0f, 55.0f).w, sigma(55), 1e-6);
    // Near the diagonal on a smooth piece, entries approach σ (no division blow-up).
    EXPECT_NEAR(lut.rgba[std::size_t(70) * n + 71].w, sigma(70.5), 1e-4);
}

TEST(TransferFunction, RangeTableBoundsAndNarrowBand) {
    // A narrow visible band the TR's mean test would hide: mean over [0, 1000] ≈ 0.001 < θ.
    const TransferFunction tf({{0, 0, 0, 0, 0},
                               {500, 0, 0, 0, 0},
                               {501, 1, 1, 1, 1},
                               {502, 0, 0, 0, 0},
                               {1000, 0, 0, 0, 0}});
    EXPECT_LT(tf.meanOver(0, 1000).w, 0.002);
    const TfLut1D lut = buildLut1D(tf, 0, 1000, 4001);
    const TfRangeTable range(lut, 64);
    EXPECT_GE(range.maxOpacity(0, 1000), 0.99f);
    EXPECT_GE(range.maxOpacity(498, 499), 0.0f);
    EXPECT_FLOAT_EQ(range.maxOpacity(0, 400), 0.0f);
    EXPECT_FLOAT_EQ(range.minOpacity(0, 1000), 0.0f);
    // Conservative against the exact maximum over many random ranges.
    for (int k = 0; k < 2000; ++k) {
        const double a = 500.0 * (1.0 + test::hashNoise(k, 1, 2));
        const double b = 500.0 * (1.0 + test::hashNoise(k, 3, 4));
        EXPECT_GE(double(range.maxOpacity(a, b)) + 1e-7, tf.maxOpacity(a, b)) << a << " " << b;
        EXPECT_LE(double(range.minOpacity(a, b)) - 1e-7, tf.minOpacity(a, b)) << a << " " << b;
    }
}

TEST(TransferFunction, Validation) {
    EXPECT_THROW(TransferFunction(std::vector<TfPoint>{}), std::invalid_argument);
    EXPECT_THROW(TransferFunction({{10, 0, 0, 0, 0}, {5, 0, 0, 0, 0}}), std::invalid_argument);
    EXPECT_THROW(TransferFunction({{0, 0.5, 0.6, 0, 0}}), std::invalid_argument);  // r > a
    EXPECT_THROW(TransferFunction({{0, 1.5, 0, 0, 0}}), std::invalid_argument);
    EXPECT_THROW(TransferFunction({{0, -0.1, 0, 0, 0}}), std::invalid_argument);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    EXPECT_THROW(TransferFunction({{nan, 0, 0, 0, 0}}), std::invalid_argument);
    EXPECT_THROW(TransferFunction({{0, nan, 0, 0, 0}}), std::invalid_argument);
    EXPECT_THROW(TransferFunction({{0, 0, 0, 0, 0}}, 0.0), std::invalid_argument);
    try {
        TransferFunction({{0, 0, 0, 0, 0}, {10, 0.2, 0, 0, 0}, {5, 0, 0, 0, 0}});
        FAIL() << "unsorted points accepted";
    } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("point 2"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("sorted"), std::string::npos) << e.what();
    }
}

TEST(TransferFunction, JsonErrors) {
    const auto bad = [](const std::string& s) {
        EXPECT_THROW(TransferFunction::fromJson(s), std::invalid_argument) << s;
    };
    bad("not json");
    bad(R"({"schema": "voxcast.tf/2", "points": [{"x": 0, "a": 0, "r": 0, "g": 0, "b": 0}]})");
    bad(R"({"points": [{"x": 0, "a": 0, "r": 0, "g": 0, "b": 0}]})");
    bad(R"({"schema": "voxcast.tf/1"})");
    bad(R"({"schema": "voxcast.tf/1", "points": [{"x": 0, "a": 0, "r": 0, "g": 0}]})");
    bad(R"({"schema": "voxcast.tf/1", "points": [{"x": "0", "a": 0, "r": 0, "g": 0, "b": 0}]})");
    bad(R"({"schema": "voxcast.tf/1", "points": [{"x": NaN, "a": 0, "r": 0, "g": 0, "b": 0}]})");
    bad(R"({"schema": "voxcast.tf/1", "points": [{"x": 1, "a": 0, "r": 0, "g": 0, "b": 0},
                                                 {"x": 0, "a": 0, "r": 0, "g": 0, "b": 0}]})");
    bad(R"({"schema": "voxcast.tf/1", "points": [{"x": 0, "a": 0.2, "r": 0.3, "g": 0, "b": 0}]})");
    bad(R"({"schema": "voxcast.tf/1", "unitDistance": -1,
            "points": [{"x": 0, "a": 0, "r": 0, "g": 0, "b": 0}]})");
    EXPECT_THROW(TransferFunction::load("/nonexistent/tf.json"), std::invalid_argument);
}

TEST(TransferFunction, PresetsLoadAndRoundTrip) {
    if (!std::filesystem::exists(test::presetPath("bones"))) {
        GTEST_SKIP() << "The stand-in presets are not at " << test::presetPath("bones")
                     << "; set VOXCAST_SHARED_DIR to the shared/ folder.";
    }
    for (const std::string& name : test::presetNames()) {
        const TransferFunction tf = TransferFunction::load(test::presetPath(name));
        EXPECT_GE(tf.points().size(), 2u) << name;
        EXPECT_DOUBLE_EQ(tf.unitDistance(), 1.0) << name;
        const TransferFunction back = TransferFunction::fromJson(tf.toJson());
        EXPECT_EQ(back, tf) << name;
        EXPECT_EQ(back.name(), tf.name()) << name;
        const auto tmp = std::filesystem::temp_directory_path() / ("vx_tf_" + name + ".json");
        tf.save(tmp);
        EXPECT_EQ(TransferFunction::load(tmp), tf) << name;
        std::filesystem::remove(tmp);
    }
    // Bones: transparent up to 150 HU, visible above.
    const TransferFunction bones = TransferFunction::load(test::presetPath("bones"));
    EXPECT_DOUBLE_EQ(bones.maxOpacity(-1024, 150), 0.0);
    EXPECT_GT(bones.maxOpacity(151, 3071), 0.9);
}

}  // namespace
}  // namespace vx
