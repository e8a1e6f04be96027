#pragma once
// Host entry points of the nvcc check of the shared ray caster (render_check.cu). Host only.

#include <vector>

#include "vx/kernels/frame_params.h"
#include "vx/volume/volume.h"

namespace vx {

/// Test hook for GPU parity: renders `hostFrame` (host pointers, as CpuRenderer::prepareFrame
/// returns them) on the current CUDA device with the shared renderPixel, one thread per pixel,
/// after copying the volume and every table the frame points to. Throws vx::CudaError.
/// `kernelMs`, when given, receives the kernel time measured with CUDA events.
void renderOnDeviceForTest(const FrameParams& hostFrame, const Volume& volume, bool float64,
                           std::vector<float>& rgba, double* kernelMs = nullptr);

}  // namespace vx
