// float32 against the float64 reference on the same samples (DESIGN.md §8): same sample grid,
// same tables; only the arithmetic differs.

#include <gtest/gtest.h>

#include <ostream>

#include "render_test_util.h"

namespace vx {
namespace {

struct PrecisionCase {
    const char* name;
    IntegrationMode mode;
    bool preintegrate;
    bool shade;
};

// Names the case in test listings (the default prints raw bytes, pointers included).
void PrintTo(const PrecisionCase& c, std::ostream* os) { *os << c.name; }

// Tolerances, per channel of pre-multiplied RGBA in [0, 1]. Both paths integrate the same samples
// (renderPixel decides the ray, the clip and the sample count in double), so what remains is
// float32 rounding: sample positions off by ~1e-7 relative in λ (≤ ~1e-5 voxel here), which across
// a bone edge of ~2000 HU/voxel moves a value by ≤ 0.02 HU, times TF slopes ≤ 6e-4 α/HU: ~1e-5 α
// per sample at worst, mostly cancelling; plus float32 blending and the normalised gradient in
// shading. Measured worst on these views (2026-12, x86-64 GCC 12 -O2): 1e-6 unshaded, 1e-5 shaded;
// mean ≤ 2e-7. We allow 1e-4 on the worst channel (a tenth of an 8-bit level's half) and 1e-6 on
// the mean: 10× margin, while any systematic float32 bug (a lost correction, a wrong cast, a
// sample flipping in or out) is far above either.
constexpr float kMaxTolerance = 1e-4f;
constexpr double kMeanTolerance = 1e-6;

class PrecisionTest : public ::testing::TestWithParam<PrecisionCase> {};

TEST_P(PrecisionTest, Float32MatchesFloat64) {
    const PrecisionCase c = GetParam();
    static const Volume v = test::makeCtLikeVolume();
    const TransferFunction tf = test::layeredCtTf();
    // Scalar modes need a TF that shows low and middle values too (MinIP sees air, average tissue).
    const TransferFunction ramp({{-1100, 0.05, 0.05, 0.03, 0.02}, {1500, 1, 1, 0.9, 0.8}});
    const TransferFunction& used = c.mode == IntegrationMode::Composite ? tf : ramp;
    CpuRenderer r(v, 2);
    for (const NamedView& view :
         {NamedView{0, 0, 1}, NamedView{35, 20, 1.4}, NamedView{200, -40, 2}}) {
        RenderOptions o;
        o.width = o.height = 48;
        o.projection = projectionForNamedView(view, v.dims, v.indexToPatient, 48, 48);
        o.mode = c.mode;
        o.preintegrate = c.preintegrate;
        o.shade = c.shade;
        o.ertThreshold = 1.0f;  // every sample: the strictest comparison
        std::vector<float> f32, f64;
        o.float64 = false;
        r.render(o, used, f32);
        o.float64 = true;
        r.render(o, used, f64);
        EXPECT_LE(test::maxAbsDiff(f32, f64), kMaxTolerance) << c.name << " az " << view.azimuthDeg;
        EXPECT_LE(test::meanAbsDiff(f32, f64), kMeanTolerance)
            << c.name << " az " << view.azimuthDeg;
        EXPECT_GT(test::meanAlpha(f64), 0.01) << "the view must show something";
    }
}

INSTANTIATE_TEST_SUITE_P(
    Modes, PrecisionTest,
    ::testing::Values(PrecisionCase{"composite", IntegrationMode::Composite, false, false},
                      PrecisionCase{"preintegrated", IntegrationMode::Composite, true, false},
                      PrecisionCase{"shaded", IntegrationMode::Composite, false, true},
                      PrecisionCase{"shadedPreintegrated", IntegrationMode::Composite, true, true},
                      PrecisionCase{"mip", IntegrationMode::MaximumIntensity, false, false},
                      PrecisionCase{"minip", IntegrationMode::MinimumIntensity, false, false},
                      PrecisionCase{"average", IntegrationMode::AverageIntensity, false, false}),
    [](const auto& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace vx
