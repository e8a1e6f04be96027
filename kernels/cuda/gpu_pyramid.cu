// The device build of the min/max pyramid (gpu_pyramid.h), mirroring SkipPyramid's host build
// (kernels/cpu/skip_pyramid.cpp) brick for brick: one block per brick reduces its aproned box.
// Only comparisons, no arithmetic on the values: the result is exact whatever the order.

#include "gpu_pyramid.h"

#include <algorithm>
#include <cfloat>
#include <stdexcept>
#include <string>

#include "cuda_check.h"

namespace vx {
namespace {

constexpr int kThreads = 256;      // per block; a multiple of 32
constexpr int kMaxBlocks = 1 << 20;  // bricks beyond this loop (grid-stride)

int bricksAlong(int n, int b) { return std::max(1, (n - 1 + b - 1) / b); }  // as SkipPyramid

/// Min and max over the block (every thread calls it); the result is valid in thread 0.
__device__ void blockMinMax(float& mn, float& mx) {
    __shared__ float sMin[kThreads / 32], sMax[kThreads / 32];
    for (int o = 16; o > 0; o >>= 1) {
        mn = fminf(mn, __shfl_down_sync(0xffffffffu, mn, o));
        mx = fmaxf(mx, __shfl_down_sync(0xffffffffu, mx, o));
    }
    const int t = int(threadIdx.y * blockDim.x + threadIdx.x);
    const int lane = t & 31, warp = t >> 5;
    if (lane == 0) {
        sMin[warp] = mn;
        sMax[warp] = mx;
    }
    __syncthreads();
    if (warp == 0) {
        const int warps = int(blockDim.x * blockDim.y) / 32;
        mn = lane < warps ? sMin[lane] : mn;
        mx = lane < warps ? sMax[lane] : mx;
        for (int o = 16; o > 0; o >>= 1) {
            mn = fminf(mn, __shfl_down_sync(0xffffffffu, mn, o));
            mx = fmaxf(mx, __shfl_down_sync(0xffffffffu, mx, o));
        }
    }
    __syncthreads();  // sMin/sMax are reused by the block's next brick
}

/// A level from the voxels: brick k covers [k·B, (k+1)·B] per axis, its apron one voxel more on
/// each side, clipped to the volume (SkipPyramid's buildFromVoxels). Integer voxels convert to
/// float exactly, so the min of the floats is the float of the min.
template <class T>
__global__ void __launch_bounds__(kThreads) minMaxFromVoxels(const T* __restrict__ v, int nx, int ny, int nz, int b,
                                                             int nbx, int nby, long long total, float* __restrict__ out) {
    for (long long brick = blockIdx.x; brick < total; brick += gridDim.x) {
        const int bx = int(brick % nbx);
        const int by = int((brick / nbx) % nby);
        const int bz = int(brick / (static_cast<long long>(nbx) * nby));
        const int x0 = max(0, bx * b - 1), x1 = min(nx - 1, (bx + 1) * b + 1);
        const int y0 = max(0, by * b - 1), y1 = min(ny - 1, (by + 1) * b + 1);
        const int z0 = max(0, bz * b - 1), z1 = min(nz - 1, (bz + 1) * b + 1);
        const int h = y1 - y0 + 1;
        const int rows = h * (z1 - z0 + 1);
        float mn = INFINITY, mx = -INFINITY;
        for (int r = int(threadIdx.y); r < rows; r += int(blockDim.y)) {
            const int y = y0 + r % h, z = z0 + r / h;
            const T* row = v + (static_cast<long long>(z) * ny + y) * static_cast<long long>(nx);
            for (int x = x0 + int(threadIdx.x); x <= x1; x += int(blockDim.x)) {
                const float f = static_cast<float>(row[x]);
                mn = fminf(mn, f);
                mx = fmaxf(mx, f);
            }
        }
        blockMinMax(mn, mx);
        if (threadIdx.x == 0 && threadIdx.y == 0) {
            out[2 * brick] = mn;
            out[2 * brick + 1] = mx;
        }
    }
}

/// A level of k·B from the level of B (SkipPyramid's buildFromFiner): the union of the k³ fine
/// bricks' aproned ranges is the coarse brick's own. Starts from ±FLT_MAX as the host does.
__global__ void __launch_bounds__(kThreads) minMaxFromFiner(const float* __restrict__ fine, int fnx, int fny, int fnz,
                                                            int k, int nbx, int nby, long long total,
                                                            float* __restrict__ out) {
    for (long long brick = blockIdx.x; brick < total; brick += gridDim.x) {
        const int bx = int(brick % nbx);
        const int by = int((brick / nbx) % nby);
        const int bz = int(brick / (static_cast<long long>(nbx) * nby));
        const int x0 = bx * k, x1 = min((bx + 1) * k, fnx) - 1;
        const int y0 = by * k, y1 = min((by + 1) * k, fny) - 1;
        const int z0 = bz * k, z1 = min((bz + 1) * k, fnz) - 1;
        const int h = y1 - y0 + 1;
        const int rows = h * (z1 - z0 + 1);
        float mn = FLT_MAX, mx = -FLT_MAX;
        for (int r = int(threadIdx.y); r < rows; r += int(blockDim.y)) {
            const int y = y0 + r % h, z = z0 + r / h;
            const long long rowStart = (static_cast<long long>(z) * fny + y) * static_cast<long long>(fnx);
            for (int x = x0 + int(threadIdx.x); x <= x1; x += int(blockDim.x)) {
                mn = fminf(mn, fine[2 * (rowStart + x)]);
                mx = fmaxf(mx, fine[2 * (rowStart + x) + 1]);
            }
        }
        blockMinMax(mn, mx);
        if (threadIdx.x == 0 && threadIdx.y == 0) {
            out[2 * brick] = mn;
            out[2 * brick + 1] = mx;
        }
    }
}

/// Threads along x matched to the box width (B + 2 voxels, or k fine bricks), the rest along rows.
dim3 blockFor(int width) {
    const unsigned tx = width <= 4 ? 4u : width <= 8 ? 8u : width <= 16 ? 16u : 32u;
    return dim3(tx, unsigned(kThreads) / tx, 1);
}

unsigned gridFor(long long total) { return unsigned(std::min<long long>(total, kMaxBlocks)); }

}  // namespace

void GpuPyramid::build(const void* voxels, ScalarType type, std::array<int, 3> dims, const std::vector<int>& brickSizes,
                       cudaStream_t stream) {
    if (brickSizes.empty() || int(brickSizes.size()) > kMaxSkipLevels) {
        throw std::invalid_argument("The skip pyramid needs between 1 and " + std::to_string(kMaxSkipLevels) +
                                    " brick sizes.");
    }
    for (std::size_t i = 0; i < brickSizes.size(); ++i) {
        if (brickSizes[i] < 2 || brickSizes[i] > 1024 || (i > 0 && brickSizes[i] <= brickSizes[i - 1])) {
            throw std::invalid_argument("Brick sizes must lie in [2, 1024] and increase from fine to coarse.");
        }
    }
    if (dims[0] <= 0 || dims[1] <= 0 || dims[2] <= 0 || voxels == nullptr)
        throw std::invalid_argument("The volume is empty.");
    mLevels.clear();
    mSizes.clear();
    ++mGeneration;  // whatever happens next, an earlier classification is gone
    std::vector<Level> levels(brickSizes.size());
    for (std::size_t i = 0; i < brickSizes.size(); ++i) {
        Level& lv = levels[i];
        lv.brickSize = brickSizes[i];
        for (int a = 0; a < 3; ++a) lv.bricks[std::size_t(a)] = bricksAlong(dims[std::size_t(a)], lv.brickSize);
        const std::size_t n = lv.count();
        lv.minMax.resize(2 * n * sizeof(float));
        const long long total = static_cast<long long>(n);
        if (i > 0 && brickSizes[i] % brickSizes[i - 1] == 0) {
            const Level& fine = levels[i - 1];
            const int k = brickSizes[i] / brickSizes[i - 1];
            minMaxFromFiner<<<gridFor(total), blockFor(k), 0, stream>>>(
                fine.minMax.get<float>(), fine.bricks[0], fine.bricks[1], fine.bricks[2], k, lv.bricks[0],
                lv.bricks[1], total, lv.minMax.get<float>());
            VX_CUDA_CHECK_LAUNCH();
        } else {
            const dim3 block = blockFor(lv.brickSize + 2);
            auto run = [&](const auto* v) {
                minMaxFromVoxels<<<gridFor(total), block, 0, stream>>>(v, dims[0], dims[1], dims[2], lv.brickSize,
                                                                       lv.bricks[0], lv.bricks[1], total,
                                                                       lv.minMax.get<float>());
            };
            switch (type) {
                case ScalarType::UInt8: run(static_cast<const std::uint8_t*>(voxels)); break;
                case ScalarType::Int16: run(static_cast<const std::int16_t*>(voxels)); break;
                case ScalarType::UInt16: run(static_cast<const std::uint16_t*>(voxels)); break;
                case ScalarType::Float32: run(static_cast<const float*>(voxels)); break;
            }
            VX_CUDA_CHECK_LAUNCH();
        }
    }
    VX_CUDA_CHECK(cudaStreamSynchronize(stream));
    mLevels = std::move(levels);
    mSizes = brickSizes;
}

SkipLevelView GpuPyramid::view(int i) const {
    const Level& lv = mLevels[std::size_t(i)];
    SkipLevelView v;
    v.minMax = lv.minMax.get<float>();
    v.occupancy = nullptr;
    v.minOpacity = nullptr;
    v.nbx = lv.bricks[0];
    v.nby = lv.bricks[1];
    v.nbz = lv.bricks[2];
    v.brickSize = lv.brickSize;
    return v;
}

std::uint64_t GpuPyramid::bytes() const {
    std::uint64_t b = 0;
    for (const Level& lv : mLevels) b += lv.minMax.bytes();
    return b;
}

}  // namespace vx
