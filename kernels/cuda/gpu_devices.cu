// listGpuDevices() through the CUDA runtime.
#include "cuda_check.h"
#include "vx/kernels/gpu_devices.h"

namespace vx {

GpuInventory listGpuDevices() {
    GpuInventory inv;
    int count = 0;
    const cudaError_t status = cudaGetDeviceCount(&count);
    if (status != cudaSuccess) {
        // cudaErrorNoDevice / cudaErrorInsufficientDriver on machines without a usable GPU.
        inv.note = std::string("no usable CUDA device: ") + cudaGetErrorString(status);
        cudaGetLastError();  // clear the sticky-free error so later calls start clean
        return inv;
    }
    for (int i = 0; i < count; ++i) {
        cudaDeviceProp prop{};
        if (cudaGetDeviceProperties(&prop, i) != cudaSuccess) continue;
        GpuDevice d;
        d.index = i;
        d.name = prop.name;
        d.computeMajor = prop.major;
        d.computeMinor = prop.minor;
        d.totalBytes = prop.totalGlobalMem;
        d.multiprocessors = prop.multiProcessorCount;
        size_t freeB = 0, totalB = 0;
        if (cudaSetDevice(i) == cudaSuccess && cudaMemGetInfo(&freeB, &totalB) == cudaSuccess) d.freeBytes = freeB;
        inv.devices.push_back(d);
    }
    if (inv.devices.empty()) inv.note = "no CUDA device";
    return inv;
}

}  // namespace vx
