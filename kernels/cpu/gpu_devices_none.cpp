// listGpuDevices() for builds without the CUDA backend.
#include "vx/kernels/gpu_devices.h"

namespace vx {

GpuInventory listGpuDevices() { return {{}, "built without CUDA (VOXCAST_WITH_CUDA=OFF)"}; }

}  // namespace vx
