// Properties on randomized scenes (issue 4), with fixed seeds reported on failure: no NaN/Inf and
// every pixel written, float32 ≈ float64, skipping on ≡ off, bit-exact for any thread count and
// tile order (CPU; on the CUDA backend: bit-exact when repeated, and float32 ≈ the CPU's
// float64), continuity under a tiny camera nudge and a sub-voxel sweep (no cracks at brick
// faces); and the measured convergence order against the step size.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "stress_scene.h"
#include "stress_tolerances.h"

namespace vx::stress {
namespace {

class RandomScenes : public ::testing::TestWithParam<std::uint64_t> {};

TEST_P(RandomScenes, Properties) {
    VX_STRESS_REQUIRE_BACKEND();
    const Scene s = makeScene(GetParam());
    SCOPED_TRACE("seed " + std::to_string(s.seed) + ": " + s.description);
    const PropertyResult p = checkScene(s);
    ASSERT_TRUE(p.sane) << p.saneMessage;
    if (p.f32VsF64 >= 0) {
        EXPECT_LE(p.f32VsF64, f32Tol(s.options));
    }
    EXPECT_LE(p.skipVsNoSkip, kSkipTol);
    EXPECT_TRUE(p.bitExact) << (VX_STRESS_GPU_TEST ? "GPU: a repeated render differs"
                                                   : "CPU: the thread count changed the image");
    if (p.perturbation >= 0) {
        EXPECT_LE(p.perturbation, perturbationTol(s.options));
    }
    if (p.gpuVsCpuF64 >= 0) {  // CUDA backend: its float32 image against the CPU's float64
        EXPECT_LE(p.gpuVsCpuF64, f32Tol(s.options));
    }
    // CUDA backend, hardware sampler: only the sampler-independent bounds.
    EXPECT_TRUE(p.hwSane) << "hardware sampler: " << p.hwSaneMessage;
    if (p.hwSkipVsNoSkip >= 0) {
        EXPECT_LE(p.hwSkipVsNoSkip, kSkipTol) << "hardware sampler";
    }
}

// 100 fixed seeds, ~10 ms each on 2 cores; vx_stress_random runs thousands more.
INSTANTIATE_TEST_SUITE_P(Stress, RandomScenes, ::testing::Range<std::uint64_t>(1, 101));

TEST(StressProperties, Seed1664ShadedFloat32MatchesFloat64) {
    VX_STRESS_REQUIRE_BACKEND();
    // A case vx_stress_random found (kept here by its seed): a 3 × 1 × 17 slab one voxel thick,
    // shaded; pixel 199's single sample sits on the voxel centre (1, 0, 8), where the gradient
    // vanishes (float64: ~2e-8 HU/mm → unshaded). float32 puts the sample ~1e-7 voxel off and
    // its central differences give ~3e-5 HU/mm, above shading.h's absolute kMinGradient = 1e-6,
    // so float32 shades that sample and float64 does not: the colour differs by ~0.33.
    // The scene is makeScene(1664) of stress_scene.h (libstdc++'s distributions); if the
    // generator changes, this seed no longer names that scene — the hand-made cases in
    // stress_volume_tf_test.cpp and ShadingIsContinuousAcrossAVanishingGradient below remain.
    const Scene s = makeScene(1664);
    RenderOptions o = s.options;
    StressRenderer r(s.volume, 2);
    const auto f32 = renderPoisoned(r, o, s.tf);
    o.float64 = true;
    const auto f64 = renderPoisoned(r, o, s.tf);
    ASSERT_TRUE(imageSane(f32, o.width, o.height));
    EXPECT_GT(meanAlpha(f64), 0.01);
    EXPECT_LE(maxAbsDiff(f32, f64), f32Tol(o)) << s.description;
}

TEST(StressProperties, SkippedSubThetaBricksStayWithinTheSkipTolerance) {
    VX_STRESS_REQUIRE_BACKEND();
    // vx_stress_random found 8 of 20000 scenes (seeds below: composite, "ball in air", skip on vs
    // off up to 0.070) where the air's α was below θ but not zero: every brick of air was
    // transparent, and the samples left out along a long chord added up to far more than 1/255.
    // Each ray now spends a budget of optical depth (skip.h, kSkipOpticalDepthBudget) on the
    // transparent bricks it skips and takes the samples of those it cannot afford. The scenes are
    // makeScene(seed) of stress_scene.h; the hand-made case below does not depend on the generator.
    for (const std::uint64_t seed : {16894u, 1418u, 1495u, 4628u, 5884u, 15392u, 18813u, 19737u}) {
        const Scene s = makeScene(seed);
        SCOPED_TRACE("seed " + std::to_string(seed) + ": " + s.description);
        const PropertyResult p = checkScene(s);
        ASSERT_TRUE(p.sane) << p.saneMessage;
        EXPECT_LE(p.skipVsNoSkip, kSkipTol);
        EXPECT_TRUE(p.bitExact);
        // CUDA backend, hardware sampler: the same skip bound (sampler-independent).
        EXPECT_TRUE(p.hwSane) << "hardware sampler: " << p.hwSaneMessage;
        if (p.hwSkipVsNoSkip >= 0) {
            EXPECT_LE(p.hwSkipVsNoSkip, kSkipTol) << "hardware sampler";
        }
    }

    // A ball in air whose air has α = 0.0019 per mm, just below θ = 0.002: a chord of ~60 mm of
    // air holds α ≈ 0.1, all of it in transparent bricks.
    const std::array<int, 3> dims{33, 33, 33};
    const Volume v = makeVolume(dims, {2, 2, 2}, [](int x, int y, int z) {
        const double r =
            std::sqrt(double((x - 16) * (x - 16) + (y - 16) * (y - 16) + (z - 16) * (z - 16)));
        return r < 5 ? 500 : -1000;
    });
    const TransferFunction tf({{-2000, 0.0019, 0.0019, 0.0019, 0.0019},
                               {0, 0.0019, 0.0019, 0.0019, 0.0019},
                               {100, 0.6, 0.6, 0.3, 0.1},
                               {2000, 0.6, 0.6, 0.3, 0.1}});
    const TransferFunction clearAir({{-2000, 0, 0, 0, 0},
                                     {0, 0, 0, 0, 0},
                                     {100, 0.6, 0.6, 0.3, 0.1},
                                     {2000, 0.6, 0.6, 0.3, 0.1}});
    StressRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 24;
    o.projection = projectionFromCamera(
        cameraForNamedView(NamedView{30, 20, 1.0}, dims, v.indexToPatient, o.width, o.height),
        v.indexToPatient, o.width, o.height);
    for (const bool pre : {false, true}) {
        for (const bool shade : {false, true}) {
            for (const float ert : {1.0f, 0.99f}) {
                for (const auto& bricks :
                     {std::vector<int>{8, 64}, std::vector<int>{2, 4}, std::vector<int>{8}}) {
                    SCOPED_TRACE("pre " + std::to_string(pre) + " shade " + std::to_string(shade) +
                                 " ert " + std::to_string(ert) + " bricks " +
                                 std::to_string(bricks[0]));
                    o.preintegrate = pre;
                    o.shade = shade;
                    o.ertThreshold = ert;
                    o.brickSizes = bricks;
                    o.skip = false;
                    const auto off = renderPoisoned(r, o, tf);
                    o.skip = true;
                    const auto on = renderPoisoned(r, o, tf);
                    ASSERT_TRUE(imageSane(on, o.width, o.height));
                    EXPECT_GT(meanAlpha(off), 0.05);
                    EXPECT_LE(maxAbsDiff(on, off), kSkipTol);
                    // Air of α = 0 still costs nothing: skipping leaves out most of the samples.
                    RenderStats st;
                    const auto clearOn = renderPoisoned(r, o, clearAir, &st);
                    o.skip = false;
                    EXPECT_LE(maxAbsDiff(clearOn, renderPoisoned(r, o, clearAir)), kSkipTol);
                    EXPECT_GT(st.samplesSkipped, st.samplesTaken);
                }
            }
        }
    }
}

TEST(StressProperties, ShadingIsContinuousAcrossAVanishingGradient) {
    VX_STRESS_REQUIRE_BACKEND();
    // vx_stress_random (e.g. seed 3434) found the camera nudge changing a shaded image by ~0.2
    // in float64. Mechanism, reduced: a slab one voxel thick (3 × 1 × 3) with a ridge at x = 1
    // (values 0, 1000, 0 across x), seen along y, so each ray takes one sample where it crosses
    // the slab. Pixels 1e-9 voxel apart straddle the ridge: |∇v| = 500·|x − 1| HU/mm goes from
    // 0 through shading.h's kMinGradient (1e-6). An image must depend continuously on where a
    // sample sits (issue 4: a tiny camera change changes the image only a little).
    const Volume v =
        makeVolume({3, 1, 3}, {1, 1, 1}, [](int x, int, int) { return x == 1 ? 1000 : 0; });
    const TransferFunction tf({{0, 0, 0, 0, 0}, {1000, 0.8, 0.8, 0.4, 0.2}});
    StressRenderer r(v, 2);
    for (bool f64 : {true, false}) {
        // Image x ↔ volume x = 1 + (px − 6)·1e-9 (13 pixels), y ↔ z = 1, depth along +y.
        AffineCamera cam{};
        cam.ex = Vec3d{1e-9, 0, 0};
        cam.ey = Vec3d{0, 0, 1e-9};
        cam.origin = Vec3d{1 - 6.5e-9, -1, 1 - 0.5e-9};
        cam.ez = Vec3d{0, 2, 0};
        RenderOptions o;
        o.projection = cam.projection();
        o.width = 13;
        o.height = 1;
        o.shade = true;
        o.float64 = f64;
        const auto img = renderPoisoned(r, o, tf);
        ASSERT_TRUE(imageSane(img, 13, 1));
        EXPECT_GT(img[3], 0.1f);
        double worst = 0.0;
        for (int px = 1; px < 13; ++px) {
            const std::size_t i = std::size_t(px) * 4;
            worst = std::max(worst, double(std::abs(img[i] - img[i - 4])));
        }
        // Neighbours 1e-9 voxel apart: the colour may move by ~1e-9·|∇(shading)|, far below 1e-3.
        EXPECT_LE(worst, 1e-3) << (f64 ? "float64" : "float32") << ": red " << img[0] << " … "
                               << img[24] << " … " << img[48];
    }
}

TEST(StressProperties, PropertiesCanFail) {
    VX_STRESS_REQUIRE_BACKEND();
    // The checks must be able to fail: a render with one pixel left unwritten, a NaN, or an
    // un-premultiplied colour is caught.
    std::vector<float> img(4 * 4 * 4, 0.0f);
    EXPECT_TRUE(imageSane(img, 4, 4));
    img[17] = std::numeric_limits<float>::quiet_NaN();
    EXPECT_FALSE(imageSane(img, 4, 4));
    img[17] = 0.0f;
    img[16] = 0.5f;  // r > α = 0
    EXPECT_FALSE(imageSane(img, 4, 4));
    // Poisoning: renderPoisoned leaves NaN where nothing is written; a real render writes all.
    const Scene s = makeScene(7);
    StressRenderer r(s.volume, 2);
    const auto out = renderPoisoned(r, s.options, s.tf);
    EXPECT_TRUE(imageSane(out, s.options.width, s.options.height));
    // A scene mostly shows something (the generator is not vacuous).
    int visible = 0;
    for (std::uint64_t seed = 1; seed <= 40; ++seed) {
        const Scene t = makeScene(seed);
        StressRenderer rt(t.volume, 2);
        if (meanAlpha(renderPoisoned(rt, t.options, t.tf)) > 1e-3) ++visible;
    }
    EXPECT_GE(visible, 20);
}

TEST(StressProperties, SubVoxelCameraSweepHasNoCracks) {
    VX_STRESS_REQUIRE_BACKEND();
    // An oblique orthographic camera moved in 40 steps of 0.013 voxel across brick faces of 2, 4
    // and 8 voxels. The image is a Lipschitz function of the shift for a smooth volume and TF, so
    // each step may change a pixel by at most L·0.013; a crack (a sample lost at a brick face)
    // or flicker would jump by a whole sample's α.
    // A textured ball in air: α = 0 at the box faces, so the sample count changing at the exit
    // face (a sample the DESIGN rule takes or not as the chord length crosses a multiple of Δ)
    // adds nothing, and what is left must be continuous.
    const Volume v = makeVolume({33, 30, 28}, {0.8, 0.8, 1.2}, [](int x, int y, int z) {
        const double r = length(Vec3d{x - 16.0, y - 15.0, z - 14.0});
        if (r > 11) return -1000;
        return 400 + int(300 * std::sin(0.21 * x + 0.1 * z) * std::cos(0.17 * y - 0.05 * z));
    });
    const TransferFunction tf(
        {{0, 0, 0, 0, 0}, {300, 0.02, 0.02, 0.01, 0.0}, {700, 0.08, 0.06, 0.05, 0.04}});
    StressRenderer r(v, 2);
    for (const std::vector<int>& bricks : {std::vector<int>{2, 4}, std::vector<int>{8, 64}}) {
        std::vector<float> prev;
        double worstStep = 0.0, worstSkip = 0.0;
        for (int k = 0; k < 40; ++k) {
            AffineCamera cam{};
            cam.ex = Vec3d{1.2, 0.1, 0.05};
            cam.ey = Vec3d{-0.08, 1.1, 0.1};
            cam.ez = Vec3d{6, 8, 40};
            cam.origin = Vec3d{-3 + 0.013 * k, -2 + 0.007 * k, -12};
            RenderOptions o;
            o.projection = cam.projection();
            o.width = o.height = 28;
            o.ertThreshold = 1.0f;
            o.brickSizes = bricks;
            const auto img = renderPoisoned(r, o, tf);
            ASSERT_TRUE(imageSane(img, 28, 28));
            RenderOptions off = o;
            off.skip = false;
            worstSkip = std::max(worstSkip, double(maxAbsDiff(img, renderPoisoned(r, off, tf))));
            if (!prev.empty()) worstStep = std::max(worstStep, double(maxAbsDiff(img, prev)));
            prev = img;
            if (k == 0) {
                EXPECT_GT(meanAlpha(img), 0.1);
            }
        }
        // L: |∇v| ≤ 300·0.27 HU/voxel along the shift inside the ball (≤ 1400 HU/voxel across its
        // surface, where α ≤ 0.005), TF slope ≤ 1.5e-4 α/HU per mm, ≤ 30 mm of ball per ray:
        // dα/dshift ≲ 0.7/voxel → ≤ 0.01 per 0.013-voxel step. A lost sample is ≥ 0.03.
        EXPECT_LE(worstStep, kSweepStepTol) << "bricks " << bricks[0];
        EXPECT_LE(worstSkip, kSkipTol) << "bricks " << bricks[0];
    }
}

// ---- convergence --------------------------------------------------------------------------------

/// α along the z column of a 1 × 1 × 33 volume whose values follow v(z) at voxel centres (linear
/// in between, as trilinear interpolation makes them), by quadrature in double.
double exactColumnAlpha(const TransferFunction& tf, const std::vector<double>& vz) {
    double tau = 0.0;
    const int sub = 4000;
    for (std::size_t k = 0; k + 1 < vz.size(); ++k) {
        for (int i = 0; i < sub; ++i) {
            const double f = (i + 0.5) / sub;
            const double a = tf.evaluate(vz[k] + (vz[k + 1] - vz[k]) * f).w;
            tau += -std::log1p(-a) / sub;  // mm per voxel = 1
        }
    }
    return 1.0 - std::exp(-tau / tf.unitDistance());
}

TEST(StressConvergence, ErrorOrderAgainstStepSize) {
    VX_STRESS_REQUIRE_BACKEND();
    // v(z) = 3200·(z/30)^1.5 at voxel centres: smooth, nonlinear (kinks of the linear interpolant
    // at every voxel). The TF is a smooth bump sampled at 129 keypoints, α = 0 at v = 0 (the ray's
    // start) and α ≈ 0.06 at v = 3200 (its end). Steps Δ = 0.75·2⁻ᵏ are exact in float, divide the
    // 30-voxel chord (the samples span it exactly) and do not land on every voxel centre. Plain
    // sampling counts the end sample's full weight Δ where the integral gives it Δ/2: error ≈
    // Δ·σ(end)/2 — order 1. Pre-integration integrates each segment (the first, degenerate one has
    // α = 0): its error comes from segments that straddle a kink — order 2. A wrong opacity
    // correction (e.g. not scaling by Δ) would not converge at all.
    const int n = 31;
    std::vector<double> vz(n);
    for (int z = 0; z < n; ++z) vz[std::size_t(z)] = 3200.0 * std::pow(z / 30.0, 1.5);
    Volume v(std::array<int, 3>{1, 1, n}, ScalarType::Float32);
    for (int z = 0; z < n; ++z) v.voxels<float>()[std::size_t(z)] = float(vz[std::size_t(z)]);
    for (int z = 0; z < n; ++z) vz[std::size_t(z)] = double(v.voxels<float>()[std::size_t(z)]);
    v.invalidateRange();
    std::vector<TfPoint> pts;
    for (int k = 0; k <= 128; ++k) {
        const double x = 3300.0 * k / 128;
        const double a = 0.06 * 0.5 * (1 - std::cos(3.14159265358979 * std::min(x, 3200.0) / 3200));
        pts.push_back({x, a, a, 0.7 * a, 0.4 * a});
    }
    const TransferFunction tf(pts);
    const double exact = exactColumnAlpha(tf, vz);
    ASSERT_GT(exact, 0.3);
    StressRenderer r(v, 1);
    std::vector<double> steps, errPlain, errPre;
    for (int N : {40, 80, 160, 320, 640}) {
        const double step = 30.0 / N;
        RenderOptions o;
        o.width = o.height = 1;
        o.step = float(step);
        ASSERT_EQ(double(o.step), step);  // 30/N is exact in float for these N
        o.ertThreshold = 1.0f;
        o.float64 = true;
        o.skip = false;
        o.lut1DSize = 65536;  // table error (~1e-9) far below the smallest measured error
        o.lut2DSize = 4096;
        // The pixel centre (0.5, 0.5) maps to x = y = 0.0005: the box of a 1-voxel axis is x = 0,
        // so move the camera's origin to put the pixel centre on it.
        o.projection = AffineCamera{{-0.5e-3, -0.5e-3, -1}, {1e-3, 0, 0}, {0, 1e-3, 0}, {0, 0, 32}}
                           .projection();
        const auto plain = renderPoisoned(r, o, tf);
        o.preintegrate = true;
        const auto pre = renderPoisoned(r, o, tf);
        steps.push_back(step);
        errPlain.push_back(std::abs(double(plain[3]) - exact));
        errPre.push_back(std::abs(double(pre[3]) - exact));
    }
    auto slope = [&](const std::vector<double>& e) {
        // Least-squares slope of log e against log Δ.
        double sx = 0, sy = 0, sxx = 0, sxy = 0;
        const double m = double(e.size());
        for (std::size_t i = 0; i < e.size(); ++i) {
            const double x = std::log(steps[i]), y = std::log(e[i]);
            sx += x;
            sy += y;
            sxx += x * x;
            sxy += x * y;
        }
        return (m * sxy - sx * sy) / (m * sxx - sx * sx);
    };
    for (std::size_t i = 0; i < steps.size(); ++i) {
        std::printf("step %.4f  plain error %.3e  pre-integrated error %.3e\n", steps[i],
                    errPlain[i], errPre[i]);
    }
    const double pPlain = slope(errPlain), pPre = slope(errPre);
    std::printf("measured order: plain %.3f, pre-integrated %.3f\n", pPlain, pPre);
    // Orders with a ±0.2 band: the asymptotic constants are reached from Δ = 0.8 on here.
    EXPECT_NEAR(pPlain, 1.0, 0.2);
    EXPECT_NEAR(pPre, 2.0, 0.3);
    EXPECT_LT(errPre.back(), errPlain.back() / 10);
}

}  // namespace
}  // namespace vx::stress
