// GPU parity (DESIGN.md §8, STYLE.md G9a): the shared renderPixel run by CUDA, one thread per
// pixel, against the CPU backend on the same FrameParams. Skipped, with a message, without a GPU.

#include <gtest/gtest.h>

#include <ostream>

#include "render_check.h"
#include "render_test_util.h"
#include "vx/kernels/gpu_devices.h"

namespace vx {
namespace {

// Same samples, same tables, so only float rounding differs: nvcc contracts a·b + c into FMA by
// default and the device expm1f/log1pf/sqrtf may differ from glibc's by an ulp or two. That is
// the magnitude of float32 against float64 (≤ 1e-5 measured, render_precision_test.cpp), so the
// same 1e-4 bound applies; float64 on both sides should agree far closer.
constexpr float kFloatTolerance = 1e-4f;
constexpr float kDoubleTolerance = 1e-6f;

struct GpuCase {
    const char* name;
    IntegrationMode mode;
    bool preintegrate, shade, skip, jitter, float64;
};

// Names the case in test listings (the default prints raw bytes, pointers included).
void PrintTo(const GpuCase& c, std::ostream* os) { *os << c.name; }

class GpuParity : public ::testing::TestWithParam<GpuCase> {};

TEST_P(GpuParity, SharedRayCasterMatchesTheCpuBackend) {
    const GpuInventory inv = listGpuDevices();
    if (inv.devices.empty()) GTEST_SKIP() << "No GPU to compare against: " << inv.note;
    const GpuCase c = GetParam();
    static const Volume v = test::makeCtLikeVolume({96, 100, 80});
    const TransferFunction tf =
        c.mode == IntegrationMode::Composite
            ? TransferFunction({{-1024, 0, 0, 0, 0},
                                {-200, 0, 0, 0, 0},
                                {-100, 0.01, 0.009, 0.006, 0.004},
                                {60, 0.03, 0.03, 0.01, 0.01},
                                {300, 0.06, 0.05, 0.03, 0.03},
                                {1200, 0.5, 0.48, 0.46, 0.42},
                                {3071, 0.9, 0.9, 0.9, 0.9}})
            : TransferFunction({{-1100, 0.05, 0.05, 0.03, 0.02}, {1500, 1, 1, 0.9, 0.8}});
    CpuRenderer cpu(v, 0);
    RenderOptions o;
    o.width = 160;
    o.height = 144;
    o.projection = projectionForNamedView({40, 15, 1.3}, v.dims, v.indexToPatient, 160, 144);
    o.mode = c.mode;
    o.preintegrate = c.preintegrate;
    o.shade = c.shade;
    o.skip = c.skip;
    o.jitter = c.jitter;
    o.float64 = c.float64;
    o.clipPlanes = {{0.2, -1, 0.1, 70}};
    std::vector<float> host, device;
    cpu.render(o, tf, host);
    const FrameParams fp = cpu.prepareFrame(o, tf);
    double ms = 0.0;
    renderOnDeviceForTest(fp, v, c.float64, device, &ms);
    ASSERT_EQ(device.size(), host.size());
    const float worst = test::maxAbsDiff(device, host);
    std::printf("[ gpu      ] %s on %s: max |GPU − CPU| = %.3g, mean %.3g, kernel %.3f ms\n",
                c.name, inv.devices[0].name.c_str(), double(worst), test::meanAbsDiff(device, host),
                ms);
    EXPECT_LE(worst, c.float64 ? kDoubleTolerance : kFloatTolerance) << c.name;
    EXPECT_GT(test::meanAlpha(host), 0.01);
}

INSTANTIATE_TEST_SUITE_P(
    Modes, GpuParity,
    ::testing::Values(
        GpuCase{"composite", IntegrationMode::Composite, false, false, false, false, false},
        GpuCase{"compositeSkip", IntegrationMode::Composite, false, false, true, false, false},
        GpuCase{"preintegratedSkipJitter", IntegrationMode::Composite, true, false, true, true,
                false},
        GpuCase{"shadedSkip", IntegrationMode::Composite, false, true, true, false, false},
        GpuCase{"shadedPreintegrated64", IntegrationMode::Composite, true, true, true, false, true},
        GpuCase{"composite64", IntegrationMode::Composite, false, false, false, false, true},
        GpuCase{"mipSkip", IntegrationMode::MaximumIntensity, false, false, true, false, false},
        GpuCase{"minipSkip", IntegrationMode::MinimumIntensity, false, false, true, false, false},
        GpuCase{"average", IntegrationMode::AverageIntensity, false, false, true, false, false},
        GpuCase{"mip64", IntegrationMode::MaximumIntensity, false, false, true, false, true}),
    [](const auto& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace vx
