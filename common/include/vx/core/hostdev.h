#pragma once
/// @file hostdev.h
/// The one host/device macro (STYLE.md G1). Every function in the shared headers of common/ and
/// kernels/include/ is `VX_HOSTDEV inline`, so the same source compiles for the CPU backend (plain
/// C++) and the CUDA backend (nvcc). These headers never call the CUDA runtime.

#if defined(__CUDACC__)
#define VX_HOSTDEV __host__ __device__
#define VX_DEVICE __device__
#else
#define VX_HOSTDEV
#define VX_DEVICE
#endif

#if defined(__CUDA_ARCH__)
#define VX_IS_DEVICE_CODE 1
#else
#define VX_IS_DEVICE_CODE 0
#endif

/// Device code may only assert (STYLE.md G11); host code throws at the boundaries instead.
#if VX_IS_DEVICE_CODE
#include <cassert>
#define VX_DCHECK(cond) assert(cond)
#else
#include <cassert>
#define VX_DCHECK(cond) assert(cond)
#endif
