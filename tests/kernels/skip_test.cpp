// Empty-space skipping on ≡ off within 1/255 (DESIGN.md §4): every mode, a CT-like volume, the
// four stand-in presets, with pre-integration, shading, jitter and clip planes.

#include <gtest/gtest.h>

#include <filesystem>
#include <optional>

#include "render_test_util.h"

namespace vx {
namespace {

constexpr float kSkipTolerance = 1.0f / 255.0f;

struct SkipCase {
    const char* name;
    IntegrationMode mode;
    bool preintegrate;
    bool shade;
};

const SkipCase kCases[] = {
    {"composite", IntegrationMode::Composite, false, false},
    {"preintegrated", IntegrationMode::Composite, true, false},
    {"shaded", IntegrationMode::Composite, false, true},
    {"shadedPreintegrated", IntegrationMode::Composite, true, true},
    {"mip", IntegrationMode::MaximumIntensity, false, false},
    {"minip", IntegrationMode::MinimumIntensity, false, false},
    {"average", IntegrationMode::AverageIntensity, false, false},
};

const Volume& ctVolume() {
    static const Volume v = test::makeCtLikeVolume({72, 76, 60});
    return v;
}

TransferFunction syntheticTf() {
    return TransferFunction({{-1024, 0, 0, 0, 0},
                             {100, 0, 0, 0, 0},
                             {250, 0.05, 0.05, 0.02, 0.02},
                             {260, 0, 0, 0, 0},
                             {600, 0, 0, 0, 0},
                             {1300, 0.7, 0.7, 0.68, 0.6}});
}

std::optional<TransferFunction> loadTf(const std::string& name) {
    if (name == "synthetic") return syntheticTf();
    if (!std::filesystem::exists(test::presetPath(name))) return std::nullopt;
    return TransferFunction::load(test::presetPath(name));
}

class SkipTest : public ::testing::TestWithParam<std::tuple<std::string, int>> {};

TEST_P(SkipTest, SkipOnEqualsOff) {
    const auto& [tfName, caseIndex] = GetParam();
    const SkipCase& c = kCases[caseIndex];
    const std::optional<TransferFunction> tf = loadTf(tfName);
    if (!tf) {
        GTEST_SKIP() << "Preset " << tfName << " not found at " << test::presetPath(tfName)
                     << "; set VOXCAST_SHARED_DIR to the shared/ folder.";
    }
    const Volume& v = ctVolume();
    CpuRenderer r(v, 2);
    std::uint64_t skippedTotal = 0;
    int view = 0;
    for (const NamedView& nv :
         {NamedView{0, 0, 1}, NamedView{60, 25, 1.3}, NamedView{170, -35, 2.5}}) {
        RenderOptions o;
        o.width = o.height = 40;
        o.projection = projectionForNamedView(nv, v.dims, v.indexToPatient, 40, 40);
        o.mode = c.mode;
        o.preintegrate = c.preintegrate;
        o.shade = c.shade;
        o.jitter = view == 1;
        if (view == 2) o.clipPlanes = {{0.3, -1, 0.2, 40}};  // an oblique cut through the torso
        std::vector<float> on, off;
        RenderStats sOn, sOff;
        o.skip = false;
        r.render(o, *tf, off, &sOff);
        o.skip = true;
        r.render(o, *tf, on, &sOn);
        EXPECT_LE(test::maxAbsDiff(on, off), kSkipTolerance)
            << tfName << " " << c.name << " view " << view;
        if (c.mode == IntegrationMode::MaximumIntensity ||
            c.mode == IntegrationMode::MinimumIntensity) {
            // Exact rules: a skipped brick cannot change the running extreme.
            EXPECT_EQ(test::maxAbsDiff(on, off), 0.0f) << tfName << " " << c.name;
        }
        EXPECT_EQ(sOff.samplesSkipped, 0u);
        EXPECT_LE(sOn.samplesTaken, sOff.samplesTaken + sOn.samplesSkipped);
        skippedTotal += sOn.samplesSkipped;
        ++view;
    }
    if (c.mode != IntegrationMode::AverageIntensity) {
        EXPECT_GT(skippedTotal, 0u) << "skipping should find empty space on a torso";
    } else {
        EXPECT_EQ(skippedTotal, 0u) << "average counts every sample";
    }
}

INSTANTIATE_TEST_SUITE_P(
    PresetsAndModes, SkipTest,
    ::testing::Combine(::testing::Values("synthetic", "internal", "muscle", "bones", "native"),
                       ::testing::Range(0, int(std::size(kCases)))),
    [](const auto& p) { return std::get<0>(p.param) + "_" + kCases[std::get<1>(p.param)].name; });

TEST(Skip, OtherBrickSizesAgreeToo) {
    const Volume& v = ctVolume();
    const TransferFunction tf = syntheticTf();
    CpuRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 40;
    o.projection = projectionForNamedView({100, 10, 1.1}, v.dims, v.indexToPatient, 40, 40);
    std::vector<float> off, on;
    o.skip = false;
    r.render(o, tf, off);
    o.skip = true;
    for (const std::vector<int>& sizes : {std::vector<int>{4}, std::vector<int>{4, 16, 32},
                                          std::vector<int>{5, 12}, std::vector<int>{8, 64}}) {
        o.brickSizes = sizes;
        r.render(o, tf, on);
        EXPECT_LE(test::maxAbsDiff(on, off), kSkipTolerance) << sizes.size() << " levels";
    }
}

TEST(Skip, TransparentTfSkipsEverything) {
    const Volume& v = ctVolume();
    CpuRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 24;
    o.projection = projectionForNamedView({0, 0, 1}, v.dims, v.indexToPatient, 24, 24);
    std::vector<float> img;
    RenderStats st;
    r.render(o, TransferFunction(), img, &st);
    EXPECT_EQ(st.samplesTaken, 0u);
    EXPECT_GT(st.samplesSkipped, 0u);
    for (float f : img) EXPECT_EQ(f, 0.0f);
}

}  // namespace
}  // namespace vx

namespace vx {
namespace {

TEST(Skip, TfEditsReclassifyWithoutRebuilding) {
    const Volume& v = ctVolume();
    CpuRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 32;
    o.projection = projectionForNamedView({300, 5, 1.2}, v.dims, v.indexToPatient, 32, 32);
    const TransferFunction a = syntheticTf();
    const TransferFunction b({{-1024, 0, 0, 0, 0},
                              {-900, 0, 0, 0, 0},
                              {-850, 0.2, 0.1, 0.1, 0.2},
                              {-800, 0, 0, 0, 0}});  // lungs only
    for (const TransferFunction* tf : {&a, &b, &a, &b}) {
        std::vector<float> on, off;
        o.skip = true;
        r.render(o, *tf, on);
        o.skip = false;
        r.render(o, *tf, off);
        EXPECT_LE(test::maxAbsDiff(on, off), kSkipTolerance);
        EXPECT_GT(test::meanAlpha(off), 0.001);
    }
}

}  // namespace
}  // namespace vx

#include "vx/kernels/skip.h"

namespace vx {
namespace {

TEST(Skip, TightenIntervalStopsAtAnOpaqueBrick) {
    // Four bricks of 4 voxels along x; brick 1 is opaque (α ≥ 0.9 per unit), the others visible.
    const float minMax[8] = {0, 1, 0, 1, 0, 1, 0, 1};
    const std::uint8_t occ[4] = {kBrickVisible, kBrickVisible, kBrickVisible, kBrickVisible};
    const float minAlpha[4] = {0.0f, 0.9f, 0.0f, 0.0f};
    SkipLevelView lv;
    lv.minMax = minMax;
    lv.occupancy = occ;
    lv.minOpacity = minAlpha;
    lv.nbx = 4;
    lv.nby = lv.nbz = 1;
    lv.brickSize = 4;
    const Ray<double> r{{-1.0, 0.0, 0.0}, {1.0, 0.0, 0.0}};
    double t0 = 1.0, t1 = 17.0;  // x from 0 to 16
    ASSERT_TRUE(tightenInterval(r, lv, t0, t1, 0.5, 0.5, 1.0f));
    EXPECT_DOUBLE_EQ(t1, 17.0);  // ERT off: the last visible brick bounds the ray
    t0 = 1.0;
    t1 = 17.0;
    // 7 whole segments of α' = 1 − 0.1^0.5 leave 0.316^7 ≈ 3e-4 of transmittance: ERT fires.
    ASSERT_TRUE(tightenInterval(r, lv, t0, t1, 0.5, 0.5, 0.99f));
    EXPECT_DOUBLE_EQ(t0, 1.0);
    EXPECT_DOUBLE_EQ(t1, 9.0);  // the opaque brick's exit, x = 8
    // A threshold the chord cannot reach keeps walking.
    EXPECT_FALSE(brickEndsRay(0.01f, 4.0, 8.0, 0.5, 0.5, 0.99f));
}

TEST(Skip, OpaqueBricksEndRaysWhereEarlyTerminationWould) {
    const Volume v = test::makeInt16Volume({40, 40, 40}, {1, 1, 1}, [](int x, int y, int z) {
        return 800 + int(100 * test::hashNoise(x, y, z));
    });
    const TransferFunction tf({{0, 0.3, 0.3, 0.2, 0.1}, {1000, 0.8, 0.7, 0.6, 0.5}});
    CpuRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 32;
    o.projection = projectionForNamedView({20, 30, 1}, v.dims, v.indexToPatient, 32, 32);
    o.brickSizes = {4, 8};
    for (bool preintegrate : {false, true}) {
        o.preintegrate = preintegrate;
        std::vector<float> on, off;
        RenderStats sOn, sOff;
        o.skip = false;
        r.render(o, tf, off, &sOff);
        o.skip = true;
        r.render(o, tf, on, &sOn);
        EXPECT_EQ(test::maxAbsDiff(on, off), 0.0f);
        EXPECT_EQ(sOn.samplesTaken, sOff.samplesTaken);  // every ray still ends by ERT
    }
}

}  // namespace
}  // namespace vx
