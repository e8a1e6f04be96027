// CudaRenderer for builds without the CUDA backend: constructing one is a clear error.
#include <stdexcept>

#include "vx/kernels/cuda_renderer.h"

namespace vx {

struct CudaRenderer::Impl {};

CudaRenderer::CudaRenderer(const Volume&, int) {
    throw std::runtime_error("This build has no CUDA backend (configured with VOXCAST_WITH_CUDA=OFF).");
}
CudaRenderer::~CudaRenderer() = default;
void CudaRenderer::render(const RenderOptions&, const TransferFunction&, std::vector<float>&, GpuSampler,
                          GpuFrameTimes*, RenderStats*) {}
void CudaRenderer::renderBatch(const std::vector<RenderOptions>&, const TransferFunction&,
                               std::vector<std::vector<std::uint8_t>>&, GpuSampler, GpuFrameTimes*) {}
void CudaRenderer::submitBatch(const std::vector<RenderOptions>&, const std::vector<const TransferFunction*>&, GpuSampler) {}
void CudaRenderer::finishBatch(std::vector<std::vector<std::uint8_t>>&, GpuFrameTimes*) {}
GpuBatchImages CudaRenderer::finishBatchInPlace(GpuFrameTimes*) { return {}; }
std::uint64_t CudaRenderer::deviceBytes() const { return 0; }
void CudaRenderer::setLabels(const Volume&) {}
void CudaRenderer::clearLabels() {}
void CudaRenderer::setPoisonOutput(bool) {}
void CudaRenderer::setReadBack(GpuReadBack) {}
void CudaRenderer::setSkipScheme(GpuSkipScheme) {}
void CudaRenderer::setGradient(GpuGradient) {}
void CudaRenderer::setTileOrder(GpuTileOrder) {}
void CudaRenderer::setSampleBatching(std::optional<SampleBatching>) {}
void CudaRenderer::setBlockShape(GpuBlockShape) {}
void CudaRenderer::setRaySegments(int) {}
void CudaRenderer::setPieceRound(int) {}
void CudaRenderer::setDependentLaunch(bool) {}
void CudaRenderer::setSkipPasses(std::optional<GpuSkipPasses>) {}
void CudaRenderer::setTablePrecision(GpuTablePrecision) {}

}  // namespace vx
