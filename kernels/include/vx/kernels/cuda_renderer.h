#pragma once
/// @file cuda_renderer.h
/// The CUDA backend (DESIGN.md §4, TR §3–§5.5): the shared renderPixel run one thread per pixel on
/// one GPU, the volume resident in device memory (a linear copy for the exact software sampler, a
/// 3D texture for the hardware trilinear sampler). Host-only API; builds without nvcc, and in a
/// build without CUDA its constructor throws.
///
/// Host-side frame preparation (tables, pyramid classification) is the CPU backend's, so both
/// backends render from identical FrameParams; only the arithmetic and, with the hardware sampler,
/// the interpolation differ.

#include <cstdint>
#include <memory>
#include <vector>

#include "vx/kernels/cpu_renderer.h"

namespace vx {

/// Software: the shared exact trilinear sampler (parity with the CPU within float rounding).
/// Hardware: the texture unit's trilinear filter (8-bit fractional weights; faster; its error is
/// measured by the parity test and the benchmark, never hidden).
enum class GpuSampler { Software, Hardware };

/// One frame of a batch; every frame of a batch must share the kernel configuration (mode,
/// pre-integration, shading, precision) and the transfer function.
struct GpuFrameTimes {
    double kernelMs = 0.0;  ///< CUDA events around the render launch(es)
    double totalMs = 0.0;   ///< request to image in host memory: preparation, uploads, launch, read-back
};

class CudaRenderer {
public:
    /// Uploads `volume` to GPU `device`. The volume must outlive the renderer. Throws
    /// vx::CudaError (or std::runtime_error without CUDA) on failure.
    explicit CudaRenderer(const Volume& volume, int device = 0);
    ~CudaRenderer();
    CudaRenderer(const CudaRenderer&) = delete;
    CudaRenderer& operator=(const CudaRenderer&) = delete;

    /// One frame as pre-multiplied float RGBA (W·H·4, row 0 at the top), as CpuRenderer::render.
    void render(const RenderOptions& options, const TransferFunction& tf, std::vector<float>& rgba,
                GpuSampler sampler = GpuSampler::Software, GpuFrameTimes* times = nullptr,
                RenderStats* stats = nullptr);

    /// Several frames in one launch (a single 512² frame does not fill a large GPU). Output is
    /// RGBA8 pre-multiplied (what the server encodes), one vector per frame.
    void renderBatch(const std::vector<RenderOptions>& frames, const TransferFunction& tf,
                     std::vector<std::vector<std::uint8_t>>& rgba8, GpuSampler sampler,
                     GpuFrameTimes* times = nullptr);

    /// Fills the device output with all-ones bytes (NaN floats, 255 bytes) before each launch, so a
    /// pixel the kernel failed to write shows (tests; costs a memset per frame).
    void setPoisonOutput(bool on);

    /// Device memory this renderer holds, bytes.
    std::uint64_t deviceBytes() const;

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

}  // namespace vx
