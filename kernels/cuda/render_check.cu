// Proves that the shared ray caster compiles under nvcc for the device (DESIGN.md §4, STYLE.md
// G1): one kernel template over every configuration dispatch.h lists, for each volume type.
// The launcher is a minimal stand-in for the CUDA backend to come; nothing here allocates memory.

#include <cstdint>
#include <memory>
#include <variant>
#include <vector>

#include "cuda_check.h"
#include "render_check.h"
#include "vx/kernels/dispatch.h"
#include "vx/kernels/frame_params.h"
#include "vx/kernels/march.h"
#include "vx/kernels/samplers.h"
#include "vx/volume/volume_view.h"

namespace vx {

template <class T, class Config>
__global__ void renderKernel(FrameParams fp, VolumeView<T> volume, float* rgba) {
    const int i = int(blockIdx.x) * int(blockDim.x) + int(threadIdx.x);
    if (i >= fp.width * fp.height) return;
    using Real = typename Config::Real;
    using Sampler = TrilinearSampler<T, Real>;
    const Sampler sampler{volume};
    renderPixel<Sampler, typename Config::Tf, typename Config::Mode, typename Config::Shade, Real>(
        i, fp, sampler, rgba + static_cast<std::int64_t>(i) * 4);
}

template <class T>
void launchRender(const FrameParams& fp, VolumeView<T> volume, float* deviceRgba, bool float64) {
    constexpr int kBlock = 128;
    const int pixels = fp.width * fp.height;
    dispatchKernel(fp, float64, [&](auto config) {
        renderKernel<T, decltype(config)>
            <<<(pixels + kBlock - 1) / kBlock, kBlock>>>(fp, volume, deviceRgba);
    });
}

template void launchRender<std::uint8_t>(const FrameParams&, VolumeView<std::uint8_t>, float*,
                                         bool);
template void launchRender<std::int16_t>(const FrameParams&, VolumeView<std::int16_t>, float*,
                                         bool);
template void launchRender<std::uint16_t>(const FrameParams&, VolumeView<std::uint16_t>, float*,
                                          bool);
template void launchRender<float>(const FrameParams&, VolumeView<float>, float*, bool);

namespace {

/// One device allocation, freed on scope exit (no throwing from the destructor).
class DeviceBuffer {
public:
    explicit DeviceBuffer(std::size_t bytes) {
        if (bytes > 0) VX_CUDA_CHECK(cudaMalloc(&mPtr, bytes));
    }
    ~DeviceBuffer() { cudaFree(mPtr); }
    DeviceBuffer(const DeviceBuffer&) = delete;
    DeviceBuffer& operator=(const DeviceBuffer&) = delete;
    template <class T>
    T* get() const {
        return static_cast<T*>(mPtr);
    }

private:
    void* mPtr = nullptr;
};

using DeviceBuffers = std::vector<std::unique_ptr<DeviceBuffer>>;

template <class T>
T* upload(DeviceBuffers& keep, const T* host, std::size_t count) {
    if (host == nullptr || count == 0) return nullptr;
    keep.push_back(std::make_unique<DeviceBuffer>(count * sizeof(T)));
    T* dev = keep.back()->get<T>();
    VX_CUDA_CHECK(cudaMemcpy(dev, host, count * sizeof(T), cudaMemcpyHostToDevice));
    return dev;
}

}  // namespace

void renderOnDeviceForTest(const FrameParams& hostFrame, const Volume& volume, bool float64,
                           std::vector<float>& rgba, double* kernelMs) {
    DeviceBuffers keep;

    FrameParams fp = hostFrame;  // same values, device pointers
    fp.tf1d.rgba = upload(keep, hostFrame.tf1d.rgba, std::size_t(hostFrame.tf1d.n));
    fp.tf2d.rgba = upload(keep, hostFrame.tf2d.rgba,
                          std::size_t(hostFrame.tf2d.n) * std::size_t(hostFrame.tf2d.n));
    fp.jitter = upload(keep, hostFrame.jitter,
                       std::size_t(hostFrame.jitterSize) * std::size_t(hostFrame.jitterSize));
    for (int l = 0; l < hostFrame.numSkipLevels; ++l) {
        const SkipLevelView& h = hostFrame.skipLevels[l];
        const std::size_t bricks = std::size_t(h.nbx) * h.nby * h.nbz;
        fp.skipLevels[l].minMax = upload(keep, h.minMax, 2 * bricks);
        fp.skipLevels[l].occupancy = upload(keep, h.occupancy, bricks);
    }
    const std::size_t pixels = std::size_t(fp.width) * std::size_t(fp.height);
    DeviceBuffer out(pixels * 4 * sizeof(float));
    cudaEvent_t start = nullptr, stop = nullptr;
    VX_CUDA_CHECK(cudaEventCreate(&start));
    VX_CUDA_CHECK(cudaEventCreate(&stop));
    std::visit(
        [&](const auto& voxels) {
            using T = typename std::decay_t<decltype(voxels)>::value_type;
            const T* dv = upload(keep, voxels.data(), voxels.size());
            const VolumeView<T> view{dv, volume.dims[0], volume.dims[1], volume.dims[2]};
            VX_CUDA_CHECK(cudaEventRecord(start));
            launchRender<T>(fp, view, out.get<float>(), float64);
            VX_CUDA_CHECK_LAUNCH();
            VX_CUDA_CHECK(cudaEventRecord(stop));
        },
        volume.storage());
    VX_CUDA_CHECK(cudaEventSynchronize(stop));
    float ms = 0.0f;
    VX_CUDA_CHECK(cudaEventElapsedTime(&ms, start, stop));
    cudaEventDestroy(start);
    cudaEventDestroy(stop);
    if (kernelMs) *kernelMs = double(ms);
    rgba.resize(pixels * 4);
    VX_CUDA_CHECK(cudaMemcpy(rgba.data(), out.get<float>(), pixels * 4 * sizeof(float),
                             cudaMemcpyDeviceToHost));
}

}  // namespace vx
