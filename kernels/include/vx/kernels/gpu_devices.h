#pragma once
/// @file gpu_devices.h
/// The GPUs this process can render on. Host-only API; the CUDA build implements it with the CUDA
/// runtime, a build without CUDA reports none (and says why).

#include <cstdint>
#include <string>
#include <vector>

namespace vx {

struct GpuDevice {
    int index = 0;
    std::string name;
    int computeMajor = 0, computeMinor = 0;
    std::uint64_t totalBytes = 0, freeBytes = 0;
    int multiprocessors = 0;
};

struct GpuInventory {
    std::vector<GpuDevice> devices;
    /// Why `devices` is empty: "built without CUDA", "no CUDA driver", "no CUDA device", …
    std::string note;
};

/// Lists the usable GPUs. Never throws: a missing driver or device is an answer, not an error.
GpuInventory listGpuDevices();

}  // namespace vx
