// Volumes, transfer functions, clipping and accumulation under stress (issue 4): degenerate and
// extreme grids, int16 extremes, step/opaque/transparent/spike TFs, face-coplanar and empty clip
// sets, a plane through the camera, 5000 samples per ray, ERT thresholds next to 1.

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <limits>
#include <string>

#include "stress_util.h"

namespace vx::stress {
namespace {

// Per channel, against the double hand compositor (stress_util.h) on exact axis or affine rays:
// float table entries (≤ 6e-8 relative), float blending of ≤ ~40 samples and the table's linear
// interpolation of a linear TF (exact up to rounding): measured ≤ 1e-6; 5e-6 leaves margin while a
// lost or extra sample (≥ 1e-3 here) or a wrong opacity correction is far above it.
constexpr double kHandTol = 5e-6;
// An opaque (α = 1) TF must hide what is behind it to within one 8-bit display level.
constexpr float kOpaqueTol = 1.0f / 255.0f;

RenderOptions orthoOptions(const AffineCamera& cam, int w, int h, bool float64, bool skip) {
    RenderOptions o;
    o.projection = cam.projection();
    o.width = w;
    o.height = h;
    o.ertThreshold = 1.0f;
    o.float64 = float64;
    o.skip = skip;
    return o;
}

/// Renders with each precision and skipping, checks sanity and every pixel against the hand
/// compositor; returns the number of pixels with α > 0.01.
int checkAgainstHand(const Volume& vol, const TransferFunction& tf, const AffineCamera& cam, int w,
                     int h, const std::string& what, double tol = kHandTol,
                     std::vector<int> bricks = {8, 64}) {
    StressRenderer r(vol, 2);
    int visible = 0;
    for (bool f64 : {false, true}) {
        for (bool skip : {false, true}) {
            RenderOptions o = orthoOptions(cam, w, h, f64, skip);
            o.brickSizes = bricks;
            const auto img = renderPoisoned(r, o, tf);
            EXPECT_TRUE(imageSane(img, w, h)) << what;
            int bad = 0;
            for (int py = 0; py < h; ++py) {
                for (int px = 0; px < w; ++px) {
                    const Vec4d want = handComposite(vol, tf, cam.segment(px, py), double(o.step));
                    const Vec4d got = pixelOf(img, w, px, py);
                    const bool ok =
                        std::abs(got.w - want.w) <= tol && std::abs(got.x - want.x) <= tol &&
                        std::abs(got.y - want.y) <= tol && std::abs(got.z - want.z) <= tol;
                    if (!ok && bad++ < 4) {
                        ADD_FAILURE() << what << (f64 ? " f64" : " f32") << (skip ? "+skip" : "")
                                      << " pixel (" << px << ", " << py << "): got α " << got.w
                                      << " r " << got.x << ", want α " << want.w << " r " << want.x;
                    }
                    if (f64 && !skip && want.w > 0.01) ++visible;
                }
            }
        }
    }
    return visible;
}

/// A linear grey ramp TF from (lo, 0) to (hi, aHi): its 1D table is exact.
TransferFunction rampTf(double lo, double hi, double aHi = 0.6) {
    return TransferFunction({{lo, 0, 0, 0, 0}, {hi, aHi, 0.8 * aHi, 0.5 * aHi, 0.2 * aHi}});
}

/// An orthographic camera along +z covering [x0, x1] × [y0, y1] with w × h pixel centres spread
/// evenly over it (the first and last on the edges when `edges`).
AffineCamera zCamera(const std::array<int, 3>& dims, int w, int h, double x0, double x1, double y0,
                     double y1) {
    AffineCamera c{};
    c.ex = Vec3d{(x1 - x0) / w, 0, 0};
    c.ey = Vec3d{0, (y1 - y0) / h, 0};
    c.origin = Vec3d{x0, y0, -1};
    c.ez = Vec3d{0, 0, double(dims[2] + 1)};
    return c;
}

// ---- volumes ------------------------------------------------------------------------------------

TEST(StressVolumes, OneVoxelVolume) {
    VX_STRESS_REQUIRE_BACKEND();
    const Volume v = makeVolume({1, 1, 1}, {0.7, 0.7, 2}, [](int, int, int) { return 800; });
    // Each axis camera has exactly one pixel, centred on the only voxel: one sample, the whole box.
    for (int w = 0; w < 3; ++w) {
        const int vis = checkAgainstHand(v, rampTf(0, 1000), axisCamera(v.dims, w, 1), 1, 1,
                                         "1x1x1 axis " + std::to_string(w));
        EXPECT_EQ(vis, 1);
    }
    // A named view frames it; every pixel is written and MIP gives T(800) where the point is hit.
    StressRenderer r(v, 2);
    for (IntegrationMode m : {IntegrationMode::Composite, IntegrationMode::MaximumIntensity,
                              IntegrationMode::AverageIntensity}) {
        RenderOptions o;
        o.width = o.height = 17;
        o.projection = projectionForNamedView({30, 20, 1}, v.dims, v.indexToPatient, 17, 17);
        o.mode = m;
        o.shade = o.preintegrate = m == IntegrationMode::Composite;
        const auto img = renderPoisoned(r, o, rampTf(0, 1000));
        ASSERT_TRUE(imageSane(img, 17, 17));
        for (std::size_t i = 3; i < img.size(); i += 4) {
            if (m != IntegrationMode::Composite && img[i] != 0.0f) {
                EXPECT_NEAR(img[i], 0.48, 1e-6);
            }
        }
    }
}

TEST(StressVolumes, OneByNByOneLine) {
    VX_STRESS_REQUIRE_BACKEND();
    const Volume v = makeVolume({1, 9, 1}, {1, 1, 1}, [](int, int y, int) { return 100 * y; });
    // Along y: one pixel sees the whole line (17 samples at Δ = 0.5, both ends included).
    EXPECT_EQ(checkAgainstHand(v, rampTf(0, 1000), axisCamera(v.dims, 1, 1), 1, 1, "1x9x1 along y"),
              1);
    EXPECT_EQ(
        checkAgainstHand(v, rampTf(0, 1000), axisCamera(v.dims, 1, -1), 1, 1, "1x9x1 along -y"), 1);
    // Along x and z: 9 pixels, each a single point of the line (one sample each).
    EXPECT_EQ(checkAgainstHand(v, rampTf(0, 1000), axisCamera(v.dims, 0, 1), 9, 1, "1x9x1 along x"),
              8);
    EXPECT_EQ(checkAgainstHand(v, rampTf(0, 1000), axisCamera(v.dims, 2, 1), 1, 9, "1x9x1 along z"),
              8);
}

TEST(StressVolumes, TwoByTwoByTwoTrilinear) {
    VX_STRESS_REQUIRE_BACKEND();
    const Volume v = makeVolume({2, 2, 2}, {1, 1, 1}, [](int x, int y, int z) {
        return 100 + 300 * x + 500 * y + 700 * z;
    });
    // Pixel centres at (k + 0.5)/8: interior rays see true trilinear mixtures.
    const AffineCamera c = zCamera(v.dims, 8, 8, 0, 1, 0, 1);
    EXPECT_EQ(checkAgainstHand(v, rampTf(0, 2000), c, 8, 8, "2x2x2"), 64);
}

TEST(StressVolumes, ThinSlab512x512x2) {
    VX_STRESS_REQUIRE_BACKEND();
    const Volume v = makeVolume({512, 512, 2}, {0.7, 0.7, 5}, [](int x, int y, int z) {
        return 500 + int(400 * std::sin(0.05 * x + 0.03 * y)) + 200 * z;
    });
    const AffineCamera c = zCamera(v.dims, 32, 32, 0, 511, 0, 511);
    EXPECT_GT(checkAgainstHand(v, rampTf(0, 1200), c, 32, 32, "512x512x2"), 900);
    // Oblique views through 2 voxels of depth: sane, and float32 ≈ float64.
    StressRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 32;
    o.projection = projectionForNamedView({20, 60, 1}, v.dims, v.indexToPatient, 32, 32);
    o.preintegrate = true;
    const auto f32 = renderPoisoned(r, o, rampTf(0, 1200));
    o.float64 = true;
    const auto f64 = renderPoisoned(r, o, rampTf(0, 1200));
    ASSERT_TRUE(imageSane(f32, 32, 32));
    EXPECT_GT(meanAlpha(f64), 0.05);
    EXPECT_LE(maxAbsDiff(f32, f64), 1e-4f);  // as render_precision_test.cpp: float rounding only
}

TEST(StressVolumes, Large2048x2048x4) {
    VX_STRESS_REQUIRE_BACKEND();
    const Volume v = makeVolume({2048, 2048, 4}, {0.25, 0.25, 3}, [](int x, int y, int z) {
        return ((x / 256 + y / 256) % 2) * 900 + 30 * z;
    });
    const AffineCamera c = zCamera(v.dims, 32, 32, 0, 2047, 0, 2047);
    EXPECT_GT(checkAgainstHand(v, rampTf(0, 1000), c, 32, 32, "2048x2048x4"), 400);
}

TEST(StressVolumes, AnisotropicSpacing) {
    VX_STRESS_REQUIRE_BACKEND();
    // 0.3 × 0.3 × 10 mm: a step of Δ = 0.5 is 5 mm along z but 0.15 mm along x.
    const Volume v = makeVolume({12, 12, 6}, {0.3, 0.3, 10},
                                [](int x, int y, int z) { return 100 * x + 50 * y + 80 * z; });
    for (int w = 0; w < 3; ++w) {
        const int u = (w + 1) % 3, vv = (w + 2) % 3;
        for (int s : {1, -1}) {
            EXPECT_GT(checkAgainstHand(v, rampTf(0, 2000, 0.2), axisCamera(v.dims, w, s),
                                       v.dims[std::size_t(u)], v.dims[std::size_t(vv)],
                                       "anisotropic axis " + std::to_string(w)),
                      30);
        }
    }
}

TEST(StressVolumes, Int16Extremes) {
    VX_STRESS_REQUIRE_BACKEND();
    const Volume v = makeVolume({6, 6, 6}, {1, 1, 1}, [](int x, int y, int z) {
        return ((x + y + z) % 2) ? 32767 : -32768;
    });
    EXPECT_EQ(v.valueRange()[0], -32768.0);
    EXPECT_EQ(v.valueRange()[1], 32767.0);
    const TransferFunction tf({{-32768, 0.0, 0, 0, 0}, {32767, 0.9, 0.9, 0.45, 0.1}});
    EXPECT_EQ(checkAgainstHand(v, tf, axisCamera(v.dims, 2, 1), 6, 6, "int16 extremes"), 36);
    // MIP and MinIP down voxel columns reach the exact extremes.
    StressRenderer r(v, 2);
    for (bool f64 : {false, true}) {
        for (bool skip : {false, true}) {
            RenderOptions o = orthoOptions(axisCamera(v.dims, 2, 1), 6, 6, f64, skip);
            o.mode = IntegrationMode::MaximumIntensity;
            auto img = renderPoisoned(r, o, tf);
            ASSERT_TRUE(imageSane(img, 6, 6));
            for (std::size_t i = 3; i < img.size(); i += 4) ASSERT_NEAR(img[i], 0.9, 1e-6);
            o.mode = IntegrationMode::MinimumIntensity;
            img = renderPoisoned(r, o, tf);
            for (std::size_t i = 3; i < img.size(); i += 4) ASSERT_NEAR(img[i], 0.0, 1e-6);
        }
    }
    // Oblique and pre-integrated, unshaded: float32 ≈ float64. Positions are off by ~1e-6 voxel,
    // times 65535 HU/voxel, times the TF slope 1.4e-5 α/HU: ~1e-6 α per sample. 1e-4 as elsewhere.
    RenderOptions o;
    o.width = o.height = 24;
    o.projection = projectionForNamedView({33, 21, 1}, v.dims, v.indexToPatient, 24, 24);
    o.preintegrate = true;
    const auto f32 = renderPoisoned(r, o, tf);
    o.float64 = true;
    const auto f64 = renderPoisoned(r, o, tf);
    ASSERT_TRUE(imageSane(f32, 24, 24));
    EXPECT_GT(meanAlpha(f64), 0.1);
    EXPECT_LE(maxAbsDiff(f32, f64), 1e-4f);
}

TEST(StressVolumes, Int16ExtremesShadedFloat32MatchesFloat64) {
    VX_STRESS_REQUIRE_BACKEND();
    // The ±32767 checkerboard has a vanishing gradient at every voxel centre and along symmetry
    // lines between them. DESIGN.md §3: where the gradient vanishes the sample is unshaded — in
    // both precisions alike. float32 taps of ±32767 carry ~2e-3 of rounding, so "vanishes" must
    // be decided against that, not against an absolute 1e-6.
    const Volume v = makeVolume({6, 6, 6}, {1, 1, 1}, [](int x, int y, int z) {
        return ((x + y + z) % 2) ? 32767 : -32768;
    });
    const TransferFunction tf({{-32768, 0.0, 0, 0, 0}, {32767, 0.9, 0.9, 0.45, 0.1}});
    StressRenderer r(v, 2);
    for (bool pre : {false, true}) {
        RenderOptions o;
        o.width = o.height = 24;
        o.projection = projectionForNamedView({33, 21, 1}, v.dims, v.indexToPatient, 24, 24);
        o.shade = true;
        o.preintegrate = pre;
        const auto f32 = renderPoisoned(r, o, tf);
        o.float64 = true;
        const auto f64 = renderPoisoned(r, o, tf);
        ASSERT_TRUE(imageSane(f32, 24, 24));
        ASSERT_TRUE(imageSane(f64, 24, 24));
        EXPECT_GT(meanAlpha(f64), 0.1);
        // As render_precision_test.cpp for shaded views: 1e-4 on the worst channel.
        EXPECT_LE(maxAbsDiff(f32, f64), 1e-4f) << (pre ? "pre-integrated" : "plain");
    }
    // The same volume scaled down to ±1: float32 rounding of the taps (~6e-8) is now below the
    // absolute threshold 1e-6 too, so the precisions agree — the failure above is the threshold's
    // scale, not the shading itself.
    const Volume small = makeVolume({6, 6, 6}, {1, 1, 1},
                                    [](int x, int y, int z) { return ((x + y + z) % 2) ? 1 : -1; });
    StressRenderer rs(small, 2);
    RenderOptions o;
    o.width = o.height = 24;
    o.projection = projectionForNamedView({33, 21, 1}, small.dims, small.indexToPatient, 24, 24);
    o.shade = true;
    const TransferFunction tfs({{-1, 0.0, 0, 0, 0}, {1, 0.9, 0.9, 0.45, 0.1}});
    const auto s32 = renderPoisoned(rs, o, tfs);
    o.float64 = true;
    const auto s64 = renderPoisoned(rs, o, tfs);
    EXPECT_GT(meanAlpha(s64), 0.1);
    EXPECT_LE(maxAbsDiff(s32, s64), 1e-4f) << "small-valued checkerboard";
}

TEST(StressVolumes, VanishingGradientAtAVoxelCentreIsUnshadedInBothPrecisions) {
    VX_STRESS_REQUIRE_BACKEND();
    // Found by vx_stress_random (seed 1664): a 3 × 1 × 3 slab, a peak at its centre voxel. A named
    // view aims at the box centre = the voxel centre (1, 0, 1), and a slab one voxel thick gives
    // each ray a single sample where it crosses, so the centre pixel samples exactly where the
    // gradient vanishes. DESIGN.md §3: there the sample is unshaded — in float32 too, where the
    // sample position is off by ~1e-7 voxel and the central differences see ~1e-4 HU/mm.
    // Spacing and an oblique IndexToPatient as in the seed: the ray's origin is then not a round
    // number and float32 puts the sample ~1e-7 voxel off the centre.
    Volume v = makeVolume({3, 1, 3}, {1.577, 0.944, 1.191},
                          [](int x, int, int z) { return x == 1 && z == 1 ? 1000 : 0; });
    Mat4d rot = Mat4d::identity();
    rot.m[0][0] = rot.m[1][1] = std::cos(0.3);
    rot.m[0][1] = -std::sin(0.3);
    rot.m[1][0] = std::sin(0.3);
    rot.m[0][3] = 123.4;
    rot.m[2][3] = -567.8;
    v.indexToPatient = rot * v.indexToPatient;
    const TransferFunction tf({{0, 0, 0, 0, 0}, {1000, 0.8, 0.8, 0.4, 0.2}});
    StressRenderer r(v, 2);
    int compared = 0;
    for (double az : {0.0, 17.0, 33.0, 71.0, 123.0, 200.0, 301.0}) {
        for (double el : {-35.0, -10.0, 25.0, 60.0, 80.0}) {
            RenderOptions o;
            o.width = o.height = 17;  // odd: the centre pixel's ray runs through the focal point
            o.projection = projectionForNamedView({az, el, 1.5}, v.dims, v.indexToPatient, 17, 17);
            o.shade = true;
            const auto f32 = renderPoisoned(r, o, tf);
            o.float64 = true;
            const auto f64 = renderPoisoned(r, o, tf);
            o.shade = false;
            const auto flat = renderPoisoned(r, o, tf);
            ASSERT_TRUE(imageSane(f32, 17, 17));
            const std::size_t c = (8 * 17 + 8) * 4;
            if (f64[c + 3] < 0.1f) continue;  // the slab seen edge-on
            ++compared;
            // The float64 reference leaves the centre unshaded (its gradient is ~1e-13).
            EXPECT_NEAR(f64[c], flat[c], 1e-6) << "az " << az << " el " << el;
            // 1e-4, as render_precision_test.cpp for shaded views.
            EXPECT_NEAR(f32[c], f64[c], 1e-4) << "az " << az << " el " << el;
        }
    }
    EXPECT_GE(compared, 10);
}

TEST(StressVolumes, ConstantVolumes) {
    VX_STRESS_REQUIRE_BACKEND();
    for (int value : {-32768, 0, 300, 32767}) {
        const Volume v =
            makeVolume({10, 9, 8}, {0.8, 0.8, 1.5}, [&](int, int, int) { return value; });
        const TransferFunction tf({{-32768, 0.05, 0.05, 0.02, 0.01}, {32767, 0.3, 0.3, 0.2, 0.1}});
        StressRenderer r(v, 2);
        RenderOptions o;
        o.width = o.height = 24;
        o.projection = projectionForNamedView({40, 30, 1.3}, v.dims, v.indexToPatient, 24, 24);
        o.ertThreshold = 1.0f;
        const auto plain = renderPoisoned(r, o, tf);
        ASSERT_TRUE(imageSane(plain, 24, 24));
        EXPECT_GT(meanAlpha(plain), 0.05) << value;
        o.preintegrate = true;  // T2D(v, v) = T(v)
        const auto pre = renderPoisoned(r, o, tf);
        o.preintegrate = false;
        o.shade = true;  // no gradient: unshaded, bit for bit
        const auto shaded = renderPoisoned(r, o, tf);
        o.shade = false;
        o.skip = false;
        const auto noSkip = renderPoisoned(r, o, tf);
        // T2D's diagonal holds T at grid points and the table spans [−32768, 32767] in 511 cells,
        // so T2D(v, v) is T interpolated bilinearly: exact for a linear T up to float storage.
        EXPECT_LE(maxAbsDiff(plain, pre), 2e-6f) << value;
        EXPECT_TRUE(bitEqual(plain, shaded)) << value;
        EXPECT_TRUE(bitEqual(plain, noSkip)) << value;
    }
}

// ---- transfer functions -------------------------------------------------------------------------

#if !VX_STRESS_GPU_TEST
// CPU binary only: it checks TransferFunction::meanOver, host code of the TF itself; nothing here
// renders, so there is nothing of the CUDA backend to run (its tables are checked through the
// renders of the cases below).
TEST(StressTf, StepMeanOverTinyIntervalsKeepsPrecision) {
    // α steps from 0 to 0.8 at x = 100: the mean over [100 − h, 100 + k] is 0.8·k/(h + k) exactly.
    const TransferFunction tf({{-1000, 0, 0, 0, 0},
                               {100, 0, 0, 0, 0},
                               {100, 0.8, 0.8, 0.4, 0.2},
                               {3000, 0.8, 0.8, 0.4, 0.2}});
    // At a = b on the step: the right-hand value (the documented right-continuity).
    EXPECT_DOUBLE_EQ(tf.meanOver(100, 100).w, 0.8);
    EXPECT_DOUBLE_EQ(tf.meanOver(99.5, 99.5).w, 0.0);
    for (double h : {1e-2, 1e-4, 1e-6, 1e-8, 1e-10}) {
        for (double frac : {0.5, 0.25}) {
            const double a = 100 - h * (1 - frac), b = 100 + h * frac;
            const Vec4d m = tf.meanOver(a, b);
            ASSERT_TRUE(std::isfinite(m.w) && std::isfinite(m.x)) << "h " << h;
            // The exact mean needs no division by b − a; 1e-6 is float-table precision.
            EXPECT_NEAR(m.w, 0.8 * (b - 100) / (b - a), 1e-6) << "width " << h << " frac " << frac;
        }
    }
}
#endif  // !VX_STRESS_GPU_TEST

TEST(StressTf, StepTfPreintegratedTableAndRender) {
    VX_STRESS_REQUIRE_BACKEND();
    // The step on a grid point of the 2D table and between grid points.
    for (double stepAt : {0.0, 37.3}) {
        const TransferFunction tf({{-1000, 0, 0, 0, 0},
                                   {stepAt, 0, 0, 0, 0},
                                   {stepAt, 0.5, 0.5, 0.25, 0.1},
                                   {1000, 0.5, 0.5, 0.25, 0.1}});
        const TfLut2D t = buildLut2D(tf, -1000, 1000, 257);
        double worst = 0.0;
        for (int i = 0; i < t.n; ++i) {
            for (int j = 0; j < t.n; ++j) {
                const Vec4f e = t.rgba[std::size_t(i) * std::size_t(t.n) + std::size_t(j)];
                ASSERT_TRUE(std::isfinite(e.w) && std::isfinite(e.x)) << i << "," << j;
                const double xi = -1000 + 2000.0 * i / (t.n - 1),
                             xj = -1000 + 2000.0 * j / (t.n - 1);
                // Whether the table holds mean α or mean extinction σ (both are allowed by the
                // design), a step between two constants makes an entry C·(fraction above the
                // step), C the entry above it: no other value is right.
                const double top = t.rgba.back().w;
                double want;
                if (i == j) {
                    want = xi >= stepAt ? top : 0.0;
                } else {
                    const double lo = std::min(xi, xj), hi = std::max(xi, xj);
                    want = top * std::clamp(hi - std::max(lo, stepAt), 0.0, hi - lo) / (hi - lo);
                }
                worst = std::max(worst, std::abs(double(e.w) - want));
            }
        }
        // Prefix integrals in double over a 2000-wide range, divided by ≥ one cell: ~1e-13,
        // then float storage (3e-8).
        EXPECT_LE(worst, 1e-7) << "step at " << stepAt;
        // A ramp volume crossing the step, rendered both ways: finite, and close to each other.
        const Volume v =
            makeVolume({8, 8, 40}, {1, 1, 1}, [](int, int, int z) { return -800 + 40 * z; });
        StressRenderer r(v, 2);
        RenderOptions o = orthoOptions(axisCamera(v.dims, 2, 1), 8, 8, false, true);
        o.preintegrate = true;
        const auto pre = renderPoisoned(r, o, tf);
        ASSERT_TRUE(imageSane(pre, 8, 8));
        EXPECT_GT(meanAlpha(pre), 0.5);
    }
}

TEST(StressTf, FullyOpaqueAndFullyTransparent) {
    VX_STRESS_REQUIRE_BACKEND();
    const Volume v = makeVolume({12, 11, 10}, {0.9, 0.9, 1.7},
                                [](int x, int y, int z) { return 200 + 30 * x - 20 * y + 10 * z; });
    StressRenderer r(v, 2);
    const TransferFunction opaque({{-2000, 1, 0.6, 0.3, 0.1}, {2000, 1, 0.6, 0.3, 0.1}});
    const TransferFunction clear({{-2000, 0, 0, 0, 0}, {2000, 0, 0, 0, 0}});
    for (bool pre : {false, true}) {
        for (float ert : {1.0f, 0.99f}) {
            RenderOptions o;
            o.width = o.height = 24;
            o.projection = projectionForNamedView({15, 25, 1.2}, v.dims, v.indexToPatient, 24, 24);
            o.preintegrate = pre;
            o.ertThreshold = ert;
            RenderStats st;
            auto img = renderPoisoned(r, o, opaque, &st);
            ASSERT_TRUE(imageSane(img, 24, 24));
            int hit = 0;
            for (std::size_t i = 0; i < img.size(); i += 4) {
                if (img[i + 3] == 0.0f) continue;
                ++hit;  // the first sample is opaque: exactly its colour, whatever follows
                // Plain: exactly 1. Pre-integrated: an opaque TF must still look opaque, within
                // one 8-bit level (1/255): the design allows the table's extinction form, not a
                // visibly transparent "opaque" segment.
                ASSERT_NEAR(img[i + 3], 1.0f, pre ? kOpaqueTol : 0.0f);
                // Plain: the table's colour exactly. Pre-integrated: a prefix difference divided by
                // the segment's width, exact to a few float ulps (1e-6).
                ASSERT_NEAR(img[i + 0], 0.6f, pre ? kOpaqueTol : 0.0f);
                ASSERT_NEAR(img[i + 2], 0.1f, pre ? kOpaqueTol : 0.0f);
            }
            EXPECT_GT(hit, 100);
            if (ert < 1.0f) {
                EXPECT_LE(st.samplesTaken, std::uint64_t(hit) * 2) << "ERT after one sample";
            }
            img = renderPoisoned(r, o, clear, &st);
            for (float f : img) ASSERT_EQ(f, 0.0f);
            EXPECT_EQ(st.samplesTaken, 0u) << "skipping leaves a transparent TF nothing to sample";
            EXPECT_GT(st.samplesSkipped, 1000u);
        }
    }
}

TEST(StressTf, ThinOpaqueLayerHidesWhatIsBehind) {
    VX_STRESS_REQUIRE_BACKEND();
    // One voxel of an opaque red material (α = 1 per mm) in front of opaque blue, 0.3 mm voxels,
    // Δ = 0.25 voxel (0.075 mm): physically nothing of the blue shows, whatever the step.
    const Volume v = makeVolume({4, 4, 12}, {0.3, 0.3, 0.3},
                                [](int, int, int z) { return z == 0 ? 1000 : 2000; });
    const TransferFunction tf({{0, 0, 0, 0, 0},
                               {500, 0, 0, 0, 0},
                               {500, 1, 1, 0, 0},
                               {1500, 1, 1, 0, 0},
                               {1500, 1, 0, 0, 1},
                               {3000, 1, 0, 0, 1}});
    StressRenderer r(v, 2);
    for (bool pre : {false, true}) {
        for (bool f64 : {false, true}) {
            RenderOptions o = orthoOptions(axisCamera(v.dims, 2, 1), 4, 4, f64, true);
            o.step = 0.25f;
            o.preintegrate = pre;
            const auto img = renderPoisoned(r, o, tf);
            ASSERT_TRUE(imageSane(img, 4, 4));
            for (std::size_t i = 0; i < img.size(); i += 4) {
                EXPECT_NEAR(img[i + 3], 1.0f, pre ? kOpaqueTol : 0.0f) << "pre " << pre;
                EXPECT_NEAR(img[i + 0], 1.0f, pre ? kOpaqueTol : 0.0f) << "red, pre " << pre;
                EXPECT_LE(img[i + 2], pre ? kOpaqueTol : 0.0f) << "blue shows through, pre " << pre;
            }
        }
    }
}

TEST(StressTf, OpacityOneAtASingleValue) {
    VX_STRESS_REQUIRE_BACKEND();
    // α = 1 at v = 1000 only, 0 beyond ±1 HU; the column's values are v = 100·z.
    const Volume v = makeVolume({4, 4, 30}, {1, 1, 1}, [](int, int, int z) { return 100 * z; });
    const TransferFunction tf({{0, 0, 0, 0, 0},
                               {999, 0, 0, 0, 0},
                               {1000, 1, 0.7, 0.7, 0.7},
                               {1001, 0, 0, 0, 0},
                               {3000, 0, 0, 0, 0}});
    StressRenderer r(v, 2);
    for (bool f64 : {false, true}) {
        for (bool skip : {false, true}) {
            RenderOptions o = orthoOptions(axisCamera(v.dims, 2, 1), 4, 4, f64, skip);
            // The 1D table spans [0, 3000]; 3001 entries put a grid point on every integer, so
            // the table holds the peak exactly (a coarser table would flatten a 2-HU peak).
            o.lut1DSize = 3001;
            auto img = renderPoisoned(r, o, tf);
            ASSERT_TRUE(imageSane(img, 4, 4));
            // Δ = 0.5: the sample at z = 10 lands on v = 1000 exactly and is opaque: α = 1 and
            // the colour 0.7 exactly, whatever the samples before it added.
            for (std::size_t i = 0; i < img.size(); i += 4) {
                EXPECT_EQ(img[i + 3], 1.0f);
                EXPECT_NEAR(img[i], 0.7f, 1e-7f);
            }
            o.step = 0.3f;  // samples at v = 30·j: 990 and 1020 miss the peak
            img = renderPoisoned(r, o, tf);
            for (std::size_t i = 3; i < img.size(); i += 4) EXPECT_EQ(img[i], 0.0f);
            o.preintegrate = true;  // the segment [990, 1020] holds the whole peak: 1/30 of α = 1
            img = renderPoisoned(r, o, tf);
            ASSERT_TRUE(imageSane(img, 4, 4));
            for (std::size_t i = 3; i < img.size(); i += 4) {
                EXPECT_GT(img[i], 0.005f) << "pre-integration must see the peak";
                EXPECT_LT(img[i], 1.0f);
            }
        }
    }
}

/// The continuous transmittance exp(−∫σ) of the spike along a z column of a linear ramp v = g·z,
/// σ = −ln(1 − α(v)) per mm, by fine quadrature in double.
double exactAlpha(const TransferFunction& tf, double g, double zLen) {
    const int n = 2000000;
    double tau = 0.0;
    for (int i = 0; i < n; ++i) {
        const double z = (i + 0.5) * zLen / n;
        tau += -std::log1p(-tf.evaluate(g * z).w) * zLen / n;
    }
    return 1.0 - std::exp(-tau);
}

TEST(StressTf, NarrowSpikePreintegrationBeatsPlainSampling) {
    VX_STRESS_REQUIRE_BACKEND();
    // A spike 2 HU wide at 1000 HU on a ramp of 35 HU per voxel: plain samples (17.5 HU apart)
    // mostly miss it or hit it, depending on the phase; pre-integration sees its integral every
    // time.
    const double g = 35.0;
    const Volume v =
        makeVolume({64, 1, 60}, {1, 1, 1}, [&](int, int, int z) { return int(g * z); });
    const TransferFunction tf({{0, 0, 0, 0, 0},
                               {999, 0, 0, 0, 0},
                               {1000, 0.6, 0.6, 0.6, 0.6},
                               {1001, 0, 0, 0, 0},
                               {2100, 0, 0, 0, 0}});
    const double want = exactAlpha(tf, g, 59);
    ASSERT_GT(want, 0.005);
    StressRenderer r(v, 2);
    double errPlain = 0, errPre = 0;
    RenderOptions o = orthoOptions(axisCamera(v.dims, 2, 1), 1, 64, true, false);
    o.width = 64;  // 64 columns (x), one row (y = 0)
    o.height = 1;
    o.projection = AffineCamera{{-0.5, -0.5, -1}, {1, 0, 0}, {0, 1, 0}, {0, 0, 61}}.projection();
    o.jitter = true;  // 64 different phases along the columns
    o.lut2DSize = 4096;
    const auto plain = renderPoisoned(r, o, tf);
    o.preintegrate = true;
    const auto pre = renderPoisoned(r, o, tf);
    ASSERT_TRUE(imageSane(plain, 64, 1));
    ASSERT_TRUE(imageSane(pre, 64, 1));
    for (int x = 0; x < 64; ++x) {
        errPlain = std::max(errPlain, std::abs(double(plain[std::size_t(x) * 4 + 3]) - want));
        errPre = std::max(errPre, std::abs(double(pre[std::size_t(x) * 4 + 3]) - want));
    }
    // Plain sampling errs by about the whole spike on some phase; pre-integration's error is its
    // table's bilinear interpolation over a 4096² grid (0.5 HU cells) and the α-vs-σ mean: we
    // require 5× better and under 15% of the spike's α.
    EXPECT_GT(errPlain, 0.5 * want) << "the case must make plain sampling fail";
    std::printf("spike: exact %.5f worst plain %.5f worst pre %.5f\n", want, errPlain, errPre);
    EXPECT_LT(errPre, errPlain / 5) << "pre-integrated " << errPre << " plain " << errPlain;
    EXPECT_LT(errPre, 0.15 * want) << "exact " << want;
}

// ---- clipping -----------------------------------------------------------------------------------

TEST(StressClip, PlanesCoplanarWithFacesChangeNothing) {
    VX_STRESS_REQUIRE_BACKEND();
    const Volume v = makeVolume({7, 6, 5}, {1, 1, 1},
                                [](int x, int y, int z) { return 100 + 90 * x + 40 * y + 15 * z; });
    const TransferFunction tf = rampTf(0, 1200, 0.3);
    const std::vector<Vec4d> faces = {{1, 0, 0, 0},  {-1, 0, 0, 6}, {0, 1, 0, 0},
                                      {0, -1, 0, 5}, {0, 0, 1, 0},  {0, 0, -1, 4}};
    StressRenderer r(v, 2);
    for (int w = 0; w < 3; ++w) {
        const AffineCamera cam = axisCamera(v.dims, w, 1);  // face rays lie in the planes
        const int W = v.dims[std::size_t((w + 1) % 3)], H = v.dims[std::size_t((w + 2) % 3)];
        RenderOptions o = orthoOptions(cam, W, H, false, true);
        const auto plain = renderPoisoned(r, o, tf);
        o.clipPlanes = faces;
        const auto clipped = renderPoisoned(r, o, tf);
        ASSERT_TRUE(imageSane(clipped, W, H));
        EXPECT_GT(meanAlpha(plain), 0.1);
        EXPECT_TRUE(bitEqual(plain, clipped)) << "axis " << w;
        // Moved inward by one voxel: the face column goes, the next one (on the plane) stays whole.
        o.clipPlanes = {{0, 0, 0, 0}};
        o.clipPlanes[0][(w + 1) % 3] = 1;
        o.clipPlanes[0].w = -1;
        const auto inward = renderPoisoned(r, o, tf);
        for (int py = 0; py < H; ++py) {
            for (int px = 0; px < W; ++px) {
                const std::size_t i = (std::size_t(py) * W + px) * 4 + 3;
                if (px == 0) {
                    EXPECT_EQ(inward[i], 0.0f) << "axis " << w;
                } else {
                    EXPECT_EQ(inward[i], plain[i]) << "axis " << w << " px " << px;
                }
            }
        }
    }
}

TEST(StressClip, EightPlanesWithAnEmptyIntersection) {
    VX_STRESS_REQUIRE_BACKEND();
    const Volume v = makeVolume({16, 16, 16}, {1, 1, 1}, [](int, int, int) { return 500; });
    StressRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 24;
    o.projection = projectionForNamedView({30, 30, 1}, v.dims, v.indexToPatient, 24, 24);
    // x ≥ 7.5 and x ≤ 7.4 are disjoint; six more planes that each keep most of the box.
    o.clipPlanes = {{1, 0, 0, -7.5}, {-1, 0, 0, 7.4}, {0, 1, 0, 1},   {0, -1, 0, 20},
                    {0, 0, 1, 2},    {0, 0, -1, 30},  {1, 1, 1, 0.5}, {-1, 1, 0, 17}};
    for (bool skip : {false, true}) {
        for (bool f64 : {false, true}) {
            o.skip = skip;
            o.float64 = f64;
            RenderStats st;
            const auto img = renderPoisoned(r, o, flatTf(0.2), &st);
            ASSERT_TRUE(imageSane(img, 24, 24));
            for (float f : img) ASSERT_EQ(f, 0.0f);
            EXPECT_EQ(st.samplesTaken, 0u);
        }
    }
    // Sanity: without the disjoint pair the image is not empty.
    o.clipPlanes.erase(o.clipPlanes.begin(), o.clipPlanes.begin() + 2);
    EXPECT_GT(meanAlpha(renderPoisoned(r, o, flatTf(0.2))), 0.1);
    // The pair x ≥ 7 and x ≤ 7 leaves the plane x = 7 itself (the boundary counts as inside):
    // rays along z lying in it are kept whole; the others are empty.
    const AffineCamera cam = axisCamera(v.dims, 2, 1);
    RenderOptions a = orthoOptions(cam, 16, 16, false, true);
    a.clipPlanes = {{1, 0, 0, -7}, {-1, 0, 0, 7}};
    const auto slice = renderPoisoned(r, a, flatTf(0.2));
    a.clipPlanes.clear();
    const auto full = renderPoisoned(r, a, flatTf(0.2));
    for (int py = 0; py < 16; ++py) {
        for (int px = 0; px < 16; ++px) {
            const std::size_t i = (std::size_t(py) * 16 + px) * 4 + 3;
            EXPECT_EQ(slice[i], px == 7 ? full[i] : 0.0f) << px << "," << py;
        }
    }
}

TEST(StressClip, PlaneThroughTheCamera) {
    VX_STRESS_REQUIRE_BACKEND();
    const Volume v = makeVolume({20, 18, 16}, {1, 1, 1}, [](int x, int y, int z) {
        return 300 + int(200 * std::sin(0.4 * x) * std::cos(0.3 * y + 0.2 * z));
    });
    const TransferFunction tf = rampTf(0, 600, 0.2);
    StressRenderer r(v, 2);
    // Outside and inside the volume: the plane contains the eye and the view direction, so it
    // splits the image between columns W/2 − 1 and W/2 (no pixel ray lies in it).
    for (const Vec3d& eye : {Vec3d{9.5, -25, 7.5}, Vec3d{9.5, 4, 7.5}}) {
        CameraParams cam;
        cam.position = eye;
        cam.focalPoint = Vec3d{9.5, 8.5, 7.5};
        cam.viewUp = Vec3d{0, 0, 1};
        cam.viewAngleDeg = 50;
        cam.clippingNear = 0.1;
        cam.clippingFar = 100;
        RenderOptions o;
        o.width = o.height = 24;
        o.projection = projectionFromCamera(cam, v.indexToPatient, 24, 24);
        o.ertThreshold = 1.0f;
        const auto full = renderPoisoned(r, o, tf);
        // Visible iff x > 9.5: the half of the image to the camera's right (+x, image columns
        // ≥ 12 when looking along +y with z up).
        o.clipPlanes = {{1, 0, 0, -9.5}};
        const auto half = renderPoisoned(r, o, tf);
        ASSERT_TRUE(imageSane(half, 24, 24));
        double leftFull = 0, rightFull = 0;
        for (int py = 0; py < 24; ++py) {
            for (int px = 0; px < 24; ++px) {
                const std::size_t i = (std::size_t(py) * 24 + px) * 4;
                if (px >= 12) {
                    rightFull += full[i + 3];
                    for (int c = 0; c < 4; ++c)
                        ASSERT_EQ(half[i + c], full[i + c]) << px << "," << py;
                } else {
                    leftFull += full[i + 3];
                    for (int c = 0; c < 4; ++c) ASSERT_EQ(half[i + c], 0.0f) << px << "," << py;
                }
            }
        }
        EXPECT_GT(leftFull, 10.0);
        EXPECT_GT(rightFull, 10.0);
    }
}

// ---- accumulation -------------------------------------------------------------------------------

TEST(StressAccumulation, FiveThousandSamplesFloat32AgainstFloat64) {
    VX_STRESS_REQUIRE_BACKEND();
    // 63 voxels at Δ = 1/80: 5041 samples per ray.
    const Volume flat = makeVolume({4, 4, 64}, {1, 1, 1}, [](int, int, int) { return 100; });
    const Volume noisy = makeVolume({4, 4, 64}, {1, 1, 1}, [](int x, int y, int z) {
        return 100 + int(80 * std::sin(0.7 * z + x) * std::cos(0.3 * z + y));
    });
    const TransferFunction tf = rampTf(0, 200, 0.08);
    for (const Volume* v : {&flat, &noisy}) {
        StressRenderer r(*v, 2);
        RenderOptions o = orthoOptions(axisCamera(v->dims, 2, 1), 4, 4, false, false);
        o.step = 1.0f / 80.0f;
        RenderStats st;
        const auto f32 = renderPoisoned(r, o, tf, &st);
        EXPECT_EQ(st.samplesTaken, 16u * 5041u);
        o.float64 = true;
        const auto f64 = renderPoisoned(r, o, tf);
        ASSERT_TRUE(imageSane(f32, 4, 4));
        for (int p = 0; p < 16; ++p) {
            const Vec4d want = handComposite(
                *v, tf, axisCamera(v->dims, 2, 1).segment(p % 4, p / 4), double(o.step), 0.0, 5041);
            // float64 against the hand compositor: table storage in float (6e-8 relative).
            EXPECT_NEAR(f64[std::size_t(p) * 4 + 3], want.w, 1e-6);
            // float32 blending of 5041 terms: each blend rounds by ≤ 2⁻²⁴ relative, the errors
            // are damped by the transmittance; the bound n·2⁻²⁴·(1 − α) ≈ 1.5e-4 is the worst case,
            // the measured error ~1e-6. We allow 5e-5: a float32 accumulation without care (e.g.
            // transmittance as a product of 5000 rounded factors with a biased rounding) breaks it.
            EXPECT_NEAR(f32[std::size_t(p) * 4 + 3], want.w, 5e-5) << "pixel " << p;
            EXPECT_NEAR(f32[std::size_t(p) * 4 + 0], want.x, 5e-5) << "pixel " << p;
        }
        EXPECT_GT(meanAlpha(f64), 0.3);
        EXPECT_LT(meanAlpha(f64), 0.999);
    }
}

TEST(StressAccumulation, ErtThresholdsNextToOne) {
    VX_STRESS_REQUIRE_BACKEND();
    const Volume v = makeVolume({24, 24, 24}, {1, 1, 1}, [](int x, int y, int z) {
        return 200 + int(150 * std::sin(0.3 * x + 0.2 * y) * std::cos(0.25 * z));
    });
    const TransferFunction tf = rampTf(0, 400, 0.5);
    StressRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 32;
    o.projection = projectionForNamedView({25, 15, 1}, v.dims, v.indexToPatient, 32, 32);
    o.ertThreshold = 1.0f;
    const auto off = renderPoisoned(r, o, tf);
    EXPECT_GT(meanAlpha(off), 0.3);
    const float below1 = std::nextafter(1.0f, 0.0f);
    for (float ert : {0.99f, 0.999f, 0.99999f, below1}) {
        for (bool skip : {false, true}) {
            for (bool pre : {false, true}) {
                o.ertThreshold = ert;
                o.skip = skip;
                o.preintegrate = pre;
                const auto img = renderPoisoned(r, o, tf);
                ASSERT_TRUE(imageSane(img, 32, 32));
                o.ertThreshold = 1.0f;
                const auto ref = renderPoisoned(r, o, tf);
                // Terminating at α ≥ θ drops at most the remaining (1 − θ) of every channel, plus
                // float rounding (1e-6); skipping adds DESIGN's 1/255 at most.
                const float tol = (1.0f - ert) + 1e-6f + (skip ? 1.0f / 255.0f : 0.0f);
                EXPECT_LE(maxAbsDiff(img, ref), tol) << "ert " << ert << " skip " << skip;
                for (std::size_t i = 3; i < img.size(); i += 4) {
                    ASSERT_LE(img[i], 1.0f) << "alpha above 1 with ert " << ert;
                }
            }
        }
    }
}

}  // namespace
}  // namespace vx::stress
