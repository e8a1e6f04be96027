// Gradient volume and TF table textures (device_textures.h).

#include <cuda_fp16.h>

#include <algorithm>
#include <cmath>

#include "cuda_check.h"
#include "device_textures.h"

namespace vx {
namespace {

template <class T>
__global__ void gradientKernel(const T* __restrict__ v, int nx, int ny, int nz, float invScale,
                               cudaSurfaceObject_t out) {
    const int x = int(blockIdx.x * blockDim.x + threadIdx.x);
    const int y = int(blockIdx.y * blockDim.y + threadIdx.y);
    const int z = int(blockIdx.z * blockDim.z + threadIdx.z);
    if (x >= nx || y >= ny || z >= nz) return;
    auto at = [&](int i, int j, int k) {
        return float(v[(std::int64_t(k) * ny + j) * nx + i]);
    };
    // Differences in float of integer values: exact for every integer type (|v| < 2^24).
    const float gx = 0.5f * (at(min(x + 1, nx - 1), y, z) - at(max(x - 1, 0), y, z));
    const float gy = 0.5f * (at(x, min(y + 1, ny - 1), z) - at(x, max(y - 1, 0), z));
    const float gz = 0.5f * (at(x, y, min(z + 1, nz - 1)) - at(x, y, max(z - 1, 0)));
    const ushort4 h = make_ushort4(__half_as_ushort(__float2half_rn(gx * invScale)),
                                   __half_as_ushort(__float2half_rn(gy * invScale)),
                                   __half_as_ushort(__float2half_rn(gz * invScale)), 0);
    surf3Dwrite(h, out, x * int(sizeof(ushort4)), y, z);
}

/// The table's entries as half floats (round to nearest), for a half-float TableTexture.
__global__ void toHalf4(const float4* __restrict__ in, ushort4* __restrict__ out, std::size_t count) {
    const std::size_t i = std::size_t(blockIdx.x) * blockDim.x + threadIdx.x;
    if (i >= count) return;
    const float4 e = in[i];
    out[i] = make_ushort4(__half_as_ushort(__float2half_rn(e.x)), __half_as_ushort(__float2half_rn(e.y)),
                          __half_as_ushort(__float2half_rn(e.z)), __half_as_ushort(__float2half_rn(e.w)));
}

cudaTextureObject_t linearTexture(cudaArray_t array, int dims) {
    cudaResourceDesc res{};
    res.resType = cudaResourceTypeArray;
    res.res.array.array = array;
    cudaTextureDesc td{};
    for (int a = 0; a < dims; ++a) td.addressMode[a] = cudaAddressModeClamp;
    td.filterMode = cudaFilterModeLinear;
    td.readMode = cudaReadModeElementType;
    td.normalizedCoords = 0;
    cudaTextureObject_t t = 0;
    VX_CUDA_CHECK(cudaCreateTextureObject(&t, &res, &td, nullptr));
    return t;
}

}  // namespace

GradientVolume::~GradientVolume() {
    if (mTex) cudaDestroyTextureObject(mTex);
    if (mArray) cudaFreeArray(mArray);
}

void GradientVolume::build(const void* voxels, ScalarType type, std::array<int, 3> dims,
                           std::array<double, 2> valueRange) {
    if (mTex) return;
    // Half floats hold magnitudes up to 65504; the largest difference is half the value range.
    const double maxDiff = 0.5 * (valueRange[1] - valueRange[0]);
    mScale = maxDiff > 32768.0 ? float(maxDiff / 32768.0) : 1.0f;
    const cudaChannelFormatDesc ch = cudaCreateChannelDescHalf4();
    const cudaExtent extent = make_cudaExtent(std::size_t(dims[0]), std::size_t(dims[1]), std::size_t(dims[2]));
    VX_CUDA_CHECK(cudaMalloc3DArray(&mArray, &ch, extent, cudaArraySurfaceLoadStore));
    mBytes = std::uint64_t(dims[0]) * std::uint64_t(dims[1]) * std::uint64_t(dims[2]) * 8u;
    cudaResourceDesc res{};
    res.resType = cudaResourceTypeArray;
    res.res.array.array = mArray;
    cudaSurfaceObject_t surf = 0;
    VX_CUDA_CHECK(cudaCreateSurfaceObject(&surf, &res));
    const dim3 block(8, 8, 4);
    const dim3 grid(unsigned((dims[0] + 7) / 8), unsigned((dims[1] + 7) / 8), unsigned((dims[2] + 3) / 4));
    const float inv = 1.0f / mScale;
    switch (type) {
        case ScalarType::UInt8:
            gradientKernel<<<grid, block>>>(static_cast<const std::uint8_t*>(voxels), dims[0], dims[1], dims[2], inv, surf);
            break;
        case ScalarType::Int16:
            gradientKernel<<<grid, block>>>(static_cast<const std::int16_t*>(voxels), dims[0], dims[1], dims[2], inv, surf);
            break;
        case ScalarType::UInt16:
            gradientKernel<<<grid, block>>>(static_cast<const std::uint16_t*>(voxels), dims[0], dims[1], dims[2], inv, surf);
            break;
        case ScalarType::Float32:
            gradientKernel<<<grid, block>>>(static_cast<const float*>(voxels), dims[0], dims[1], dims[2], inv, surf);
            break;
    }
    const cudaError_t launched = cudaGetLastError();
    const cudaError_t done = cudaDeviceSynchronize();
    cudaDestroySurfaceObject(surf);
    VX_CUDA_CHECK(launched);
    VX_CUDA_CHECK(done);
    mTex = linearTexture(mArray, 3);
}

TableTexture::~TableTexture() { release(); }

void TableTexture::release() {
    if (mTex) cudaDestroyTextureObject(mTex);
    if (mArray) cudaFreeArray(mArray);
    if (mStaging) cudaFree(mStaging);
    mTex = 0;
    mArray = nullptr;
    mStaging = nullptr;
    mN = mRows = 0;
    mHalf = false;
}

void TableTexture::update(const Vec4f* table, int n, int rows, bool half) {
    static_assert(sizeof(Vec4f) == sizeof(float4));
    const std::size_t count = std::size_t(n) * std::size_t(rows);
    if (n != mN || rows != mRows || half != mHalf) {
        release();
        const cudaChannelFormatDesc ch = half ? cudaCreateChannelDescHalf4() : cudaCreateChannelDesc<float4>();
        VX_CUDA_CHECK(cudaMallocArray(&mArray, &ch, std::size_t(n), rows > 1 ? std::size_t(rows) : 0));
        if (half) VX_CUDA_CHECK(cudaMalloc(&mStaging, count * sizeof(ushort4)));
        mN = n;
        mRows = rows;
        mHalf = half;
        mTex = linearTexture(mArray, rows > 1 ? 2 : 1);
    }
    const void* from = table;
    std::size_t rowBytes = std::size_t(n) * sizeof(float4);
    if (half) {  // on the legacy stream, as the copy below: converted before it is copied
        toHalf4<<<unsigned((count + 255) / 256), 256>>>(reinterpret_cast<const float4*>(table),
                                                        static_cast<ushort4*>(mStaging), count);
        VX_CUDA_CHECK(cudaGetLastError());
        from = mStaging;
        rowBytes = std::size_t(n) * sizeof(ushort4);
    }
    VX_CUDA_CHECK(cudaMemcpy2DToArray(mArray, 0, 0, from, rowBytes, rowBytes, std::size_t(rows),
                                      cudaMemcpyDeviceToDevice));
}

}  // namespace vx
