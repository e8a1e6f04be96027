#pragma once
/// @file device_buffer.h
/// Explicit device memory (no managed memory): one allocation, freed on scope exit, growable.

#include <cstddef>
#include <utility>

#include <cuda_runtime.h>

#include "cuda_check.h"

namespace vx {

class DeviceBuffer {
public:
    DeviceBuffer() = default;
    explicit DeviceBuffer(std::size_t bytes) { resize(bytes); }
    ~DeviceBuffer() { cudaFree(mPtr); }  // no throw from a destructor
    DeviceBuffer(const DeviceBuffer&) = delete;
    DeviceBuffer& operator=(const DeviceBuffer&) = delete;
    DeviceBuffer(DeviceBuffer&& o) noexcept : mPtr(o.mPtr), mBytes(o.mBytes) {
        o.mPtr = nullptr;
        o.mBytes = 0;
    }
    DeviceBuffer& operator=(DeviceBuffer&& o) noexcept {
        std::swap(mPtr, o.mPtr);
        std::swap(mBytes, o.mBytes);
        return *this;
    }

    /// Ensures at least `bytes`; the contents are not kept when it grows.
    void resize(std::size_t bytes) {
        if (bytes <= mBytes) return;
        cudaFree(mPtr);
        mPtr = nullptr;
        mBytes = 0;
        VX_CUDA_CHECK(cudaMalloc(&mPtr, bytes));
        mBytes = bytes;
    }
    template <class T> T* get() const { return static_cast<T*>(mPtr); }
    std::size_t bytes() const { return mBytes; }

    /// Copies `count` elements from host memory (synchronously).
    template <class T> T* upload(const T* host, std::size_t count) {
        resize(count * sizeof(T));
        if (count > 0) VX_CUDA_CHECK(cudaMemcpy(mPtr, host, count * sizeof(T), cudaMemcpyHostToDevice));
        return get<T>();
    }

private:
    void* mPtr = nullptr;
    std::size_t mBytes = 0;
};

}  // namespace vx
