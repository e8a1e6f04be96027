// The CPU gradient volume (kernels/cpu/gradient_volume.h): its central differences against the
// on-the-fly ones of TrilinearSampler, and shaded frames with it against frames without it.

#include "gradient_volume.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>

#include "render_test_util.h"

namespace vx {
namespace {

// The float paths differ from each other and from exact arithmetic only by rounding: every D is
// an integer (exact in float), each path is 7 lerps per component (fused: the same lerps in another
// order; near faces: two 7-lerp samples subtracted), each lerp rounding once at magnitudes ≤ the
// volume's value span. So |error| ≤ ~16 float ulps of the span; we name the bound
// 16 · FLT_EPSILON · span (span 4095 HU: 7.8e-3 HU against gradients of 1–4000 HU/voxel).
double gradientBound(double span) { return 16.0 * double(FLT_EPSILON) * span; }

/// A CT-like int16 volume of the given dims: noise over a range of 4095 HU (so every voxel
/// difference is large and random).
Volume noiseVolume(std::array<int, 3> dims, std::uint32_t seed) {
    return test::makeInt16Volume(dims, {0.8, 0.9, 1.7}, [&](int x, int y, int z) {
        return int(std::lround(1023.5 + 2047.5 * test::hashNoise(x, y, z, seed)));
    });
}

void expectSameDifferences(const Volume& v, int points, std::uint32_t seed) {
    const VolumeView<std::int16_t> view = v.view<std::int16_t>();
    const GradientVolume gv(view, nullptr);
    const GradientSampler<float> fast{{view}, gv.data()};
    const TrilinearSampler<std::int16_t, float> onTheFly{view};
    const TrilinearSampler<std::int16_t, double> exact{view};
    const auto range = v.valueRange();
    const double bound = gradientBound(range[1] - range[0]);
    std::mt19937 rng(seed);
    // Inside the box, on its faces and edges (where the six-tap path clamps), and in the first and
    // last cells.
    auto coordinate = [&](int n) {
        const double hi = double(n - 1);
        switch (rng() % 6) {
            case 0:
                return 0.0;
            case 1:
                return hi;
            case 2:
                return std::uniform_real_distribution<double>(0.0, std::min(1.0, hi))(rng);
            case 3:
                return std::uniform_real_distribution<double>(std::max(0.0, hi - 1.0), hi)(rng);
            default:
                return std::uniform_real_distribution<double>(0.0, hi)(rng);
        }
    };
    double worst = 0;
    for (int k = 0; k < points; ++k) {
        const Vec3<float> p(float(coordinate(v.dims[0])), float(coordinate(v.dims[1])),
                            float(coordinate(v.dims[2])));
        const Vec3<float> a = fast.centralDifference(p);
        const Vec3<float> b = onTheFly.centralDifference(p);
        const Vec3<double> e = exact.centralDifference(Vec3<double>(p));
        for (int c = 0; c < 3; ++c) {
            worst = std::max(worst, std::abs(double(a[c]) - e[c]));
            ASSERT_LE(std::abs(double(a[c]) - e[c]), bound)
                << "axis " << c << " at " << p.x << ", " << p.y << ", " << p.z;
            ASSERT_LE(std::abs(double(a[c]) - double(b[c])), 2 * bound)
                << "axis " << c << " at " << p.x << ", " << p.y << ", " << p.z;
        }
        ASSERT_EQ(fast(p), onTheFly(p));  // values are the base sampler's (the same code)
    }
    // The fourth lane holds the voxel value.
    for (std::size_t i = 0; i < v.voxelCount(); ++i)
        ASSERT_EQ(gv.data()[4 * i + 3], view.voxels[i]);
    ::testing::Test::RecordProperty("worstAbsError", std::to_string(worst));
    std::printf("[ gradient volume: worst |error| %.3g, bound %.3g ]\n", worst, bound);
}

TEST(GradientVolume, EqualsTheOnTheFlyCentralDifferences) {
    expectSameDifferences(noiseVolume({23, 17, 19}, 3), 20000, 1);
}

TEST(GradientVolume, EqualsTheOnTheFlyCentralDifferencesOnThinVolumes) {
    // Axes of 1, 2 and 3 voxels: no interior at all, so every point takes the clamped taps.
    for (const std::array<int, 3> dims :
         {std::array<int, 3>{1, 9, 7}, std::array<int, 3>{2, 3, 5}, std::array<int, 3>{6, 1, 2},
          std::array<int, 3>{3, 4, 1}, std::array<int, 3>{1, 1, 1}}) {
        SCOPED_TRACE(testing::Message() << dims[0] << "×" << dims[1] << "×" << dims[2]);
        expectSameDifferences(noiseVolume(dims, 7), 2000, 2);
    }
}

TEST(GradientVolume, ExtremeValuesWithinTheSpanLimit) {
    // A span of exactly 32767 (the limit of fits()): differences reach ±32767 without wrapping.
    EXPECT_TRUE(GradientVolume::fits(-1024, 31743));
    EXPECT_FALSE(GradientVolume::fits(-1024, 31744));
    const Volume v = test::makeInt16Volume({9, 8, 7}, {1, 1, 1}, [](int x, int y, int z) {
        return ((x + y + z) % 2) ? 31743 : -1024;
    });
    expectSameDifferences(v, 5000, 3);
}

// Shaded frames with the gradient volume against frames without it, on the CT-like volume: the
// samples are the same, the gradient differs by rounding (above), which moves a normalised normal
// by ~1e-6 where |∇| ≥ 1 HU/voxel and the shading by less. 1e-5 on the worst channel (the
// float32-vs-float64 tolerance of render_precision_test.cpp is 1e-4), 1e-7 on the mean.
TEST(GradientVolume, ShadedFramesMatchTheOnTheFlyGradient) {
    const Volume v = test::makeCtLikeVolume();
    const TransferFunction tf({{-1024, 0, 0, 0, 0},
                               {-200, 0, 0, 0, 0},
                               {-100, 0.01, 0.009, 0.006, 0.004},
                               {60, 0.03, 0.03, 0.01, 0.01},
                               {300, 0.06, 0.05, 0.03, 0.03},
                               {1200, 0.5, 0.48, 0.46, 0.42},
                               {3071, 0.9, 0.9, 0.9, 0.9}});
    CpuRenderer r(v, 2);
    for (const bool pre : {false, true}) {
        for (const NamedView& view :
             {NamedView{0, 0, 1}, NamedView{35, 20, 1.4}, NamedView{200, -40, 2}}) {
            RenderOptions o;
            o.width = o.height = 48;
            o.projection = projectionForNamedView(view, v.dims, v.indexToPatient, 48, 48);
            o.shade = true;
            o.preintegrate = pre;
            o.ertThreshold = 1.0f;
            std::vector<float> with, without;
            RenderStats sw, so;
            r.render(o, tf, with, &sw);
            o.gradientVolume = false;
            r.render(o, tf, without, &so);
            std::printf("[ shaded frame, pre %d: max |with - without| %.3g, mean %.3g ]\n",
                        int(pre), double(test::maxAbsDiff(with, without)),
                        test::meanAbsDiff(with, without));
            EXPECT_LE(test::maxAbsDiff(with, without), 1e-5f) << "pre " << pre;
            EXPECT_LE(test::meanAbsDiff(with, without), 1e-7) << "pre " << pre;
            EXPECT_EQ(sw.samplesTaken, so.samplesTaken);
            EXPECT_GT(test::meanAlpha(with), 0.05);  // the frame shows something
        }
    }
}

TEST(GradientVolume, VolumesBeyondTheSpanRenderWithoutIt) {
    // Values spanning more than 32767: the renderer falls back to the on-the-fly differences, so
    // the frames with and without the option are bit-identical.
    const Volume v = test::makeInt16Volume({20, 18, 16}, {1, 1, 1}, [](int x, int y, int z) {
        return (x * 7 + y * 3 + z) % 11 == 0 ? 32000 : -20000 + 300 * x;
    });
    const TransferFunction tf({{-20000, 0, 0, 0, 0}, {32000, 0.4, 0.4, 0.3, 0.2}});
    CpuRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 32;
    o.projection = projectionForNamedView({20, 10, 1}, v.dims, v.indexToPatient, 32, 32);
    o.shade = true;
    std::vector<float> with, without;
    r.render(o, tf, with);
    o.gradientVolume = false;
    r.render(o, tf, without);
    EXPECT_EQ(test::maxAbsDiff(with, without), 0.0f);
}

}  // namespace
}  // namespace vx
