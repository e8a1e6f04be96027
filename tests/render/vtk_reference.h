#pragma once
// VTK's ray casters as the reference renderer (DESIGN.md §8, STYLE.md G9c): the same volume, camera,
// transfer function and sample distance, jitter off, rendered offscreen (needs an X display: run
// under scripts/with-xvfb.sh).
#include <ctime>
#include <memory>
#include <vector>

#include "image_compare.h"
#include "vx/geometry/camera.h"
#include "vx/kernels/frame_params.h"
#include "vx/tf/transfer_function.h"
#include "vx/volume/volume.h"

namespace vx::test {

/// CPU time of this process so far, all its threads, ms (CLOCK_PROCESS_CPUTIME_ID): what a frame
/// costs whatever else the machine runs.
inline double processCpuMs() {
    timespec ts{};
    clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
    return double(ts.tv_sec) * 1e3 + double(ts.tv_nsec) * 1e-6;
}

enum class VtkMapper { FixedPoint, Gpu };

struct VtkScene {
    CameraParams camera;
    int width = 256, height = 256;
    IntegrationMode mode = IntegrationMode::Composite;
    const TransferFunction* tf = nullptr;
    double sampleDistanceMm = 1.0;  ///< VTK samples in world (mm) units
    bool shade = false;
    VtkMapper mapper = VtkMapper::Gpu;
};

/// A VTK pipeline kept between frames (for timing: the mapper's per-volume work happens once).
/// The TF is handed to VTK sampled every 1 value unit, so VTK's separate interpolation of colour
/// and opacity matches our piecewise-linear pre-multiplied colour to well below 8-bit quantisation.
class VtkVolumeRenderer {
public:
    /// `volume`: int16 with an axis-aligned IndexToPatient of positive spacing.
    explicit VtkVolumeRenderer(const Volume& volume);
    ~VtkVolumeRenderer();
    VtkVolumeRenderer(const VtkVolumeRenderer&) = delete;
    VtkVolumeRenderer& operator=(const VtkVolumeRenderer&) = delete;

    /// Renders one frame and reads it back. `renderMs`, if given, receives the wall time of the
    /// whole frame (render and read-back), as a client would see it.
    /// `renderMs`: wall time of the frame (Render and read-back); `renderCpuMs`: the process's CPU
    /// time over the same span (all threads: the ray cast's and Mesa's), which machine load does not
    /// stretch.
    RgbImage render(const VtkScene& scene, double* renderMs = nullptr, double* renderCpuMs = nullptr);

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

/// One frame with a fresh pipeline.
RgbImage renderWithVtk(const Volume& volume, const VtkScene& scene);

/// Where VTK's renderer puts world point `p` for this camera: x, y in our image convention (row 0
/// at the top, pixel centres at +0.5) and z in [0, 1] from the near to the far plane.
Vec3d vtkWorldToImage(const CameraParams& camera, int width, int height, const Vec3d& p);

}  // namespace vx::test
