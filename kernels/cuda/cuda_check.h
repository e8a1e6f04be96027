#pragma once
/// @file cuda_check.h
/// Host code calling CUDA (STYLE.md G11): every call is checked and a failure becomes a
/// vx::CudaError at the host boundary, never an abort. Launches are checked with
/// cudaPeekAtLastError(); debug builds also synchronise so a fault is reported at its launch.

#include <stdexcept>
#include <string>

#include <cuda_runtime.h>

namespace vx {

class CudaError : public std::runtime_error {
public:
    CudaError(cudaError_t code, const char* expr, const char* file, int line)
        : std::runtime_error(std::string("CUDA error ") + cudaGetErrorName(code) + " (" +
                             cudaGetErrorString(code) + ") in " + expr + " at " + file + ":" +
                             std::to_string(line)),
          mCode(code) {}
    cudaError_t code() const { return mCode; }

private:
    cudaError_t mCode;
};

}  // namespace vx

#define VX_CUDA_CHECK(expr)                                                   \
    do {                                                                      \
        const cudaError_t vxCudaStatus_ = (expr);                             \
        if (vxCudaStatus_ != cudaSuccess)                                     \
            throw ::vx::CudaError(vxCudaStatus_, #expr, __FILE__, __LINE__);  \
    } while (0)

#ifdef NDEBUG
#define VX_CUDA_CHECK_LAUNCH() VX_CUDA_CHECK(cudaPeekAtLastError())
#else
#define VX_CUDA_CHECK_LAUNCH()                  \
    do {                                        \
        VX_CUDA_CHECK(cudaPeekAtLastError());   \
        VX_CUDA_CHECK(cudaDeviceSynchronize()); \
    } while (0)
#endif
