// Analytic images (DESIGN.md §8, STYLE.md G9b): a constant slab gives the exact transmittance of
// the discrete sum, MIP/MinIP of a known extreme give it, a clip plane removes exactly half, and
// the shading, ERT and jitter rules hold on volumes where they can be computed by hand.

#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "render_test_util.h"

namespace vx {
namespace {

constexpr int kSide = 16;

struct Slab {
    Volume volume;
    RenderOptions options;
};

/// A 16³ volume of constant value 100 seen along +z, one ray per (x, y) column.
Slab constantSlab(double zSpacing = 1.0, bool float64 = false) {
    Slab s{test::makeInt16Volume({kSide, kSide, kSide}, {1, 1, zSpacing},
                                 [](int, int, int) { return 100; }),
           {}};
    s.options.projection = test::axisAlignedProjection(s.volume.dims, kSide, kSide);
    s.options.width = kSide;
    s.options.height = kSide;
    s.options.ertThreshold = 1.0f;  // off: the discrete sum over every sample
    s.options.float64 = float64;
    return s;
}

/// α after n samples of per-unit opacity a over steps of len mm (unitDistance 1 mm).
double slabAlpha(double a, double lenMm, int n) {
    const double corrected = 1.0 - std::pow(1.0 - a, lenMm);
    return 1.0 - std::pow(1.0 - corrected, n);
}

class SlabTest : public ::testing::TestWithParam<std::tuple<bool, bool, double>> {};

TEST_P(SlabTest, ConstantSlabGivesDiscreteTransmittance) {
    const auto [float64, skip, zSpacing] = GetParam();
    Slab s = constantSlab(zSpacing, float64);
    s.options.skip = skip;
    CpuRenderer renderer(s.volume, 2);
    std::vector<float> img;
    RenderStats stats;
    renderer.render(s.options, test::constantTf(0.1, 0.5), img, &stats);
    // z from 0 to 15 inclusive at Δ = 0.5 voxel: 31 samples of 0.5·zSpacing mm each.
    const double alpha = slabAlpha(0.1, 0.5 * zSpacing, 31);
    for (int i = 0; i < kSide * kSide; ++i) {
        ASSERT_NEAR(img[std::size_t(i) * 4 + 3], alpha, 2e-6) << "pixel " << i;
        ASSERT_NEAR(img[std::size_t(i) * 4 + 0], 0.5 * alpha, 2e-6) << "pixel " << i;
    }
    EXPECT_EQ(stats.samplesTaken, std::uint64_t(31) * kSide * kSide);
    // The continuous limit exp(−σd), σ = −ln(1 − α) per mm, over the 15.5·zSpacing mm the samples
    // stand for, is the same number: the opacity correction is exact for a constant medium.
    const double sigma = -std::log(1.0 - 0.1);
    EXPECT_NEAR(1.0 - img[3], std::exp(-sigma * 15.5 * zSpacing), 2e-6);
}

INSTANTIATE_TEST_SUITE_P(Analytic, SlabTest,
                         ::testing::Combine(::testing::Bool(), ::testing::Bool(),
                                            ::testing::Values(1.0, 2.0, 0.7)));

TEST(Analytic, PreintegratedAndShadedConstantSlabMatchPlain) {
    // T2D(v, v) = T(v); a constant volume has no gradient, so it stays unshaded.
    Slab s = constantSlab();
    CpuRenderer renderer(s.volume, 2);
    std::vector<float> plain, pre, shaded;
    renderer.render(s.options, test::constantTf(0.1), plain);
    s.options.preintegrate = true;
    renderer.render(s.options, test::constantTf(0.1), pre);
    s.options.preintegrate = false;
    s.options.shade = true;
    renderer.render(s.options, test::constantTf(0.1), shaded);
    EXPECT_LE(test::maxAbsDiff(plain, pre), 1e-6f);
    EXPECT_EQ(test::maxAbsDiff(plain, shaded), 0.0f);
}

TEST(Analytic, MipOfAKnownMaximum) {
    // Pixel (8, 8) of a 17-pixel image looks down the column x = y = 8 exactly and samples z = 8.
    Volume v = test::makeInt16Volume({17, 17, 17}, {1, 1, 1}, [](int x, int y, int z) {
        if (x == 8 && y == 8 && z == 8) return 3000;
        return 100 + int(50 * test::hashNoise(x, y, z));
    });
    const TransferFunction ramp({{0, 0, 0, 0, 0}, {4000, 1, 0.5, 0.25, 0}});
    for (bool float64 : {false, true}) {
        for (bool skip : {false, true}) {
            RenderOptions o;
            o.projection = test::axisAlignedProjection(v.dims, 17, 17);
            o.width = o.height = 17;
            o.mode = IntegrationMode::MaximumIntensity;
            o.skip = skip;
            o.float64 = float64;
            o.shade = true;  // ignored: MIP is never shaded
            CpuRenderer r(v, 2);
            std::vector<float> img;
            r.render(o, ramp, img);
            const std::size_t c = (8 * 17 + 8) * 4;
            EXPECT_NEAR(img[c + 3], 0.75, 1e-6);
            EXPECT_NEAR(img[c + 0], 0.375, 1e-6);
            EXPECT_NEAR(img[c + 1], 0.1875, 1e-6);
            float best = 0.0f;
            for (std::size_t i = 3; i < img.size(); i += 4) best = std::max(best, img[i]);
            EXPECT_FLOAT_EQ(best, img[c + 3]);
        }
    }
}

TEST(Analytic, MinIpOfAKnownMinimumAndAverageOfAConstant) {
    Volume v = test::makeInt16Volume({17, 17, 17}, {1, 1, 1}, [](int x, int y, int z) {
        if (x == 8 && y == 8 && z == 4) return -3000;
        return 100 + int(50 * test::hashNoise(x, y, z));
    });
    const TransferFunction down({{-4000, 1, 1, 1, 1}, {4000, 0, 0, 0, 0}});
    RenderOptions o;
    o.projection = test::axisAlignedProjection(v.dims, 17, 17);
    o.width = o.height = 17;
    o.mode = IntegrationMode::MinimumIntensity;
    CpuRenderer r(v, 2);
    std::vector<float> img;
    r.render(o, down, img);
    EXPECT_NEAR(img[(8 * 17 + 8) * 4 + 3], 0.875, 1e-6);

    Slab s = constantSlab();
    CpuRenderer rs(s.volume, 2);
    const TransferFunction ramp({{0, 0, 0, 0, 0}, {400, 1, 1, 0, 0}});
    for (IntegrationMode m : {IntegrationMode::AverageIntensity, IntegrationMode::MaximumIntensity,
                              IntegrationMode::MinimumIntensity}) {
        s.options.mode = m;
        rs.render(s.options, ramp, img);
        for (std::size_t i = 0; i < img.size(); i += 4) {
            ASSERT_NEAR(img[i + 3], 0.25, 1e-6);  // TF(100), α as it is: no step correction
            ASSERT_NEAR(img[i + 0], 0.25, 1e-6);
        }
    }
}

TEST(Analytic, ClipPlaneRemovesExactlyHalf) {
    Slab s = constantSlab();
    CpuRenderer renderer(s.volume, 2);
    std::vector<float> full, half;
    renderer.render(s.options, test::constantTf(0.1), full);
    // Columns sit at x = (px + 0.5)·15/16: the plane x = 7.5 separates px ≤ 7 from px ≥ 8.
    s.options.clipPlanes = {{1, 0, 0, -7.5}};
    renderer.render(s.options, test::constantTf(0.1), half);
    int cleared = 0;
    for (int y = 0; y < kSide; ++y) {
        for (int x = 0; x < kSide; ++x) {
            const std::size_t i = std::size_t(y * kSide + x) * 4;
            if (x < kSide / 2) {
                EXPECT_EQ(half[i + 3], 0.0f);
                ++cleared;
            } else {
                EXPECT_EQ(half[i + 3], full[i + 3]);
            }
        }
    }
    EXPECT_EQ(cleared, kSide * kSide / 2);
    EXPECT_NEAR(test::meanAlpha(half), 0.5 * test::meanAlpha(full), 1e-7);

    // A plane across the rays shortens them, and the sample grid starts at the clipped λ_near:
    // z from 7.5 to 15 is 16 samples.
    s.options.clipPlanes = {{0, 0, 1, -7.5}};
    renderer.render(s.options, test::constantTf(0.1), half);
    EXPECT_NEAR(half[3], slabAlpha(0.1, 0.5, 16), 2e-6);
    // Sixteen planes at once: the tightest pair wins.
    s.options.clipPlanes.clear();
    for (int k = 0; k < kMaxClipPlanes; ++k) s.options.clipPlanes.push_back({0, 0, 1, -0.5 * k});
    renderer.render(s.options, test::constantTf(0.1), half);
    EXPECT_NEAR(half[3], slabAlpha(0.1, 0.5, 16), 2e-6);  // z ≥ 7.5 is the tightest
}

TEST(Analytic, EarlyRayTerminationStopsAtTheThreshold) {
    Slab s = constantSlab();
    s.options.ertThreshold = 0.9f;
    CpuRenderer renderer(s.volume, 2);
    std::vector<float> img;
    RenderStats stats;
    renderer.render(s.options, test::constantTf(0.5), img, &stats);
    // α' = 1 − 0.5^0.5 per sample; 1 − 0.5^(n/2) ≥ 0.9 first at n = 7.
    EXPECT_NEAR(img[3], 1.0 - std::pow(0.5, 3.5), 2e-6);
    EXPECT_EQ(stats.samplesTaken, std::uint64_t(7) * kSide * kSide);
}

TEST(Analytic, JitterShiftsSamplesWithinOneStep) {
    Slab s = constantSlab();
    s.options.jitter = true;
    CpuRenderer renderer(s.volume, 2);
    std::vector<float> img;
    renderer.render(s.options, test::constantTf(0.1), img);
    // λ_j = λ_near + (j + J)·Δ ≤ λ_far: 31 samples for J = 0, 30 for J in (0, 1).
    const double a30 = slabAlpha(0.1, 0.5, 30), a31 = slabAlpha(0.1, 0.5, 31);
    int thirty = 0;
    for (std::size_t i = 3; i < img.size(); i += 4) {
        const bool is30 = std::abs(img[i] - a30) < 2e-6;
        EXPECT_TRUE(is30 || std::abs(img[i] - a31) < 2e-6) << img[i];
        thirty += is30;
    }
    EXPECT_GT(thirty, kSide * kSide / 2);
}

TEST(Analytic, HeadlightShadingFollowsTheGradient) {
    // v = 10·z: the gradient is along the view, |n·l| = 1: rgb = c·(0.1 + 0.7) + 0.2·α.
    // v = 10·x: perpendicular, |n·l| = 0: rgb = 0.1·c.
    for (int axis : {2, 0}) {
        Volume v = test::makeInt16Volume({kSide, kSide, kSide}, {1, 1, 1}, [&](int x, int, int z) {
            return 10 * (axis == 2 ? z : x);
        });
        RenderOptions o;
        o.projection = test::axisAlignedProjection(v.dims, kSide, kSide);
        o.width = o.height = kSide;
        o.shade = true;
        o.ertThreshold = 1.0f;
        const TransferFunction tf = test::constantTf(0.05, 0.5);
        for (bool float64 : {false, true}) {
            o.float64 = float64;
            CpuRenderer r(v, 2);
            std::vector<float> img;
            r.render(o, tf, img);
            const double ratio = axis == 2 ? 0.5 * 0.8 + 0.2 : 0.5 * 0.1;
            const std::size_t c = (8 * kSide + 8) * 4;
            EXPECT_NEAR(img[c + 0] / img[c + 3], ratio, 1e-5) << "axis " << axis;
            EXPECT_NEAR(img[c + 3], slabAlpha(0.05, 0.5, 31), 2e-6);  // shading leaves α alone
        }
    }
}

TEST(Analytic, EveryPixelIsWritten) {
    const Volume v = test::makeCtLikeVolume({24, 26, 20});
    const TransferFunction tf(
        {{-1000, 0, 0, 0, 0}, {-200, 0.02, 0.02, 0.01, 0.01}, {2000, 0.5, 0.5, 0.4, 0.3}});
    CpuRenderer r(v, 3);
    for (IntegrationMode m :
         {IntegrationMode::Composite, IntegrationMode::MaximumIntensity,
          IntegrationMode::MinimumIntensity, IntegrationMode::AverageIntensity}) {
        RenderOptions o;
        o.width = 37;  // not a multiple of the tile size
        o.height = 29;
        o.projection = projectionForNamedView({20, 10, 0.6}, v.dims, v.indexToPatient, 37, 29);
        o.mode = m;
        o.shade = true;
        o.preintegrate = true;
        std::vector<float> img(std::size_t(37 * 29 * 4), std::numeric_limits<float>::quiet_NaN());
        r.render(o, tf, img);
        for (float f : img) {
            ASSERT_TRUE(std::isfinite(f));
            ASSERT_GE(f, 0.0f);
            ASSERT_LE(f, 1.0f + 1e-6f);
        }
        EXPECT_EQ(img[3], 0.0f);  // the corner ray misses the volume at zoom 0.6
        if (m == IntegrationMode::Composite || m == IntegrationMode::MaximumIntensity) {
            EXPECT_GT(img[std::size_t(14 * 37 + 18) * 4 + 3], 0.0f);  // the centre ray hits it
        }
    }
}

}  // namespace
}  // namespace vx

namespace vx {
namespace {

TEST(Analytic, PreintegrationCatchesANarrowBandBetweenSamples) {
    // v = 100·z HU; a TF spike over 715…745 HU lies between the samples at z = 7 and z = 8 (Δ = 1),
    // so per-sample classification misses it while pre-integration sees its mean over [700, 800].
    Volume v = test::makeInt16Volume({kSide, kSide, kSide}, {1, 1, 1},
                                     [](int, int, int z) { return 100 * z; });
    const TransferFunction spike({{0, 0, 0, 0, 0},
                                  {715, 0, 0, 0, 0},
                                  {725, 0.5, 0.5, 0.5, 0.5},
                                  {735, 0.5, 0.5, 0.5, 0.5},
                                  {745, 0, 0, 0, 0}});
    RenderOptions o;
    o.projection = test::axisAlignedProjection(v.dims, kSide, kSide);
    o.width = o.height = kSide;
    o.step = 1.0f;
    o.ertThreshold = 1.0f;
    CpuRenderer r(v, 2);
    std::vector<float> plain, pre, reference;
    r.render(o, spike, plain);
    o.preintegrate = true;
    r.render(o, spike, pre);
    o.preintegrate = false;
    o.step = 0.005f;  // converged per-sample reference
    r.render(o, spike, reference);
    const std::size_t c = (8 * kSide + 8) * 4 + 3;
    EXPECT_EQ(plain[c], 0.0f);
    // The mean extinction over [700, 800]: plateau 10·ln 2 plus two ramps of 10 HU each,
    // ∫ −ln(1 − α) with α linear 0 → 0.5 = 20·[u − u ln u] from u = 0.5 to 1 each; one 1 mm step
    // gives α' = 1 − exp(−σ̄) ≈ 0.1225, the converged answer (averaging α itself gave 0.1).
    const double ramp = 20.0 * (1.0 - (0.5 - 0.5 * std::log(0.5)));
    const double sigmaMean = (10.0 * std::log(2.0) + 2.0 * ramp) / 100.0;
    EXPECT_NEAR(pre[c], 1.0 - std::exp(-sigmaMean), 2e-3);
    EXPECT_NEAR(pre[c], reference[c], 3e-3);
    EXPECT_GT(reference[c], 0.1);
}

}  // namespace
}  // namespace vx
