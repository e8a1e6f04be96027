// Segments on the CUDA backend against the CPU backend (docs/SEGMENTS.md): the same label indices,
// tables and brick classes (segments.h builds them on the host for both), so with the software
// sampler only float rounding differs. Skips, with a message, where no GPU is present.
#include <filesystem>
#include <memory>

#include <gtest/gtest.h>

#include "render_test_util.h"
#include "support/test_data.h"
#include "vx/io/volume_io.h"
#include "vx/kernels/cuda_renderer.h"
#include "vx/kernels/gpu_devices.h"

namespace vx {
namespace {

// As cuda_renderer_test.cpp: FMA contraction and the device's libm against glibc, float32.
constexpr float kSoftwareFloatTolerance = 1e-4f;
// Real CT: one 8-bit level (the bound).
constexpr float kRealCtTolerance = 1.0f / 255.0f;

#define VX_REQUIRE_GPU_FOR_SEGMENTS()                                                                  \
    do {                                                                                               \
        const GpuInventory inv_ = listGpuDevices();                                                    \
        if (inv_.devices.empty()) GTEST_SKIP() << "No GPU to test the CUDA backend on: " << inv_.note; \
    } while (0)

TransferFunction redTf(double a) { return TransferFunction({{-4000, a, a, 0, 0}, {4000, a, a, 0, 0}}); }

Volume labelsFor(const Volume& v) {
    Volume l(v.dims, ScalarType::UInt8);
    l.indexToPatient = v.indexToPatient;
    auto& vox = l.voxels<std::uint8_t>();
    for (int z = 0; z < v.dims[2]; ++z)
        for (int y = 0; y < v.dims[1]; ++y)
            for (int x = 0; x < v.dims[0]; ++x) {
                const double dx = x - 0.4 * v.dims[0], dy = y - 0.5 * v.dims[1], dz = z - 0.5 * v.dims[2];
                const double r2 = dx * dx + dy * dy + dz * dz;
                vox[(std::size_t(z) * v.dims[1] + y) * v.dims[0] + x] = r2 < 150 ? 2 : (x > 0.6 * v.dims[0] ? 7 : 0);
            }
    return l;
}

TEST(CudaSegments, ABatchOverALabelVolumeTakesOneTf) {
    VX_REQUIRE_GPU_FOR_SEGMENTS();
    const Volume v = test::makeCtLikeVolume({64, 60, 48});
    CudaRenderer gpu(v);
    gpu.setLabels(labelsFor(v));
    RenderOptions o;
    o.width = o.height = 64;
    o.projection = projectionForNamedView({35, 20, 1.2}, v.dims, v.indexToPatient, 64, 64);
    const TransferFunction a = redTf(0.02), b = redTf(0.05);
    // Its segment tables are built from the frame's TF: one copy a launch.
    EXPECT_THROW(gpu.submitBatch({o, o}, {&a, &b}, GpuSampler::Software), std::invalid_argument);
    std::vector<std::vector<std::uint8_t>> out;
    gpu.submitBatch({o, o}, {&a, &a}, GpuSampler::Software);  // the renderer goes on
    gpu.finishBatch(out);
    EXPECT_EQ(out.size(), 2u);
    EXPECT_EQ(out[0], out[1]);
}

TEST(CudaSegments, SoftwareSamplerMatchesTheCpuBackend) {
    VX_REQUIRE_GPU_FOR_SEGMENTS();
    const Volume v = test::makeCtLikeVolume({64, 60, 48});
    const Volume labels = labelsFor(v);
    CpuRenderer cpu(v, 0);
    CudaRenderer gpu(v);
    cpu.setLabels(labels);
    gpu.setLabels(labels);
    const TransferFunction tf = test::constantTf(0.02, 0.6);
    for (bool pre : {false, true}) {
        for (bool shade : {false, true}) {
            for (const std::vector<int>& hidden : {std::vector<int>{}, std::vector<int>{0}, std::vector<int>{0, 7}}) {
                RenderOptions o;
                o.width = o.height = 96;
                o.projection = projectionForNamedView({35, 20, 1.2}, v.dims, v.indexToPatient, 96, 96);
                o.preintegrate = pre;
                o.shade = shade;
                o.segmentTfs = {{2, redTf(0.3)}};
                o.hiddenLabels = hidden;
                std::vector<float> host, device, deviceOff, deviceBf, deviceRuns;
                cpu.render(o, tf, host);
                gpu.setSkipScheme(GpuSkipScheme::Fused);
                gpu.render(o, tf, device, GpuSampler::Software);
                gpu.setSkipScheme(GpuSkipScheme::BreadthFirst);
                gpu.render(o, tf, deviceBf, GpuSampler::Software);
                gpu.setSkipScheme(GpuSkipScheme::Runs);
                gpu.render(o, tf, deviceRuns, GpuSampler::Software);
                o.skip = false;
                gpu.render(o, tf, deviceOff, GpuSampler::Software);
                EXPECT_LE(test::maxAbsDiff(device, host), kSoftwareFloatTolerance) << pre << shade << hidden.size();
                EXPECT_LE(test::maxAbsDiff(deviceBf, host), kSoftwareFloatTolerance) << pre << shade << hidden.size();
                EXPECT_LE(test::maxAbsDiff(deviceRuns, host), kSoftwareFloatTolerance) << pre << shade << hidden.size();
                EXPECT_LE(test::maxAbsDiff(device, deviceOff), 1.0f / 255.0f) << "skipping on ≡ off on the GPU";
            }
        }
    }
    gpu.setSkipScheme(GpuSkipScheme::Fused);
}

TEST(CudaSegments, RealAbdomenShowOnlyTheLiverMatchesTheCpu) {
    VX_REQUIRE_GPU_FOR_SEGMENTS();
    const auto dicom = std::filesystem::path(VX_TEST_DATA_DIR) / "ct_abdomen_organs_dicom_seg" / "dicom";
    const auto nrrd = test::sharedDataDir() / "ct_abdomen_organs_dicom_seg" / "labels.nrrd";
    if (!std::filesystem::is_directory(dicom) || !std::filesystem::exists(nrrd))
        GTEST_SKIP() << "the abdomen CT is not unpacked under " << dicom;
    const Volume ct = loadVolume(dicom);
    const Volume labels = loadLabelMap(nrrd, ct);
    CpuRenderer cpu(ct, 0);
    CudaRenderer gpu(ct);
    cpu.setLabels(labels);
    gpu.setLabels(labels);
    const TransferFunction tf = TransferFunction::load(test::presetPath("internal"));
    RenderOptions o;
    o.width = o.height = 256;
    o.projection = projectionForNamedView({25, 20, 1.0}, ct.dims, ct.indexToPatient, 256, 256);
    o.preintegrate = true;
    o.shade = true;
    o.segmentTfs = {{1, redTf(0.2)}};
    for (const std::vector<int>& hidden : {std::vector<int>{}, std::vector<int>{0, 6, 1}}) {
        o.hiddenLabels = hidden;
        std::vector<float> host, device;
        cpu.render(o, tf, host);
        gpu.render(o, tf, device, GpuSampler::Software);
        EXPECT_LE(test::maxAbsDiff(device, host), kRealCtTolerance) << hidden.size();
        gpu.render(o, tf, device, GpuSampler::Hardware);  // runs; its error is the hardware sampler's
        EXPECT_LE(test::meanAbsDiff(device, host), 2e-3) << hidden.size();
    }
}

}  // namespace
}  // namespace vx
