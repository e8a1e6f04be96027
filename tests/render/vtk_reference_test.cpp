// VTK's ray casters as the reference image (issue 3): on the real torso CT resampled to isotropic
// voxels (so VTK's millimetre sample distance and our index-space step take the same samples), with
// matched camera, sample distance, TF and no jitter, compared by PSNR with named thresholds.
#include <memory>

#include <gtest/gtest.h>

#include "image_compare.h"
#include "support/test_data.h"
#include "vtk_reference.h"
#include "vx/geometry/camera.h"
#include "vx/io/volume_io.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/volume/resample.h"

namespace fs = std::filesystem;

namespace vx::test {
namespace {

fs::path outputDir() { return fs::path(VX_TEST_OUTPUT_DIR) / "vtk_reference"; }

TEST(VtkCamera, OurProjectionPutsPointsWhereVtkDoes) {
    Mat4d i2p = Mat4d::identity();  // an anisotropic, shifted grid
    i2p.m[0][0] = 0.9;
    i2p.m[1][1] = 1.1;
    i2p.m[2][2] = 2.5;
    i2p.m[0][3] = -120;
    i2p.m[1][3] = 40;
    i2p.m[2][3] = 700;  // patient coordinates far from the origin
    const std::array<int, 3> dims{200, 180, 90};
    std::vector<CameraParams> cameras;
    for (NamedView v : {NamedView{0, 0, 1}, NamedView{35, 20, 1.5}, NamedView{-120, -60, 0.8}})
        cameras.push_back(cameraForNamedView(v, dims, i2p, 320, 240));
    CameraParams inside = cameras[0];  // camera inside the volume
    inside.position = transformPoint(i2p, Vec3d{100, 90, 45});
    inside.focalPoint = transformPoint(i2p, Vec3d{100, 0, 45});
    inside.clippingNear = 0.5;
    inside.clippingFar = 400;
    cameras.push_back(inside);
    CameraParams parallel = cameras[1];
    parallel.parallelProjection = true;
    parallel.parallelScale = 150;
    cameras.push_back(parallel);
    int compared = 0;
    for (const CameraParams& cam : cameras) {
        const Mat4d P = projectionFromCamera(cam, i2p, 320, 240);
        for (Vec3d idx : {Vec3d{0, 0, 0}, Vec3d{199, 179, 89}, Vec3d{100, 20, 60}, Vec3d{13.5, 150.25, 7.75}}) {
            const Vec3d world = transformPoint(i2p, idx);
            const Vec3d vtk = vtkWorldToImage(cam, 320, 240, world);
            const Vec3d ours = projectPoint(P, idx);
            if (!(std::isfinite(vtk.z) && vtk.z > 0 && vtk.z < 1)) continue;  // behind or beyond the planes
            EXPECT_NEAR(ours.x, vtk.x, 1e-6) << "camera at " << cam.position.x << "," << cam.position.y;
            EXPECT_NEAR(ours.y, vtk.y, 1e-6);
            EXPECT_NEAR(ours.z, vtk.z, 1e-9);
            ++compared;
        }
    }
    EXPECT_GE(compared, 16);  // most points lie between the planes; the test must not pass vacuously
}

/// The torso CT resampled to 2 mm isotropic voxels (275 × 275 × 200), loaded once per process.
const Volume& isotropicTorso() {
    static std::unique_ptr<Volume> v;
    if (!v) {
        const Volume src = loadVolume(unpackedDataDir() / "ct_torso_pancreas_dicom" / "dicom");
        v = std::make_unique<Volume>(resampleTrilinear(src, dimsForSpacing(src, 2.0)));
    }
    return *v;
}

struct ReferenceCase {
    const char* name;
    IntegrationMode mode;
    const char* preset;  ///< stand-in preset file in shared/presets, or nullptr for a grey ramp
    bool shade;
    VtkMapper mapper;
};

std::ostream& operator<<(std::ostream& os, const ReferenceCase& c) { return os << c.name; }

class VtkReference : public ::testing::TestWithParam<ReferenceCase> {};

TEST_P(VtkReference, MatchesVtkWithinThePsnrThreshold) {
    VX_REQUIRE_SHARED_DATA();
    const ReferenceCase& c = GetParam();
    const Volume& vol = isotropicTorso();
    const TransferFunction tf =
        c.preset ? TransferFunction::load(fs::path(VX_SHARED_DIR) / "presets" / c.preset)
                 : TransferFunction({{-1000, 1, 0, 0, 0}, {1988, 1, 1, 1, 1}}, 1.0, "grey ramp");
    constexpr int kSize = 256;
    constexpr float kStep = 0.5f;  // voxels; 2 mm voxels → 1 mm, VTK's sample distance below
    for (NamedView view : {NamedView{0, 0, 1}, NamedView{35, 20, 1}}) {
        const CameraParams cam = cameraForNamedView(view, vol.dims, vol.indexToPatient, kSize, kSize);
        RenderOptions o;
        o.projection = projectionFromCamera(cam, vol.indexToPatient, kSize, kSize);
        o.width = o.height = kSize;
        o.mode = c.mode;
        o.step = kStep;
        o.ertThreshold = 1.0f;  // VTK's GPU mapper terminates at 0.99 too, but its fixed-point one differs
        o.shade = c.shade;
        o.preintegrate = false;  // VTK does not pre-integrate
        o.jitter = false;
        CpuRenderer renderer(vol);
        std::vector<float> rgba;
        renderer.render(o, tf, rgba);
        RgbImage ours{kSize, kSize, std::vector<float>(kSize * kSize * 3)};
        for (int i = 0; i < kSize * kSize; ++i)
            for (int ch = 0; ch < 3; ++ch) ours.rgb[i * 3 + ch] = std::fmin(std::fmax(rgba[i * 4 + ch], 0.f), 1.f);

        VtkScene scene;
        scene.camera = cam;
        scene.width = scene.height = kSize;
        scene.mode = c.mode;
        scene.tf = &tf;
        scene.sampleDistanceMm = kStep * vol.spacing.x;
        scene.shade = c.shade;
        scene.mapper = c.mapper;
        const RgbImage ref = renderWithVtk(vol, scene);

        const ImageDiff d = compareImages(ref, ours);
        const double threshold = c.mode == IntegrationMode::Composite ? kVtkCompositeMinPsnrDb : kVtkMipMinPsnrDb;
        const std::string name = std::string(c.name) + "_az" + std::to_string(int(view.azimuthDeg));
        RecordProperty(name + "_psnr_db", std::to_string(d.psnrDb));
        std::printf("%s: PSNR %.2f dB (threshold %.0f), max |diff| %.3f, mean %.5f, bias %+.5f\n", name.c_str(),
                    d.psnrDb, threshold, d.maxAbs, d.meanAbs, d.meanSigned);
        writeComparison(outputDir(), name, ref, ours);
        if (c.mapper == VtkMapper::FixedPoint) {
            // The fixed-point mapper has its own model (15-bit fixed-point compositing, its own ray
            // start and step): VTK's two mappers differ from each other by about as much as we differ
            // from it. The matched-model criterion: we are no farther from it than VTK's GPU mapper
            // is (within kMapperMarginDb), while the threshold above holds against the GPU mapper.
            VtkScene gpuScene = scene;
            gpuScene.mapper = VtkMapper::Gpu;
            const ImageDiff mappers = compareImages(ref, renderWithVtk(vol, gpuScene));
            constexpr double kMapperMarginDb = 1.0;
            std::printf("  VTK GPU vs fixed-point mapper: PSNR %.2f dB\n", mappers.psnrDb);
            EXPECT_TRUE(d.psnrDb >= threshold || d.psnrDb >= mappers.psnrDb - kMapperMarginDb)
                << name << ": " << d.psnrDb << " dB against VTK's fixed-point mapper, whose GPU mapper gets "
                << mappers.psnrDb << " dB; images in " << outputDir();
        } else {
            EXPECT_GE(d.psnrDb, threshold) << name << ": images in " << outputDir();
        }
    }
}

INSTANTIATE_TEST_SUITE_P(
    Torso, VtkReference,
    ::testing::Values(ReferenceCase{"mip_gpu", IntegrationMode::MaximumIntensity, nullptr, false, VtkMapper::Gpu},
                      ReferenceCase{"mip_fixedpoint", IntegrationMode::MaximumIntensity, nullptr, false, VtkMapper::FixedPoint},
                      ReferenceCase{"bones_gpu", IntegrationMode::Composite, "bones.json", false, VtkMapper::Gpu},
                      ReferenceCase{"internal_gpu", IntegrationMode::Composite, "internal.json", false, VtkMapper::Gpu},
                      ReferenceCase{"bones_fixedpoint", IntegrationMode::Composite, "bones.json", false, VtkMapper::FixedPoint},
                      ReferenceCase{"bones_shaded_gpu", IntegrationMode::Composite, "bones.json", true, VtkMapper::Gpu},
                      ReferenceCase{"internal_shaded_gpu", IntegrationMode::Composite, "internal.json", true, VtkMapper::Gpu}),
    [](const ::testing::TestParamInfo<ReferenceCase>& p) { return std::string(p.param.name); });

}  // namespace
}  // namespace vx::test
