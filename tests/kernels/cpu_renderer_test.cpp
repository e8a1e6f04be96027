// The CPU backend: thread-count independence (bit-exact), option validation, scalar types.

#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "render_test_util.h"

namespace vx {
namespace {

TEST(CpuRenderer, BitExactForAnyThreadCount) {
    const Volume v = test::makeCtLikeVolume({40, 44, 36});
    const TransferFunction tf({{-1024, 0, 0, 0, 0},
                               {-300, 0, 0, 0, 0},
                               {0, 0.03, 0.03, 0.02, 0.01},
                               {1500, 0.6, 0.6, 0.5, 0.4}});
    RenderOptions o;
    o.width = 45;
    o.height = 38;
    o.projection = projectionForNamedView({30, 15, 1.2}, v.dims, v.indexToPatient, 45, 38);
    o.shade = true;
    o.preintegrate = true;
    o.jitter = true;
    std::vector<float> reference;
    RenderStats refStats;
    CpuRenderer(v, 1).render(o, tf, reference, &refStats);
    for (int threads : {2, 3, 7}) {
        CpuRenderer r(v, threads);
        EXPECT_EQ(r.threadCount(), threads);
        std::vector<float> img;
        RenderStats st;
        r.render(o, tf, img, &st);
        ASSERT_EQ(img.size(), reference.size());
        EXPECT_EQ(std::memcmp(img.data(), reference.data(), img.size() * sizeof(float)), 0)
            << threads << " threads";
        EXPECT_EQ(st.samplesTaken, refStats.samplesTaken);
        EXPECT_EQ(st.samplesSkipped, refStats.samplesSkipped);
    }
}

TEST(CpuRenderer, RejectsInvalidOptions) {
    const Volume v = test::makeInt16Volume({8, 8, 8}, {1, 1, 1}, [](int, int, int) { return 0; });
    CpuRenderer r(v, 1);
    const TransferFunction tf;
    std::vector<float> img;
    RenderOptions good;
    good.width = good.height = 8;
    good.projection = test::axisAlignedProjection(v.dims, 8, 8);
    EXPECT_NO_THROW(r.render(good, tf, img));

    const auto expectBad = [&](RenderOptions o, const char* what) {
        EXPECT_THROW(r.render(o, tf, img), std::invalid_argument) << what;
    };
    RenderOptions o = good;
    o.projection.m[1][2] = std::numeric_limits<double>::quiet_NaN();
    expectBad(o, "NaN in P");
    o = good;
    o.projection.m[0][3] = std::numeric_limits<double>::infinity();
    expectBad(o, "Inf in P");
    o = good;
    o.projection = Mat4d{};
    expectBad(o, "singular P");
    o = good;
    for (int c = 0; c < 4; ++c) o.projection.m[1][c] = o.projection.m[0][c];
    expectBad(o, "rank-deficient P");
    o = good;
    o.width = 0;
    expectBad(o, "zero width");
    o = good;
    o.height = -3;
    expectBad(o, "negative height");
    o = good;
    o.width = 100000;
    expectBad(o, "absurd width");
    o = good;
    o.step = 0.0f;
    expectBad(o, "zero step");
    o = good;
    o.step = -1.0f;
    expectBad(o, "negative step");
    o = good;
    o.step = std::numeric_limits<float>::quiet_NaN();
    expectBad(o, "NaN step");
    o = good;
    o.ertThreshold = 0.0f;
    expectBad(o, "ERT threshold 0");
    o = good;
    o.clipPlanes.assign(kMaxClipPlanes + 1, Vec4d{0, 0, 1, 1});
    expectBad(o, "too many planes");
    o = good;
    o.clipPlanes = {{0, std::numeric_limits<double>::quiet_NaN(), 0, 1}};
    expectBad(o, "NaN plane");
    o = good;
    o.brickSizes = {8, 8};
    expectBad(o, "non-increasing bricks");
    o = good;
    o.theta = 1.5f;
    expectBad(o, "theta above 1");
    try {
        o = good;
        o.step = 0.0f;
        r.render(o, tf, img);
    } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("step"), std::string::npos) << e.what();
    }
}

TEST(CpuRenderer, EveryScalarTypeRendersTheSameValues) {
    const std::array<int, 3> dims{20, 18, 16};
    const auto value = [](int x, int y, int z) { return (x * 7 + y * 3 + z * 11) % 200; };
    const Volume i16 = test::makeInt16Volume(dims, {1, 1, 1}, value);
    const TransferFunction tf({{0, 0, 0, 0, 0}, {200, 0.4, 0.3, 0.2, 0.1}});
    RenderOptions o;
    o.width = o.height = 24;
    o.projection = projectionForNamedView({20, 20, 1}, dims, i16.indexToPatient, 24, 24);
    o.shade = true;
    std::vector<float> reference;
    CpuRenderer(i16, 2).render(o, tf, reference);
    EXPECT_GT(test::meanAlpha(reference), 0.01);

    auto convert = [&](ScalarType t) {
        Volume v(dims, t);
        v.indexToPatient = i16.indexToPatient;
        for (int z = 0; z < dims[2]; ++z)
            for (int y = 0; y < dims[1]; ++y)
                for (int x = 0; x < dims[0]; ++x) {
                    const std::size_t i = (std::size_t(z) * dims[1] + y) * dims[0] + x;
                    const int val = value(x, y, z);
                    switch (t) {
                        case ScalarType::UInt8:
                            v.voxels<std::uint8_t>()[i] = std::uint8_t(val);
                            break;
                        case ScalarType::UInt16:
                            v.voxels<std::uint16_t>()[i] = std::uint16_t(val);
                            break;
                        case ScalarType::Float32:
                            v.voxels<float>()[i] = float(val);
                            break;
                        case ScalarType::Int16:
                            v.voxels<std::int16_t>()[i] = std::int16_t(val);
                            break;
                    }
                }
        v.invalidateRange();
        return v;
    };
    for (ScalarType t : {ScalarType::UInt8, ScalarType::UInt16, ScalarType::Float32}) {
        const Volume v = convert(t);
        std::vector<float> img;
        CpuRenderer(v, 2).render(o, tf, img);
        EXPECT_EQ(test::maxAbsDiff(img, reference), 0.0f) << toString(t);
    }
}

TEST(CpuRenderer, EarlyTerminationChangesLittle) {
    const Volume v = test::makeCtLikeVolume({40, 44, 36});
    const TransferFunction tf({{-1024, 0, 0, 0, 0},
                               {-500, 0, 0, 0, 0},
                               {0, 0.3, 0.3, 0.2, 0.1},
                               {1500, 0.9, 0.9, 0.8, 0.7}});
    CpuRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 32;
    o.projection = projectionForNamedView({0, 0, 1}, v.dims, v.indexToPatient, 32, 32);
    std::vector<float> full, ert;
    RenderStats sFull, sErt;
    o.ertThreshold = 1.0f;
    r.render(o, tf, full, &sFull);
    o.ertThreshold = 0.99f;
    r.render(o, tf, ert, &sErt);
    // Stopping at α ≥ 0.99 leaves at most the remaining 1 % of transmittance unblended.
    EXPECT_LE(test::maxAbsDiff(full, ert), 0.01f);
    EXPECT_LT(sErt.samplesTaken, sFull.samplesTaken);
}

}  // namespace
}  // namespace vx

namespace vx {
namespace {

TEST(CpuRenderer, DegenerateVolumesAndCameraInside) {
    const TransferFunction tf({{0, 0.2, 0.2, 0.2, 0.2}, {100, 0.6, 0.6, 0.6, 0.6}});
    for (const std::array<int, 3>& dims :
         {std::array<int, 3>{1, 1, 1}, std::array<int, 3>{5, 5, 1}, std::array<int, 3>{1, 7, 9},
          std::array<int, 3>{2, 2, 2}}) {
        const Volume v = test::makeInt16Volume(
            dims, {1, 1, 1}, [](int x, int y, int z) { return 10 * (x + y + z); });
        CpuRenderer r(v, 2);
        for (IntegrationMode m : {IntegrationMode::Composite, IntegrationMode::MaximumIntensity}) {
            RenderOptions o;
            o.width = o.height = 16;
            o.projection = projectionForNamedView({10, 80, 1}, v.dims, v.indexToPatient, 16, 16);
            o.mode = m;
            o.shade = true;
            o.preintegrate = true;
            std::vector<float> img;
            ASSERT_NO_THROW(r.render(o, tf, img));
            for (float f : img) ASSERT_TRUE(std::isfinite(f));
        }
    }
    // The camera inside the volume (zoom 12): rays start at the near plane, inside the box.
    const Volume ct = test::makeCtLikeVolume({40, 44, 36});
    CpuRenderer r(ct, 2);
    RenderOptions o;
    o.width = o.height = 24;
    o.projection = projectionForNamedView({0, 0, 12}, ct.dims, ct.indexToPatient, 24, 24);
    const CameraParams cam = cameraForNamedView({0, 0, 12}, ct.dims, ct.indexToPatient, 24, 24);
    Mat4d toIndex;
    ASSERT_TRUE(invert(ct.indexToPatient, toIndex));
    const Vec3d eye = transformPoint(toIndex, cam.position);
    EXPECT_GT(eye.y, 0.0);  // the eye is inside the box along y (anterior-posterior)
    EXPECT_LT(eye.y, ct.dims[1] - 1.0);
    std::vector<float> img;
    r.render(o, TransferFunction({{-1024, 0.01, 0.01, 0.01, 0.01}, {3071, 0.5, 0.5, 0.5, 0.5}}),
             img);
    for (float f : img) ASSERT_TRUE(std::isfinite(f));
    EXPECT_GT(img[std::size_t(12 * 24 + 12) * 4 + 3], 0.0f);
}

}  // namespace
}  // namespace vx

namespace vx {
namespace {

// RenderStats::samplesVisible counts the composite samples of source α > 0: all of them under a
// TF that is nowhere transparent, none under one that is transparent everywhere, some in between
// (never more than were taken), and none in the scalar modes; skipping leaves it as it was.
TEST(CpuRenderer, VisibleSamplesAreTheTakenOnesOfPositiveAlpha) {
    const Volume v = test::makeCtLikeVolume({40, 44, 36});
    CpuRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 32;
    o.projection = projectionForNamedView({30, 10, 1}, v.dims, v.indexToPatient, 32, 32);
    o.ertThreshold = 1.0f;  // every sample of every ray
    std::vector<float> img;
    for (const bool pre : {false, true}) {
        o.preintegrate = pre;
        o.skip = false;
        RenderStats all;
        r.render(o, test::constantTf(0.01), img, &all);
        EXPECT_GT(all.samplesTaken, 0u);
        EXPECT_EQ(all.samplesVisible, all.samplesTaken) << "pre-integrated " << pre;
        RenderStats none;
        r.render(o, test::constantTf(0.0), img, &none);
        EXPECT_EQ(none.samplesVisible, 0u);
        const TransferFunction bone({{-1024, 0, 0, 0, 0}, {200, 0, 0, 0, 0}, {1000, 0.4, 0.4, 0.4, 0.4}});
        RenderStats some, skipped;
        r.render(o, bone, img, &some);
        EXPECT_GT(some.samplesVisible, 0u);
        EXPECT_LT(some.samplesVisible, some.samplesTaken / 4) << "bone is a small share of a CT-like torso";
        o.skip = true;
        r.render(o, bone, img, &skipped);
        EXPECT_EQ(skipped.samplesVisible, some.samplesVisible) << "skipping leaves out transparent samples only";
        EXPECT_LT(skipped.samplesTaken, some.samplesTaken);
    }
    o.mode = IntegrationMode::MaximumIntensity;
    RenderStats mip;
    r.render(o, test::constantTf(0.01), img, &mip);
    EXPECT_GT(mip.samplesTaken, 0u);
    EXPECT_EQ(mip.samplesVisible, 0u) << "composite samples only";
}

}  // namespace
}  // namespace vx
