// The CUDA backend: CudaRenderer (cuda_renderer.h). One thread per pixel runs the shared
// renderPixel; blockIdx.z selects the frame of a batch.

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <variant>

#include "cuda_check.h"
#include "device_buffer.h"
#include "device_textures.h"
#include "gpu_pyramid.h"
#include "gpu_tables.h"
#include "tex_sampler.cuh"
#include "vx/kernels/breadth_first.h"
#include "vx/kernels/cuda_renderer.h"
#include "vx/kernels/dispatch.h"
#include "vx/kernels/march.h"
#include "vx/kernels/samplers.h"

namespace vx {
namespace {

// 8 × 8 pixel tiles: neighbouring rays of a warp walk neighbouring voxels and bricks (coherent
// texture and pyramid fetches), and a 512² frame still gives 4096 blocks.
constexpr int kTileX = 8, kTileY = 8;

// Resident threads per SM the ray kernels are compiled for (__launch_bounds__): 1024, so at most
// 64 registers a thread. Left to itself nvcc gave the fused kernel 95 and the integration pass
// 74, which held an SM to 640 and 768 threads; these kernels wait on dependent fetches (Nsight
// Compute: 6–11 warps stalled on the long scoreboard per issue), and resident warps hide that.
constexpr int kRayThreadsPerSm = 1024;
constexpr int kTileThreads = kTileX * kTileY;

/// Which tiles the blocks render: the blocks of tile t are blocksPerTile consecutive ones, each
/// `rows` (= kTileY / blocksPerTile) of its rows, and block b of a frame takes part b mod
/// blocksPerTile of tile order[b / blocksPerTile] (null: tile b / blocksPerTile), tiles numbered
/// row by row, `tilesX` to a row. The grid is one-dimensional over tiles; blocks start roughly in
/// index order, so the order decides which rays start first.
struct TileMap {
    const int* order = nullptr;
    int orderStride = 0;  ///< entries of `order` a frame: 0, one order for every frame of the launch
    int tilesX = 1;
    int blocksPerTile = 1;
    /// The pixel of this thread; with kSegments pieces per ray (a block of kTileX · kSegments ×
    /// rows threads), `segment` is the piece, and a ray's pieces are neighbouring lanes of a warp.
    template <int kSegments = 1>
    __device__ void pixel(int& x, int& y, int& segment) const {
        const int part = int(blockIdx.x) % blocksPerTile;
        const int tile = this->tile();
        x = (tile % tilesX) * kTileX + int(threadIdx.x) / kSegments;
        y = (tile / tilesX) * kTileY + part * (kTileY / blocksPerTile) + int(threadIdx.y);
        segment = int(threadIdx.x) % kSegments;
    }
    __device__ void pixel(int& x, int& y) const {
        int segment;
        pixel<1>(x, y, segment);
    }
    /// The tile this block renders, numbered row by row.
    __device__ int tile() const {
        const int b = int(blockIdx.x) / blocksPerTile;
        return order != nullptr ? order[int(blockIdx.z) * orderStride + b] : b;
    }
};

/// Joins the pieces of each ray held by kSegments neighbouring lanes, front to back (lane
/// `segment` 0 ends with the whole ray). Every lane of the warp must call it.
template <int kSegments, class Real>
__device__ inline Vec4<Real> composeSegments(Vec4<Real> c, int segment) {
    for (int s = 1; s < kSegments; s <<= 1) {
        Vec4<Real> back;
        back.x = __shfl_down_sync(0xffffffffu, c.x, unsigned(s));
        back.y = __shfl_down_sync(0xffffffffu, c.y, unsigned(s));
        back.z = __shfl_down_sync(0xffffffffu, c.z, unsigned(s));
        back.w = __shfl_down_sync(0xffffffffu, c.w, unsigned(s));
        if (segment % (2 * s) == 0) c = composeOver(c, back);
    }
    return c;
}

/// Writes one pixel of frame-major output, RGBA8 (quantised as the server encodes) or float.
template <bool kRgba8>
__device__ inline void writePixel(void* out, std::int64_t pixel, const float* rgba) {
    if constexpr (kRgba8) {
        uchar4 q;
        q.x = static_cast<unsigned char>(__float2int_rn(__saturatef(rgba[0]) * 255.0f));
        q.y = static_cast<unsigned char>(__float2int_rn(__saturatef(rgba[1]) * 255.0f));
        q.z = static_cast<unsigned char>(__float2int_rn(__saturatef(rgba[2]) * 255.0f));
        q.w = static_cast<unsigned char>(__float2int_rn(__saturatef(rgba[3]) * 255.0f));
        static_cast<uchar4*>(out)[pixel] = q;
    } else {
        static_cast<float4*>(out)[pixel] = make_float4(rgba[0], rgba[1], rgba[2], rgba[3]);
    }
}

/// Programmatic dependent launch (sm_90, PTX griddepcontrol; CudaRenderer::setDependentLaunch):
/// a kernel launched with cudaLaunchAttributeProgrammaticStreamSerialization may start while the
/// kernel before it on the stream is still running, once every block of that kernel has called
/// allowNextKernel() (or ended); waitForPreviousKernel() holds it until that kernel has finished
/// and its writes are visible. Both do nothing in a launch without the attribute.
__device__ __forceinline__ void allowNextKernel() {
#if defined(__CUDA_ARCH__) && __CUDA_ARCH__ >= 900
    asm volatile("griddepcontrol.launch_dependents;" ::: "memory");
#endif
}
__device__ __forceinline__ void waitForPreviousKernel() {
#if defined(__CUDA_ARCH__) && __CUDA_ARCH__ >= 900
    asm volatile("griddepcontrol.wait;" ::: "memory");
#endif
}

/// Adds a block's sample counts to counters[0..1], one atomic per warp (every thread calls it).
__device__ inline void addCounts(const PixelStats& ps, unsigned long long* counters) {
    if (counters == nullptr) return;
    unsigned long long taken = ps.taken, skipped = ps.skipped;
    for (int o = 16; o > 0; o >>= 1) {
        taken += __shfl_down_sync(0xffffffffu, taken, o);
        skipped += __shfl_down_sync(0xffffffffu, skipped, o);
    }
    if ((threadIdx.y * blockDim.x + threadIdx.x) % 32 == 0) {
        atomicAdd(&counters[0], taken);
        atomicAdd(&counters[1], skipped);
    }
}

/// The ray of a thread in the kernels that take one ray a thread: its frame's parameters (frame
/// blockIdx.z of the launch), its pixel, and that pixel's index in the launch's frame-major buffers.
struct PassRay {
    const FrameParams* fp;
    int x, y;
    std::int64_t pixel;
};

/// Fills `r` for this thread; false where its pixel lies past the image's edge (a partial tile).
__device__ inline bool passRay(const FrameParams* __restrict__ frames, const TileMap& tiles, PassRay& r) {
    const int frame = int(blockIdx.z);
    r.fp = &frames[frame];
    tiles.pixel(r.x, r.y);
    r.pixel = std::int64_t(frame) * r.fp->width * r.fp->height + r.y * r.fp->width + r.x;
    return r.x < r.fp->width && r.y < r.fp->height;
}

template <class Sampler, class Config, bool kRgba8>
__global__ void __launch_bounds__(kTileThreads, kRayThreadsPerSm / kTileThreads)
    renderFramesKernel(const FrameParams* __restrict__ frames, Sampler sampler, TileMap tiles,
                       void* out, unsigned long long* counters) {
    PassRay r;
    PixelStats ps;
    if (passRay(frames, tiles, r)) {
        float rgba[4];
        ps = renderPixel<Sampler, typename Config::Tf, typename Config::Mode, typename Config::Shade,
                         typename Config::Real>(r.y * r.fp->width + r.x, *r.fp, sampler, rgba);
        writePixel<kRgba8>(out, r.pixel, rgba);
    }
    addCounts(ps, counters);
}

/// Breadth-first skipping (breadth_first.h): pass `level` over every ray of every frame; the TR's
/// last pass also writes each ray's tightened interval as its one run (`runs`, else null) and its
/// set-up (`starts`, RayStart) for the integration kernel.
template <class Real>
__global__ void __launch_bounds__(kTileThreads, kRayThreadsPerSm / kTileThreads)
    tightenKernel(const FrameParams* __restrict__ frames, int level, TileMap tiles,
                  RayInterval<Real>* intervals, SampleRuns* runs, RayStart<Real>* starts) {
    // Every block lets the next pass launch at once; the previous pass's intervals are read
    // (and this pixel's overwritten) only after it has finished.
    allowNextKernel();
    PassRay r;
    if (!passRay(frames, tiles, r)) return;
    waitForPreviousKernel();
    RayInterval<Real> iv = intervals[r.pixel];
    tightenPass(r.x, r.y, *r.fp, level, iv, runs != nullptr ? &runs[r.pixel] : nullptr,
                starts != nullptr ? &starts[r.pixel] : nullptr);
    intervals[r.pixel] = iv;
}

/// GpuTileOrder::PackedRays: the skip kernel lists each tile's rays in the tile's kTileThreads
/// slots, those with samples to integrate from the front and the others from the back, and counts
/// them and the tile's samples; packTilesByCostKernel orders each frame's tiles by their samples,
/// the costliest first, and numbers the rays with samples in that order; the integration kernel's
/// block b takes rays b · its rays … of that numbering, and writes the pixels of its own tile's
/// rays without samples (null `slots`: not packed).
struct PackedRays {
    int* slots = nullptr;  ///< tile t of frame f: its rays (pixel y · width + x) from slots[(f · tileCount + t) · 64]
    /// Per tile of each frame: its rays with samples (bits 0–15), without (16–31), and its samples
    /// (32–63); zero before the skip kernel (packTilesByCostKernel zeroes them after reading).
    unsigned long long* tileCounts = nullptr;
    int tileCount = 0;  ///< tiles a frame
    // Written by packTilesByCostKernel, for the integration kernel:
    int* order = nullptr;             ///< each frame's tiles by decreasing samples
    unsigned* offsets = nullptr;      ///< each frame's tileCount + 1: the rays with samples before position i of order
    int* blockFirst = nullptr;        ///< each frame's blocksPerFrame: the position of order of block b's first ray
    int blocksPerFrame = 0;
    unsigned* emptyCounts = nullptr;  ///< per tile of each frame: its rays without samples
};

/// In the skip kernel under PackedRays: lists the ray in its tile's slots, at the front if it has
/// samples to take, else at the back, and adds it to its tile's counts (one atomic a warp; a warp
/// lies within a tile).
__device__ inline void packRay(const PassRay& r, int tile, const PackedRays& packed, bool hasRuns, unsigned samples) {
    const unsigned lanes = __activemask();
    const unsigned listed = __ballot_sync(lanes, hasRuns), empty = lanes & ~listed;
    const unsigned warpSamples = __reduce_add_sync(lanes, samples);
    const unsigned lane = (threadIdx.y * blockDim.x + threadIdx.x) % 32u;
    const int leader = __ffs(int(lanes)) - 1;
    const std::int64_t t = std::int64_t(blockIdx.z) * packed.tileCount + tile;
    unsigned long long before = 0;
    if (int(lane) == leader)
        before = atomicAdd(&packed.tileCounts[t], (static_cast<unsigned long long>(warpSamples) << 32) |
                                                      (static_cast<unsigned long long>(__popc(empty)) << 16) |
                                                      unsigned(__popc(listed)));
    before = __shfl_sync(lanes, before, leader);
    const unsigned ahead = (1u << lane) - 1u;  // the lanes before this one
    const int slot = hasRuns ? int(before & 0xffffu) + __popc(listed & ahead)
                             : kTileThreads - 1 - (int((before >> 16) & 0xffffu) + __popc(empty & ahead));
    packed.slots[t * kTileThreads + slot] = r.y * r.fp->width + r.x;
}

/// Every skip pass of the breadth-first or runs scheme in one launch (breadth_first.h,
/// skipPasses; GpuSkipPasses::OneKernel): each thread sets up its ray once and takes it through
/// every level, its interval in registers, writing its runs and its set-up (`starts`, RayStart)
/// for the integration kernel; with `tileCost` (GpuTileOrder::CostFirst, zeroed before), adding
/// its samples to its tile's (tiles row by row, tileCount a frame); with `packed`
/// (GpuTileOrder::PackedRays), listing it.
template <class Real>
__global__ void __launch_bounds__(kTileThreads, kRayThreadsPerSm / kTileThreads)
    skipPassesKernel(const FrameParams* __restrict__ frames, TileMap tiles, bool keepGaps, SampleRuns* runs,
                     RayStart<Real>* starts, unsigned* tileCost, int tileCount, PackedRays packed) {
    allowNextKernel();  // the integration kernel waits for these runs (waitForPreviousKernel)
    PassRay r;
    if (!passRay(frames, tiles, r)) return;
    // A frame's first kernel: launched in stream order, after the last frame's integration.
    SampleRuns& mine = runs[r.pixel];
    RayStart<Real>& start = starts[r.pixel];
    skipPasses<Real>(r.x, r.y, *r.fp, keepGaps, &mine, &start);
    if (tileCost == nullptr && packed.slots == nullptr) return;
    unsigned samples = 0;
    for (int k = 0; k < mine.count; ++k) samples += unsigned(mine.end[k] - mine.begin[k]);
    if (packed.slots != nullptr) {
        const bool hasRuns = mine.count > 0 && start.count > 0;
        packRay(r, tiles.tile(), packed, hasRuns, hasRuns ? samples : 0u);
        return;
    }
    // The lanes still here are one tile's (a warp lies within a tile): one atomic a warp.
    const unsigned lanes = __activemask();
    samples = __reduce_add_sync(lanes, samples);
    if ((threadIdx.y * blockDim.x + threadIdx.x) % 32 == unsigned(__ffs(int(lanes)) - 1))
        atomicAdd(&tileCost[std::int64_t(blockIdx.z) * tileCount + tiles.tile()], samples);
}

/// GpuTileOrder::CostFirst: frame blockIdx.x's tiles by decreasing cost (skipPassesKernel's
/// samples) into order[frame · tileCount …], a counting sort over logarithmic buckets (six a
/// doubling): the order only steers which blocks start first, so ties in a bucket may go either
/// way. It leaves the costs zeroed for the next launch (no memset on the stream between kernels).
constexpr int kTileCostBuckets = 128;
__device__ inline int tileCostBucket(unsigned cost) {
    return cost == 0 ? 0 : vxMin(kTileCostBuckets - 1, 1 + __float2int_rd(__log2f(float(cost)) * 6.0f));
}
/// The block's counting sort of a frame's `tileCount` tiles by decreasing cost(t) into `out`,
/// `slots` its buckets in shared memory; every thread of the block calls it.
template <class Cost>
__device__ void sortTilesByCost(int tileCount, Cost cost, int* out, unsigned* slots) {
    for (int b = int(threadIdx.x); b < kTileCostBuckets; b += int(blockDim.x)) slots[b] = 0;
    __syncthreads();
    for (int t = int(threadIdx.x); t < tileCount; t += int(blockDim.x)) atomicAdd(&slots[tileCostBucket(cost(t))], 1u);
    __syncthreads();
    if (threadIdx.x == 0) {  // each bucket's first slot, the costliest bucket first
        unsigned next = 0;
        for (int b = kTileCostBuckets - 1; b >= 0; --b) {
            const unsigned n = slots[b];
            slots[b] = next;
            next += n;
        }
    }
    __syncthreads();
    for (int t = int(threadIdx.x); t < tileCount; t += int(blockDim.x)) out[atomicAdd(&slots[tileCostBucket(cost(t))], 1u)] = t;
    __syncthreads();
}

__global__ void __launch_bounds__(1024) orderTilesByCostKernel(unsigned* __restrict__ tileCost, int tileCount,
                                                                int* order) {
    __shared__ unsigned slots[kTileCostBuckets];
    unsigned* cost = tileCost + std::int64_t(blockIdx.x) * tileCount;
    sortTilesByCost(tileCount, [&](int t) { return cost[t]; }, order + std::int64_t(blockIdx.x) * tileCount, slots);
    for (int t = int(threadIdx.x); t < tileCount; t += int(blockDim.x)) cost[t] = 0;
}

/// GpuTileOrder::PackedRays: as orderTilesByCostKernel, frame blockIdx.x's tiles by decreasing
/// samples (PackedRays::tileCounts) into `order`; then numbers the rays with samples in that
/// order (`offsets`, an exclusive scan), notes for each block of the integration kernel the
/// position of its first ray (`blockFirst`, `raysPerBlock` rays a block), copies out each tile's
/// count of rays without samples (`emptyCounts`) and zeroes the counts for the next launch.
__global__ void __launch_bounds__(1024) packTilesByCostKernel(PackedRays packed, int raysPerBlock) {
    __shared__ unsigned slots[kTileCostBuckets];
    __shared__ unsigned warpTotals[32];
    const int tileCount = packed.tileCount;
    unsigned long long* counts = packed.tileCounts + std::int64_t(blockIdx.x) * tileCount;
    int* out = packed.order + std::int64_t(blockIdx.x) * tileCount;
    unsigned* off = packed.offsets + std::int64_t(blockIdx.x) * (tileCount + 1);
    int* first = packed.blockFirst + std::int64_t(blockIdx.x) * packed.blocksPerFrame;
    auto listed = [&](int t) { return unsigned(counts[t] & 0xffffu); };
    // A tile with rays to integrate never shares the cost-free bucket at the end with those without.
    auto cost = [&](int t) { return vxMax(unsigned(counts[t] >> 32), listed(t) > 0u ? 1u : 0u); };
    sortTilesByCost(tileCount, cost, out, slots);
    // Each thread numbers a run of consecutive positions; the runs' totals are scanned across
    // the block (a warp's by shuffles, then the warps' totals by the first warp).
    const int per = (tileCount + int(blockDim.x) - 1) / int(blockDim.x);
    const int lo = vxMin(tileCount, int(threadIdx.x) * per), hi = vxMin(tileCount, lo + per);
    unsigned sum = 0;
    for (int i = lo; i < hi; ++i) sum += listed(out[i]);
    const unsigned lane = threadIdx.x % 32u, warp = threadIdx.x / 32u;
    unsigned inclusive = sum;
    for (unsigned o = 1; o < 32u; o <<= 1) {
        const unsigned v = __shfl_up_sync(0xffffffffu, inclusive, o);
        if (lane >= o) inclusive += v;
    }
    if (lane == 31u) warpTotals[warp] = inclusive;
    __syncthreads();
    if (warp == 0u) {
        const unsigned warps = blockDim.x / 32u;
        unsigned w = lane < warps ? warpTotals[lane] : 0u;
        for (unsigned o = 1; o < 32u; o <<= 1) {
            const unsigned v = __shfl_up_sync(0xffffffffu, w, o);
            if (lane >= o) w += v;
        }
        if (lane < warps) warpTotals[lane] = w;
    }
    __syncthreads();
    unsigned run = inclusive - sum + (warp > 0u ? warpTotals[warp - 1u] : 0u);
    for (int i = lo; i < hi; ++i) {
        const unsigned n = listed(out[i]);
        off[i] = run;
        for (unsigned b = (run + unsigned(raysPerBlock) - 1u) / unsigned(raysPerBlock); b * unsigned(raysPerBlock) < run + n; ++b)
            first[b] = i;
        run += n;
    }
    if (lo < hi && hi == tileCount) off[tileCount] = run;
    __syncthreads();
    for (int t = int(threadIdx.x); t < tileCount; t += int(blockDim.x)) {
        packed.emptyCounts[std::int64_t(blockIdx.x) * tileCount + t] = unsigned((counts[t] >> 16) & 0xffffu);
        counts[t] = 0;
    }
}

/// The runs scheme's last pass (breadth_first.h, runsPass): the finest level walked over what the
/// coarse passes left (with one level, over the clipped rays), each ray's samples kept as runs,
/// its set-up in `starts`.
template <class Real>
__global__ void __launch_bounds__(kTileThreads, kRayThreadsPerSm / kTileThreads)
    runsKernel(const FrameParams* __restrict__ frames, TileMap tiles,
               const RayInterval<Real>* __restrict__ intervals, SampleRuns* runs, RayStart<Real>* starts) {
    allowNextKernel();
    PassRay r;
    if (!passRay(frames, tiles, r)) return;
    waitForPreviousKernel();
    runsPass<Real>(r.x, r.y, *r.fp, r.fp->numSkipLevels > 1 ? &intervals[r.pixel] : nullptr, &runs[r.pixel],
                   &starts[r.pixel]);
}

/// skipPasses as a call of its own: inlined, its registers would join the integration loop's
/// (more spills in the loop, ptxas -v).
template <class Real>
__device__ __noinline__ void ownSkipPasses(int x, int y, const FrameParams& fp, bool keepGaps, SampleRuns* runs,
                                           RayStart<Real>* start) {
    skipPasses<Real>(x, y, fp, keepGaps, runs, start);
}

/// Where the integration kernel finds its rays' runs: written by the skip kernels before it, or
/// (GpuSkipPasses::InIntegration) made by its own skip passes, the TR's or the runs scheme's.
enum class RunsFrom : int { SkipKernels, OwnPasses, OwnRunsPasses };

/// Breadth-first skipping: the integration pass over the runs the passes left (composite only),
/// each ray in kSegments pieces on neighbouring lanes (RunPiece, breadth_first.h), round by round
/// as integratePieces runs them on the host: after each round (FrameParams::pieceRound samples)
/// one ballot tells every lane whether a piece in front of its own, on the same ray, has
/// terminated, and if so it stops. With its own passes, each ray's first lane runs them into the
/// block's shared memory (a ray's lanes are one warp's), and its pieces read the runs there.
/// The pieces take their ray's set-up from the passes (`starts`, or the passes' own: RayStart).
/// With `packed` (GpuTileOrder::PackedRays, runs from the skip kernel) the threads take rays with
/// samples instead of tiles, block b rays b · its rays … of packTilesByCostKernel's numbering,
/// and its rays' first lanes write the pixels and counts of its own tile's rays without samples,
/// as RunPiece::start leaves them (transparent black, the ray's samples skipped).
template <class Sampler, class Config, bool kRgba8, int kSegments>
__global__ void __launch_bounds__(kTileThreads* kSegments,
                                  kRayThreadsPerSm / (kTileThreads * kSegments))
    integrateRunsKernel(const FrameParams* __restrict__ frames, Sampler sampler, TileMap tiles,
                        const SampleRuns* __restrict__ runs, const RayStart<typename Config::Real>* __restrict__ starts,
                        RunsFrom from, PackedRays packed, void* out, unsigned long long* counters) {
    using Real = typename Config::Real;
    using Piece = RunPiece<Sampler, typename Config::Tf, typename Config::Shade, Real>;
    __shared__ SampleRuns ownRuns[kTileThreads];  // one per ray of the block
    // A whole ray's set-up stays with its one lane; pieces share their ray's through the block.
    __shared__ RayStart<Real> ownStarts[kSegments > 1 ? kTileThreads : 1];
    const int frame = int(blockIdx.z);
    const FrameParams& fp = frames[frame];
    int x, y, segment;
    bool inside;
    std::uint32_t emptySkipped = 0;  // packed: the samples of the ray without any this lane wrote
    if (packed.slots != nullptr) {
        __shared__ unsigned blockOffsets[kTileThreads + 1];  // the offsets from the block's first position on
        waitForPreviousKernel();  // the slots, the runs and the order
        const int raysPerRow = int(blockDim.x) / kSegments, rays = raysPerRow * int(blockDim.y);
        const int ray = int(threadIdx.y) * raysPerRow + int(threadIdx.x) / kSegments;
        segment = int(threadIdx.x) % kSegments;
        const int tile = int(blockIdx.x) / tiles.blocksPerTile, part = int(blockIdx.x) % tiles.blocksPerTile;
        const std::int64_t frameTiles = std::int64_t(frame) * packed.tileCount;
        const int emptySlot = part * rays + ray;  // this block's share of its tile's rays without samples
        if (segment == 0 && emptySlot < int(packed.emptyCounts[frameTiles + tile])) {
            const std::int64_t p = std::int64_t(frame) * fp.width * fp.height +
                                   packed.slots[(frameTiles + tile) * kTileThreads + kTileThreads - 1 - emptySlot];
            const float clear[4] = {0.0f, 0.0f, 0.0f, 0.0f};
            writePixel<kRgba8>(out, p, clear);
            emptySkipped = std::uint32_t(vxMax(starts[p].count, 0));
        }
        const unsigned* off = packed.offsets + std::int64_t(frame) * (packed.tileCount + 1);
        const unsigned total = off[packed.tileCount];
        const unsigned firstRay = blockIdx.x * unsigned(rays);
        if (firstRay >= total) {  // the whole block: no rays with samples left
            PixelStats ps;
            ps.skipped = emptySkipped;
            addCounts(ps, counters);
            return;
        }
        // The block's rays lie in at most `rays` positions from its first on (each tile before
        // the cost-free ones at the end has a ray with samples).
        const int first = packed.blockFirst[std::int64_t(frame) * packed.blocksPerFrame + blockIdx.x];
        for (int j = int(threadIdx.y * blockDim.x + threadIdx.x); j <= rays; j += int(blockDim.x * blockDim.y))
            blockOffsets[j] = first + j <= packed.tileCount ? off[first + j] : total;
        __syncthreads();
        const unsigned k = firstRay + unsigned(ray);
        inside = k < total;
        int p = 0;
        if (inside) {
            int lo = 0, hi = rays;  // blockOffsets[lo] <= k < blockOffsets[hi]
            while (hi - lo > 1) {
                const int mid = (lo + hi) / 2;
                if (blockOffsets[mid] <= k) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            const int t = packed.order[frameTiles + first + lo];
            p = packed.slots[(frameTiles + t) * kTileThreads + int(k - blockOffsets[lo])];
        }
        x = p % fp.width;
        y = p / fp.width;
    } else {
        tiles.pixel<kSegments>(x, y, segment);
        inside = x < fp.width && y < fp.height;
    }
    const std::int64_t pixel = std::int64_t(frame) * fp.width * fp.height + y * fp.width + x;
    const SampleRuns* rayRuns = nullptr;
    const RayStart<Real>* rayStart = nullptr;
    RayStart<Real> wholeRayStart;
    if (from == RunsFrom::SkipKernels) {
        if (packed.slots == nullptr) waitForPreviousKernel();  // the last pass's runs (packed: waited for)
        if (inside) {
            rayRuns = &runs[pixel];
            rayStart = &starts[pixel];
        }
    } else {
        const int ray = int(threadIdx.y) * kTileX + int(threadIdx.x) / kSegments;
        SampleRuns* mine = &ownRuns[ray];
        RayStart<Real>* myStart = kSegments > 1 ? &ownStarts[ray] : &wholeRayStart;
        if (inside && segment == 0) ownSkipPasses<Real>(x, y, fp, from == RunsFrom::OwnRunsPasses, mine, myStart);
        __syncwarp();
        if (inside) {
            rayRuns = mine;
            rayStart = myStart;
        }
    }
    RayStart<Real> ray;
    if (rayStart != nullptr) ray = *rayStart;
    Piece piece = Piece::start(ray, fp, sampler, rayRuns, segment, kSegments);
    if constexpr (kSegments == 1) {
        piece.advance(Piece::kWholePiece);
    } else {
        // A ray's pieces are kSegments neighbouring lanes, `segment` the first's distance from it.
        const unsigned lane = (threadIdx.y * blockDim.x + threadIdx.x) % 32u;
        const unsigned front = ((1u << unsigned(segment)) - 1u) << (lane - unsigned(segment));
        const int round = Piece::roundOf(fp);
        bool going = piece.more();
        while (__any_sync(0xffffffffu, going)) {
            if (going) going = piece.advance(round);
            const unsigned ended = __ballot_sync(0xffffffffu, piece.terminated);
            if (going && (ended & front) != 0u && fp.pieceRound > 0) {
                piece.stop();
                going = false;
            }
        }
    }
    Vec4<Real> c = piece.m.acc.c;
    if constexpr (kSegments > 1) c = composeSegments<kSegments>(c, segment);
    if (inside && segment == 0) {
        float rgba[4];
        storePixel(c, rgba);
        writePixel<kRgba8>(out, pixel, rgba);
    }
    PixelStats counts = piece.stats(segment == kSegments - 1);
    counts.skipped += emptySkipped;
    addCounts(counts, counters);
}

using Clock = std::chrono::steady_clock;

/// Milliseconds from `a` to `b` (default: now).
double msBetween(Clock::time_point a, Clock::time_point b = Clock::now()) {
    return std::chrono::duration<double, std::milli>(b - a).count();
}

cudaChannelFormatDesc channelFor(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8: return cudaCreateChannelDesc<unsigned char>();
        case ScalarType::Int16: return cudaCreateChannelDesc<short>();
        case ScalarType::UInt16: return cudaCreateChannelDesc<unsigned short>();
        case ScalarType::Float32: return cudaCreateChannelDesc<float>();
    }
    return cudaCreateChannelDesc<float>();
}

/// Normalised texture reads of integer types return stored / (2^bits − 1) (signed: / (2^(bits−1) − 1)).
float normalisedScale(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8: return 255.0f;
        case ScalarType::Int16: return 32767.0f;
        case ScalarType::UInt16: return 65535.0f;
        case ScalarType::Float32: return 1.0f;
    }
    return 1.0f;
}

}  // namespace

struct CudaRenderer::Impl {
    const Volume* volume = nullptr;
    int device = 0;
    DeviceBuffer voxels;
    cudaArray_t array = nullptr;
    cudaTextureObject_t tex = 0;
    DeviceBuffer jitter, frames, output, counters;
    // Frame preparation on the device (issue 5): the min/max pyramid, built from `voxels` at
    // upload (and again only for other brick sizes), and the TF tables with the pyramid's
    // classification, rebuilt by kernels when the TF or a table option changes.
    GpuPyramid pyramid;
    /// One TF's tables and their texture copies for the hardware sampler (and what those were
    /// copied from). A renderer keeps kTableSlots of them, so that the frames of a launch may
    /// each have their own TF and TFs used in turn are not rebuilt; the least recently used goes.
    struct TableSlot {
        GpuTables tables;
        TableTexture tex1d, tex2d;
        std::uint64_t texturesVersion = ~std::uint64_t(0);
        const Vec4f* tex1dFor = nullptr;
        const Vec4f* tex2dFor = nullptr;
        std::uint64_t lastUse = 0;
    };
    static constexpr std::size_t kTableSlots = 2 * CudaRenderer::kMaxTfsPerBatch;
    std::vector<std::unique_ptr<TableSlot>> tableSlots;
    std::uint64_t slotClock = 0;
    std::uint64_t framesBegan = 0;  ///< slotClock when the frames being prepared began (beginFrames)
    std::array<double, 2> valueRange{0.0, 0.0};  ///< Volume::valueRange(), from the pyramid
    double prepareMs = 0.0;                      ///< prepare()'s wall time since the frame began
    void* pinned = nullptr;         ///< the launches' images in host memory (mapped: the kernels may write it)
    void* pinnedOnDevice = nullptr; ///< `pinned` in the device's address space
    std::size_t pinnedBytes = 0;
    GpuReadBack readBack = GpuReadBack::Mapped;
    bool poison = false;
    cudaEvent_t start = nullptr, stop = nullptr;
    cudaEvent_t skipDone = nullptr;  ///< after the breadth-first passes
    cudaEvent_t readBackDone = nullptr;  ///< after the output's copy into pinned memory
    /// The renderer's own stream (non-blocking: it waits for no other renderer's work, so the
    /// batches of several series run side by side on the GPU). Frame preparation stays on the
    /// legacy stream (table builds, texture copies, uploads) and is complete before a launch
    /// (syncPreparation); the launch, its copies and its events go on this stream.
    cudaStream_t stream = nullptr;
    /// A batch submitted and not yet finished (submitBatch … finishBatch).
    struct InFlight {
        std::size_t frames = 0, bytesPerFrame = 0;
        Clock::time_point started;
        double prepareMs = 0.0;
    };
    std::optional<InFlight> inFlight;
    GpuSkipScheme skipScheme = GpuSkipScheme::Fused;
    GpuTileOrder tileOrder = GpuTileOrder::CostFirst;
    std::optional<SampleBatching> sampleBatching;  // setSampleBatching; none: sampleBatchingFor
    int pieceRound = FrameParams{}.pieceRound;  // setPieceRound
    GpuBlockShape blockShape = GpuBlockShape::Tile;
    int raySegments = 1;  // setRaySegments: 1, 2, 4, 8, or 0 (by the launch, raySegmentsFor)
    bool dependentLaunch = false;  // setDependentLaunch
    std::optional<GpuSkipPasses> skipPasses;  // setSkipPasses; none: skipPassesFor
    GpuTablePrecision tablePrecision = GpuTablePrecision::Float;  // setTablePrecision

    bool launchEndsRaysSoon = false;  ///< a frame prepared since beginFrames has a TF that endsRaysSoon

    /// Pieces per ray of the breadth-first integration pass for a launch of `rays` rays.
    int segmentsForLaunch(std::int64_t rays) const {
        return raySegments > 0 ? raySegments : raySegmentsFor(rays, launchEndsRaysSoon);
    }
    DeviceBuffer tileOrderBuffer;                  ///< the centre-first permutation of the tiles
    DeviceBuffer tileCosts, costOrder;             ///< cost first: each frame's tile costs, their order
    /// Packed rays (PackedRays): the tiles' slots, their counts, the rays' numbering, the blocks'
    /// first positions and the tiles' rays without samples (the order is costOrder).
    DeviceBuffer packedSlots, packedTileCounts, packedOffsets, packedBlockFirst, packedEmptyCounts;
    std::array<int, 2> tileOrderFor{0, 0};        ///< the frame size it was built for
    bool usedBreadthFirst = false;  ///< the last launch ran the breadth-first passes
    bool skipPassesTimed = false;   ///< ... in kernels of their own, timed up to skipDone
    DeviceBuffer intervals;         ///< RayInterval per pixel per frame (breadth-first)
    DeviceBuffer sampleRuns;        ///< SampleRuns per pixel per frame (breadth-first)
    DeviceBuffer rayStarts;         ///< RayStart per pixel per frame (breadth-first, with sampleRuns)
    GpuGradient gradientSource = GpuGradient::OnTheFly;
    GradientVolume gradient;  ///< built at the first frame that needs it
    // Segments (setLabels): the device copy of the segment indices; the host's tables (segments.h)
    // and their device copies; per pyramid level the segments per brick and the level's min/max
    // (host copies, for the host classification) and the device copies of its classes.
    std::optional<SegmentLabels> labels;
    DeviceBuffer labelIndex;
    SegmentTables segTables;
    std::uint64_t segTablesOnDevice = ~std::uint64_t(0);
    DeviceBuffer segLut1d, segLut2d;
    std::vector<std::vector<LabelMask>> masks;
    std::vector<std::vector<float>> hostMinMax;
    std::uint64_t masksGeneration = ~std::uint64_t(0);
    struct SegmentClassKey {
        std::uint64_t tables = 0;
        std::array<std::int16_t, kMaxSegments> table{};
        float theta = -1.0f;
        double widen = -1.0;
        std::uint64_t pyramidGeneration = 0;
        bool operator==(const SegmentClassKey&) const = default;
    };
    std::optional<SegmentClassKey> segClassKey;
    std::vector<DeviceBuffer> segOccupancy, segMinOpacity;  ///< per level, fine to coarse

    Impl(const Volume& v, int dev) : volume(&v), device(dev) {}
    ~Impl() {
        if (tex) cudaDestroyTextureObject(tex);
        if (array) cudaFreeArray(array);
        if (pinned) cudaFreeHost(pinned);
        if (start) cudaEventDestroy(start);
        if (stop) cudaEventDestroy(stop);
        if (skipDone) cudaEventDestroy(skipDone);
        if (readBackDone) cudaEventDestroy(readBackDone);
        if (stream) {
            cudaStreamSynchronize(stream);  // a batch never finished: let it end before its buffers go
            cudaStreamDestroy(stream);
        }
    }

    /// Waits for the frame preparation's work on the legacy stream (its copies from pageable
    /// memory and into the table textures return before they are done), which `stream` does not
    /// wait for by itself.
    void syncPreparation() const { VX_CUDA_CHECK(cudaStreamSynchronize(nullptr)); }

    /// Copies the frames' parameters to the device, in `stream`'s order.
    void enqueueFrames(const FrameParams* fps, std::size_t count) {
        frames.resize(count * sizeof(FrameParams));
        VX_CUDA_CHECK(cudaMemcpyAsync(frames.get<void>(), fps, count * sizeof(FrameParams), cudaMemcpyHostToDevice, stream));
    }

    void requireIdle() const {
        if (inFlight) throw std::logic_error("CudaRenderer: a submitted batch is not finished yet (finishBatch).");
    }

    void* pinnedFor(std::size_t bytes) {
        if (bytes > pinnedBytes) {
            if (pinned) cudaFreeHost(pinned);
            pinned = pinnedOnDevice = nullptr;
            pinnedBytes = 0;
            VX_CUDA_CHECK(cudaHostAlloc(&pinned, bytes, cudaHostAllocMapped));
            pinnedBytes = bytes;
            VX_CUDA_CHECK(cudaHostGetDevicePointer(&pinnedOnDevice, pinned, 0));
        }
        return pinned;
    }

    /// Starts the preparation of a render or a batch: the table slots its frames take from here
    /// on stay theirs until it is launched.
    void beginFrames() {
        prepareMs = 0.0;
        launchEndsRaysSoon = false;
        framesBegan = slotClock;
    }

    /// The table slot for `tf`: the one that holds it, else a new one, else the least recently
    /// used one that no frame of the current render or batch has taken.
    TableSlot& slotFor(const TransferFunction& tf) {
        TableSlot* slot = nullptr;
        for (auto& s : tableSlots)
            if (s->tables.holds(tf)) slot = s.get();
        if (!slot && tableSlots.size() < kTableSlots) slot = tableSlots.emplace_back(std::make_unique<TableSlot>()).get();
        if (!slot)
            for (auto& s : tableSlots)
                if (s->lastUse <= framesBegan && (!slot || s->lastUse < slot->lastUse)) slot = s.get();
        if (!slot)  // submitBatch admits at most kMaxTfsPerBatch TFs, half the slots
            throw std::logic_error("CudaRenderer: every table slot is taken by the frames being prepared.");
        slot->lastUse = ++slotClock;
        return *slot;
    }

    /// The frame with device pointers: the host's geometry (prepareFrameGeometry: validation,
    /// matrices, planes, jitter), the device's tables and pyramid. What a TF edit or a change of
    /// table size, theta or brick sizes made stale is rebuilt on the device (gpu_tables.h),
    /// exactly when the CPU backend's prepareFrame would rebuild it; the time goes to prepareMs.
    /// `slot` is the frame's table slot (for ready()).
    FrameParams prepare(const RenderOptions& o, const TransferFunction& tf, TableSlot*& slot) {
        const auto t0 = Clock::now();
        FrameParams fp = prepareFrameGeometry(*volume, o);
        fp.pieceRound = pieceRound;
        launchEndsRaysSoon = launchEndsRaysSoon || endsRaysSoon(tf, valueRange[0], valueRange[1], fp.ertThreshold);
        if (o.skip && pyramid.brickSizes() != o.brickSizes)
            pyramid.build(voxels.get<void>(), volume->type(), volume->dims, o.brickSizes);
        slot = &slotFor(tf);
        const GpuTables& tables = slot->tables;
        slot->tables.update(tf, o, valueRange, o.skip ? &pyramid : nullptr);
        fp.tf1d = tables.lut1D();
        if (fp.preintegrate) fp.tf2d = tables.lut2D();
        setTransparentValues(fp, tf, o);
        if (fp.jitter) {  // a constant table: uploaded once
            if (jitter.bytes() == 0)
                jitter.upload(fp.jitter, std::size_t(fp.jitterSize) * std::size_t(fp.jitterSize));
            fp.jitter = jitter.get<float>();
        }
        if (o.skip) {  // coarse to fine, as prepareFrame
            const int levels = pyramid.levelCount();
            fp.numSkipLevels = levels;
            for (int l = 0; l < levels; ++l) fp.skipLevels[l] = tables.levelView(pyramid, levels - 1 - l);
        }
        if (labels) {
            prepareSegments(o, tf, fp);
        } else if (!o.hiddenLabels.empty() || !o.segmentTfs.empty()) {
            throw std::invalid_argument("Hidden labels and segment TFs need a label volume.");
        }
        prepareMs += msBetween(t0);
        return fp;
    }

    /// The segments of a frame, as CpuRenderer's prepareFrame: the host builds the tables and the
    /// classification (segments.h) exactly when the CPU backend would, and copies them here.
    void prepareSegments(const RenderOptions& o, const TransferFunction& tf, FrameParams& fp) {
        segTables.update(*labels, tf, o, valueRange);  // validates the labels named
        if (fp.mode != IntegrationMode::Composite) return;
        if (segTablesOnDevice != segTables.version()) {
            segLut1d.upload(segTables.entries1D().data(), segTables.entries1D().size());
            if (!segTables.entries2D().empty())
                segLut2d.upload(segTables.entries2D().data(), segTables.entries2D().size());
            segTablesOnDevice = segTables.version();
        }
        const std::array<std::int16_t, kMaxSegments> table = segTables.segmentTables(*labels, o);
        fp.segments.index = labelIndex.get<std::uint8_t>();
        std::copy(table.begin(), table.end(), fp.segments.table);
        fp.segments.tf1d = segTables.view1D(segLut1d.get<Vec4f>());
        if (fp.preintegrate) fp.segments.tf2d = segTables.view2D(segLut2d.get<Vec4f>());
        if (!o.skip) return;
        const int levels = pyramid.levelCount();
        if (masksGeneration != pyramid.generation()) {  // once per pyramid build
            masks.clear();
            hostMinMax.clear();
            for (int l = 0; l < levels; ++l) {
                const GpuPyramid::Level& lv = pyramid.level(l);
                masks.push_back(labels->brickMasks(lv.brickSize, lv.bricks));
                hostMinMax.emplace_back(2 * lv.count());
                VX_CUDA_CHECK(cudaMemcpy(hostMinMax.back().data(), lv.minMax.get<void>(),
                                         hostMinMax.back().size() * sizeof(float), cudaMemcpyDeviceToHost));
            }
            masksGeneration = pyramid.generation();
        }
        SegmentClassKey key{segTables.version(), table, o.theta, segTables.widen(fp.preintegrate),
                            pyramid.generation()};
        if (!segClassKey || !(*segClassKey == key)) {
            segOccupancy.resize(std::size_t(levels));
            segMinOpacity.resize(std::size_t(levels));
            std::vector<std::uint8_t> occupancy;
            std::vector<float> minOpacity;
            for (int l = 0; l < levels; ++l) {
                segTables.classify(hostMinMax[std::size_t(l)].data(), masks[std::size_t(l)], table, o.theta, key.widen,
                                   occupancy, minOpacity);
                segOccupancy[std::size_t(l)].upload(occupancy.data(), occupancy.size());
                segMinOpacity[std::size_t(l)].upload(minOpacity.data(), minOpacity.size());
            }
            segClassKey = key;
        }
        for (int l = 0; l < levels; ++l) {  // fp's levels run coarse to fine
            fp.skipLevels[l].occupancy = segOccupancy[std::size_t(levels - 1 - l)].get<std::uint8_t>();
            fp.skipLevels[l].minOpacity = segMinOpacity[std::size_t(levels - 1 - l)].get<float>();
        }
    }

    /// With the hardware sampler the TF tables are read through filtered textures (tf_lut.h);
    /// refreshes the slot's texture copies when prepare() rebuilt its tables, and sets the handles.
    void useTableTextures(FrameParams& fp, GpuSampler sampler, TableSlot& slot) const {
        if (sampler != GpuSampler::Hardware) return;
        const std::uint64_t version = slot.tables.version();
        const bool half = tablePrecision == GpuTablePrecision::Half;
        if (slot.texturesVersion != version || slot.tex1dFor != fp.tf1d.rgba || slot.tex2dFor != fp.tf2d.rgba ||
            slot.tex1d.half() != half || (fp.preintegrate && slot.tex2d.half() != half)) {
            slot.tex1d.update(fp.tf1d.rgba, fp.tf1d.n, 1, half);
            if (fp.preintegrate) slot.tex2d.update(fp.tf2d.rgba, fp.tf2d.n, fp.tf2d.n, half);
            slot.texturesVersion = version;
            slot.tex1dFor = fp.tf1d.rgba;
            slot.tex2dFor = fp.preintegrate ? fp.tf2d.rgba : nullptr;
        }
        fp.tf1d.texture = slot.tex1d.texture();
        if (fp.preintegrate) fp.tf2d.texture = slot.tex2d.texture();
    }

    /// The tile order for a frame size (rebuilt when the size or the order changes): row by row,
    /// or centre first — tiles by distance from the image centre, where the longest rays of a
    /// centred volume are, so that they start first and the cheap border tiles fill the tail.
    TileMap tileMap(int width, int height) {
        TileMap m;
        m.tilesX = (width + kTileX - 1) / kTileX;
        const int tilesY = (height + kTileY - 1) / kTileY;
        if (tileOrder != GpuTileOrder::CentreFirst) return m;  // cost first: ordered at each launch
        if (tileOrderFor != std::array<int, 2>{width, height}) {
            std::vector<int> order(std::size_t(m.tilesX) * std::size_t(tilesY));
            for (std::size_t t = 0; t < order.size(); ++t) order[t] = int(t);
            const double cx = 0.5 * (m.tilesX - 1), cy = 0.5 * (tilesY - 1);
            auto dist = [&](int t) {
                const double dx = (t % m.tilesX) - cx, dy = (t / m.tilesX) - cy;
                return dx * dx + dy * dy;
            };
            std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return dist(a) < dist(b); });
            tileOrderBuffer.upload(order.data(), order.size());
            tileOrderFor = {width, height};
        }
        m.order = tileOrderBuffer.get<int>();
        return m;
    }

    /// The blocks of a ray kernel whose rays take `segments` lanes each: a whole tile, or one warp
    /// (GpuBlockShape; with 8 pieces a row of the tile, two warps), as its block shape and the
    /// tiles' blocks in `tiles`; the grid's x size.
    dim3 blocksFor(int segments, TileMap& tiles, unsigned& gridX, int tileCount) const {
        const int rows = blockShape == GpuBlockShape::Warp ? vxMax(1, 32 / (kTileX * segments)) : kTileY;
        tiles.blocksPerTile = kTileY / rows;
        gridX = unsigned(tileCount * tiles.blocksPerTile);
        return dim3(unsigned(kTileX * segments), unsigned(rows), 1);
    }

    /// Everything a frame needs on the device besides prepare()'s tables: its way of evaluating
    /// samples for this sampler, the texture copies of its slot's tables and, for shaded frames
    /// that use it, the gradient volume (built once).
    void ready(FrameParams& fp, GpuSampler sampler, TableSlot& slot) {
        fp.sampleBatching = sampleBatching ? *sampleBatching
                                           : sampleBatchingFor(sampler, skipScheme == GpuSkipScheme::Fused && fp.numSkipLevels > 0);
        useTableTextures(fp, sampler, slot);
        if (sampler == GpuSampler::Hardware && fp.shade && gradientSource == GpuGradient::Volume && !gradient.built())
            gradient.build(voxels.get<void>(), volume->type(), volume->dims, valueRange);
    }

    /// The kernel and skip-pass times of the last launch, from its events.
    void eventTimes(GpuFrameTimes& t) const {
        float ms = 0;
        VX_CUDA_CHECK(cudaEventElapsedTime(&ms, start, stop));
        t.kernelMs = double(ms);
        VX_CUDA_CHECK(cudaEventElapsedTime(&ms, stop, readBackDone));
        t.readBackMs = double(ms);
        t.skipPassMs = 0.0;
        if (skipPassesTimed) {
            VX_CUDA_CHECK(cudaEventElapsedTime(&ms, start, skipDone));
            t.skipPassMs = double(ms);
        }
    }

    /// The buffers of a packed launch of `count` frames of `tileCount` tiles each, whose
    /// integration kernel runs `blocksPerFrame` blocks a frame; the tiles' counts zeroed when
    /// allocated, then by each launch's packTilesByCostKernel.
    PackedRays packedRaysFor(int tileCount, int count, int blocksPerFrame) {
        const std::size_t launchTiles = std::size_t(tileCount) * std::size_t(count);
        packedSlots.resize(sizeof(int) * kTileThreads * launchTiles);
        if (packedTileCounts.bytes() < sizeof(unsigned long long) * launchTiles) {
            packedTileCounts.resize(sizeof(unsigned long long) * launchTiles);
            VX_CUDA_CHECK(cudaMemsetAsync(packedTileCounts.get<void>(), 0, packedTileCounts.bytes(), stream));
        }
        costOrder.resize(sizeof(int) * launchTiles);
        packedOffsets.resize(sizeof(unsigned) * std::size_t(tileCount + 1) * std::size_t(count));
        packedBlockFirst.resize(sizeof(int) * std::size_t(blocksPerFrame) * std::size_t(count));
        packedEmptyCounts.resize(sizeof(unsigned) * launchTiles);
        PackedRays p;
        p.slots = packedSlots.get<int>();
        p.tileCounts = packedTileCounts.get<unsigned long long>();
        p.tileCount = tileCount;
        p.order = costOrder.get<int>();
        p.offsets = packedOffsets.get<unsigned>();
        p.blockFirst = packedBlockFirst.get<int>();
        p.blocksPerFrame = blocksPerFrame;
        p.emptyCounts = packedEmptyCounts.get<unsigned>();
        return p;
    }

    /// Launches one configuration over `count` frames (already in `frames` on the device): the
    /// breadth-first passes and the integration pass, or the fused kernel, writing to `out`.
    template <bool kRgba8, class Sampler, class C>
    void launchConfig(const Sampler& s, const FrameParams& first, int count, void* out, unsigned long long* ctr) {
        using Real = typename C::Real;
        TileMap tiles = tileMap(first.width, first.height);
        const int tileCount = tiles.tilesX * ((first.height + kTileY - 1) / kTileY);
        unsigned gridX = 0;
        const dim3 block = blocksFor(1, tiles, gridX, tileCount);
        const dim3 grid(gridX, 1, unsigned(count));
        const FrameParams* df = frames.get<FrameParams>();
        usedBreadthFirst = false;
        skipPassesTimed = false;
        if constexpr (C::Mode::kComposite) {  // the scalar modes' skipping rules follow the running value
            if (skipScheme != GpuSkipScheme::Fused && first.numSkipLevels > 0) {
                usedBreadthFirst = true;
                const std::size_t rays = std::size_t(first.width) * std::size_t(first.height) * std::size_t(count);
                // The TR's scheme tightens on every level, the last pass writing one run a ray;
                // the runs scheme tightens on the coarse levels and walks the finest (runsPass).
                const bool keepGaps = skipScheme == GpuSkipScheme::Runs;
                const int segments = segmentsForLaunch(std::int64_t(count) * first.width * first.height);
                const GpuSkipPasses passes = skipPasses ? *skipPasses : skipPassesFor(segments);
                const bool ownPasses = passes == GpuSkipPasses::InIntegration;
                const bool costFirst = tileOrder == GpuTileOrder::CostFirst && passes == GpuSkipPasses::OneKernel;
                const bool packRays = tileOrder == GpuTileOrder::PackedRays && passes == GpuSkipPasses::OneKernel;
                const RunsFrom from = !ownPasses ? RunsFrom::SkipKernels
                                      : keepGaps ? RunsFrom::OwnRunsPasses
                                                 : RunsFrom::OwnPasses;
                SampleRuns* runs = nullptr;  // in global memory, unless the integration kernel makes them
                if (!ownPasses) {
                    sampleRuns.resize(sizeof(SampleRuns) * rays);
                    runs = sampleRuns.get<SampleRuns>();
                }
                RayStart<Real>* starts = nullptr;  // the rays' set-ups, with their runs
                if (!ownPasses) {
                    rayStarts.resize(sizeof(RayStart<Real>) * rays);
                    starts = rayStarts.get<RayStart<Real>>();
                }
                TileMap pieceTiles = tiles;  // the integration kernel's
                unsigned pieceGridX = 0;
                const dim3 pieces = blocksFor(segments, pieceTiles, pieceGridX, tileCount);
                const dim3 pieceGrid(pieceGridX, 1, unsigned(count));
                PackedRays packed;  // not packed unless packRays
                if (passes == GpuSkipPasses::OneKernel) {
                    if (costFirst) {  // zeroed when allocated, then by each launch's sort
                        const std::size_t launchTiles = std::size_t(tileCount) * std::size_t(count);
                        if (tileCosts.bytes() < sizeof(unsigned) * launchTiles) {
                            tileCosts.resize(sizeof(unsigned) * launchTiles);
                            VX_CUDA_CHECK(cudaMemsetAsync(tileCosts.get<void>(), 0, tileCosts.bytes(), stream));
                        }
                        costOrder.resize(sizeof(int) * launchTiles);
                    }
                    unsigned* costs = costFirst ? tileCosts.get<unsigned>() : nullptr;
                    if (packRays) packed = packedRaysFor(tileCount, count, int(pieceGridX));
                    launchKernel(skipPassesKernel<Real>, grid, block, false, df, tiles, keepGaps, runs, starts, costs,
                                 tileCount, packed);
                    if (costFirst) {
                        orderTilesByCostKernel<<<unsigned(count), 1024, 0, stream>>>(costs, tileCount, costOrder.get<int>());
                        VX_CUDA_CHECK_LAUNCH();
                    }
                    if (packRays) {
                        const int raysPerBlock = int(pieces.x) / segments * int(pieces.y);
                        packTilesByCostKernel<<<unsigned(count), 1024, 0, stream>>>(packed, raysPerBlock);
                        VX_CUDA_CHECK_LAUNCH();
                    }
                } else if (passes == GpuSkipPasses::PerLevel) {
                    intervals.resize(sizeof(RayInterval<Real>) * rays);
                    auto* iv = intervals.get<RayInterval<Real>>();
                    const int last = first.numSkipLevels - 1;
                    // Each kernel after the first may start while the one before it ends (setDependentLaunch).
                    for (int l = 0; l < (keepGaps ? last : last + 1); ++l) {
                        const bool writesRuns = !keepGaps && l == last;
                        launchKernel(tightenKernel<Real>, grid, block, l > 0, df, l, tiles, iv,
                                     writesRuns ? runs : nullptr, writesRuns ? starts : nullptr);
                    }
                    if (keepGaps) launchKernel(runsKernel<Real>, grid, block, last > 0, df, tiles, iv, runs, starts);
                }
                // An event between two kernels would keep the second from starting early: with
                // dependent launches the passes are not timed.
                skipPassesTimed = !ownPasses && !dependentLaunch;
                if (skipPassesTimed) VX_CUDA_CHECK(cudaEventRecord(skipDone, stream));
                if (costFirst) {
                    pieceTiles.order = costOrder.get<int>();
                    pieceTiles.orderStride = tileCount;
                }
                auto integrate = [&](auto kernel) {
                    launchKernel(kernel, pieceGrid, pieces, !ownPasses, df, s, pieceTiles, runs, starts, from, packed,
                                 out, ctr);
                };
                switch (segments) {
                    case 1: integrate(integrateRunsKernel<Sampler, C, kRgba8, 1>); break;
                    case 2: integrate(integrateRunsKernel<Sampler, C, kRgba8, 2>); break;
                    case 4: integrate(integrateRunsKernel<Sampler, C, kRgba8, 4>); break;
                    default: integrate(integrateRunsKernel<Sampler, C, kRgba8, 8>); break;
                }
            }
        }
        if (!usedBreadthFirst) {
            renderFramesKernel<Sampler, C, kRgba8><<<grid, block, 0, stream>>>(df, s, tiles, out, ctr);
            VX_CUDA_CHECK_LAUNCH();
        }
    }

    /// Launches `kernel` on the renderer's stream; `afterKernel`: the launch before it on the
    /// stream is one of this frame's kernels, so with dependentLaunch it may start while that one
    /// ends (the kernel waits for it with waitForPreviousKernel before reading what it wrote).
    template <class... Params, class... Args>
    void launchKernel(void (*kernel)(Params...), dim3 grid, dim3 block, bool afterKernel, Args... args) {
        cudaLaunchAttribute attribute{};
        attribute.id = cudaLaunchAttributeProgrammaticStreamSerialization;
        attribute.val.programmaticStreamSerializationAllowed = dependentLaunch && afterKernel ? 1 : 0;
        cudaLaunchConfig_t config{};
        config.gridDim = grid;
        config.blockDim = block;
        config.stream = stream;
        config.attrs = &attribute;
        config.numAttrs = 1;
        VX_CUDA_CHECK(cudaLaunchKernelEx(&config, kernel, static_cast<Params>(args)...));
        VX_CUDA_CHECK_LAUNCH();
    }

    /// Launches the frames (already in `frames` on the device) with the configuration of `first`.
    template <bool kRgba8>
    void launch(const FrameParams& first, int count, bool float64, GpuSampler sampler, void* out,
                unsigned long long* ctr) {
        if (sampler == GpuSampler::Hardware) {
            if (float64) throw std::invalid_argument("The hardware sampler filters in float32; float64 needs the software sampler.");
            const TexSampler plain{tex, normalisedScale(volume->type())};
            if (first.shade && gradientSource == GpuGradient::Volume) {
                TexGradientSampler g;
                static_cast<TexSampler&>(g) = plain;
                g.gradient = gradient.texture();
                g.gradientScale = gradient.scale();
                dispatchKernel(first, false, [&](auto config) {
                    using C = decltype(config);
                    if constexpr (std::is_same_v<typename C::Real, float> && C::Shade::kShaded)
                        launchConfig<kRgba8, TexGradientSampler, C>(g, first, count, out, ctr);
                });
            } else {
                dispatchKernel(first, false, [&](auto config) {
                    using C = decltype(config);
                    if constexpr (std::is_same_v<typename C::Real, float>)
                        launchConfig<kRgba8, TexSampler, C>(plain, first, count, out, ctr);
                });
            }
        } else {
            std::visit(
                [&](const auto& host_voxels) {
                    using T = typename std::decay_t<decltype(host_voxels)>::value_type;
                    const VolumeView<T> view{voxels.get<T>(), volume->dims[0], volume->dims[1], volume->dims[2]};
                    dispatchKernel(first, float64, [&](auto config) {
                        using C = decltype(config);
                        const TrilinearSampler<T, typename C::Real> s{view};
                        launchConfig<kRgba8, TrilinearSampler<T, typename C::Real>, C>(s, first, count, out, ctr);
                    });
                },
                volume->storage());
        }
    }

    /// Enqueues the launch of `count` prepared frames on the renderer's stream, once the frame
    /// preparation is done: their parameters, the counters (`ctr`, if any) zeroed, the output
    /// poisoned (setPoisonOutput), the events around the launch and, with GpuReadBack::Copy, the
    /// read-back of the `bytes` of output into the pinned buffer (Mapped: the kernels write it
    /// there). Should one of these throw, what was enqueued ends before the exception leaves, so
    /// that the next launch may reuse the buffers.
    template <bool kRgba8>
    void enqueueLaunch(const FrameParams* fps, std::size_t count, bool float64, GpuSampler sampler,
                       std::size_t bytes, unsigned long long* ctr) {
        (void)tileMap(fps[0].width, fps[0].height);  // its upload, if any, before the sync
        const bool mapped = readBack == GpuReadBack::Mapped;
        if (!mapped) output.resize(bytes);
        void* host = pinnedFor(bytes);
        void* out = mapped ? pinnedOnDevice : output.get<void>();
        syncPreparation();
        try {
            enqueueFrames(fps, count);
            if (ctr) VX_CUDA_CHECK(cudaMemsetAsync(ctr, 0, 2 * sizeof(unsigned long long), stream));
            // The previous launch has ended (requireIdle), so the host may poison its pinned images.
            if (poison && mapped) std::memset(host, 0xff, bytes);
            if (poison && !mapped) VX_CUDA_CHECK(cudaMemsetAsync(out, 0xff, bytes, stream));
            VX_CUDA_CHECK(cudaEventRecord(start, stream));
            launch<kRgba8>(fps[0], int(count), float64, sampler, out, ctr);
            VX_CUDA_CHECK(cudaEventRecord(stop, stream));
            if (!mapped) VX_CUDA_CHECK(cudaMemcpyAsync(host, out, bytes, cudaMemcpyDeviceToHost, stream));
            VX_CUDA_CHECK(cudaEventRecord(readBackDone, stream));
        } catch (...) {
            cudaStreamSynchronize(stream);
            // A skip kernel without its packing kernel leaves the tiles' counts unzeroed.
            if (packedTileCounts.bytes() > 0) cudaMemset(packedTileCounts.get<void>(), 0, packedTileCounts.bytes());
            throw;
        }
    }
};

CudaRenderer::CudaRenderer(const Volume& volume, int device) : mImpl(std::make_unique<Impl>(volume, device)) {
    Impl& m = *mImpl;
    {  // The CPU backend's checks of the volume (empty, IndexToPatient singular), before any CUDA.
        RenderOptions probe;
        probe.width = probe.height = 1;
        (void)prepareFrameGeometry(volume, probe);
    }
    int count = 0;
    VX_CUDA_CHECK(cudaGetDeviceCount(&count));
    if (device < 0 || device >= count)
        throw std::invalid_argument("No CUDA device " + std::to_string(device) + " (" + std::to_string(count) + " found).");
    VX_CUDA_CHECK(cudaSetDevice(device));
    VX_CUDA_CHECK(cudaEventCreate(&m.start));
    VX_CUDA_CHECK(cudaEventCreate(&m.stop));
    VX_CUDA_CHECK(cudaEventCreate(&m.skipDone));
    VX_CUDA_CHECK(cudaEventCreate(&m.readBackDone));
    VX_CUDA_CHECK(cudaStreamCreateWithFlags(&m.stream, cudaStreamNonBlocking));
    // Linear copy for the software sampler.
    std::visit([&](const auto& v) { m.voxels.upload(v.data(), v.size()); }, volume.storage());
    // The min/max pyramid from that copy (gpu_pyramid.h; the host builds none for this backend),
    // and the value range the TF tables span from its coarsest level: every voxel lies in one
    // of its bricks, so this is Volume::valueRange() without a pass over the host's voxels.
    m.pyramid.build(m.voxels.get<void>(), volume.type(), volume.dims, RenderOptions{}.brickSizes);
    {
        const GpuPyramid::Level& top = m.pyramid.level(m.pyramid.levelCount() - 1);
        std::vector<float> mm(2 * top.count());
        VX_CUDA_CHECK(cudaMemcpy(mm.data(), top.minMax.get<void>(), mm.size() * sizeof(float), cudaMemcpyDeviceToHost));
        double lo = double(mm[0]), hi = double(mm[1]);
        for (std::size_t i = 1; i < top.count(); ++i) {
            lo = std::min(lo, double(mm[2 * i]));
            hi = std::max(hi, double(mm[2 * i + 1]));
        }
        m.valueRange = {lo, hi};
    }
    // 3D texture for the hardware sampler.
    const cudaChannelFormatDesc ch = channelFor(volume.type());
    const cudaExtent extent = make_cudaExtent(std::size_t(volume.dims[0]), std::size_t(volume.dims[1]),
                                              std::size_t(volume.dims[2]));
    VX_CUDA_CHECK(cudaMalloc3DArray(&m.array, &ch, extent));
    cudaMemcpy3DParms copy{};
    std::visit(
        [&](const auto& v) {
            copy.srcPtr = make_cudaPitchedPtr(const_cast<void*>(static_cast<const void*>(v.data())),
                                              std::size_t(volume.dims[0]) * byteSize(volume.type()),
                                              std::size_t(volume.dims[0]), std::size_t(volume.dims[1]));
        },
        volume.storage());
    copy.dstArray = m.array;
    copy.extent = extent;
    copy.kind = cudaMemcpyHostToDevice;
    VX_CUDA_CHECK(cudaMemcpy3D(&copy));
    cudaResourceDesc res{};
    res.resType = cudaResourceTypeArray;
    res.res.array.array = m.array;
    cudaTextureDesc td{};
    td.addressMode[0] = td.addressMode[1] = td.addressMode[2] = cudaAddressModeClamp;
    td.filterMode = cudaFilterModeLinear;
    td.readMode = volume.type() == ScalarType::Float32 ? cudaReadModeElementType : cudaReadModeNormalizedFloat;
    td.normalizedCoords = 0;
    VX_CUDA_CHECK(cudaCreateTextureObject(&m.tex, &res, &td, nullptr));
    m.counters.resize(2 * sizeof(unsigned long long));
}

CudaRenderer::~CudaRenderer() = default;

std::uint64_t CudaRenderer::deviceBytes() const {
    const Impl& m = *mImpl;
    std::uint64_t b = m.voxels.bytes() + m.volume->sizeBytes() + m.jitter.bytes() + m.frames.bytes() + m.output.bytes();
    b += m.pyramid.bytes();
    for (const auto& s : m.tableSlots) b += s->tables.bytes() + s->tex1d.bytes() + s->tex2d.bytes();
    b += m.intervals.bytes() + m.sampleRuns.bytes() + m.rayStarts.bytes() + m.gradient.bytes();
    b += m.tileOrderBuffer.bytes() + m.tileCosts.bytes() + m.costOrder.bytes();
    b += m.packedSlots.bytes() + m.packedTileCounts.bytes() + m.packedOffsets.bytes() + m.packedBlockFirst.bytes() +
         m.packedEmptyCounts.bytes();
    b += m.labelIndex.bytes() + m.segLut1d.bytes() + m.segLut2d.bytes();
    for (const DeviceBuffer& d : m.segOccupancy) b += d.bytes();
    for (const DeviceBuffer& d : m.segMinOpacity) b += d.bytes();
    return b;
}

void CudaRenderer::setLabels(const Volume& labelMap) {
    Impl& m = *mImpl;
    if (labelMap.dims != m.volume->dims) throw std::invalid_argument("The label map's dims differ from the volume's.");
    VX_CUDA_CHECK(cudaSetDevice(m.device));
    m.labels.emplace(labelMap);
    m.labelIndex.upload(m.labels->indices().data(), m.labels->indices().size());
    m.masksGeneration = ~std::uint64_t(0);
    m.segClassKey.reset();
}

void CudaRenderer::clearLabels() {
    Impl& m = *mImpl;
    m.labels.reset();
    m.masks.clear();
    m.hostMinMax.clear();
    m.masksGeneration = ~std::uint64_t(0);
    m.segClassKey.reset();
}

void CudaRenderer::setPoisonOutput(bool on) { mImpl->poison = on; }
void CudaRenderer::setReadBack(GpuReadBack readBack) { mImpl->readBack = readBack; }
void CudaRenderer::setSkipScheme(GpuSkipScheme scheme) { mImpl->skipScheme = scheme; }
void CudaRenderer::setGradient(GpuGradient gradient) { mImpl->gradientSource = gradient; }
void CudaRenderer::setTileOrder(GpuTileOrder order) { mImpl->tileOrder = order; }
void CudaRenderer::setSampleBatching(std::optional<SampleBatching> batching) { mImpl->sampleBatching = batching; }
void CudaRenderer::setPieceRound(int samples) {
    if (!validPieceRound(samples))
        throw std::invalid_argument("piece round: 0 … 4096 samples, not " + std::to_string(samples));
    mImpl->pieceRound = samples;
}
void CudaRenderer::setBlockShape(GpuBlockShape shape) { mImpl->blockShape = shape; }
void CudaRenderer::setDependentLaunch(bool on) { mImpl->dependentLaunch = on; }
void CudaRenderer::setSkipPasses(std::optional<GpuSkipPasses> passes) { mImpl->skipPasses = passes; }
void CudaRenderer::setTablePrecision(GpuTablePrecision precision) { mImpl->tablePrecision = precision; }
void CudaRenderer::setRaySegments(int segments) {
    if (!validRaySegments(segments))
        throw std::invalid_argument("ray segments: 1, 2, 4, 8, or 0 (by the launch: its rays and TFs), not " +
                                    std::to_string(segments));
    mImpl->raySegments = segments;
}

void CudaRenderer::render(const RenderOptions& o, const TransferFunction& tf, std::vector<float>& rgba,
                          GpuSampler sampler, GpuFrameTimes* times, RenderStats* stats) {
    Impl& m = *mImpl;
    m.requireIdle();
    const auto t0 = Clock::now();
    m.beginFrames();
    VX_CUDA_CHECK(cudaSetDevice(m.device));
    Impl::TableSlot* slot = nullptr;
    FrameParams fp = m.prepare(o, tf, slot);
    m.ready(fp, sampler, *slot);
    const std::size_t bytes = std::size_t(o.width) * std::size_t(o.height) * 4 * sizeof(float);
    unsigned long long* ctr = stats ? m.counters.get<unsigned long long>() : nullptr;
    m.enqueueLaunch<false>(&fp, 1, o.float64, sampler, bytes, ctr);
    VX_CUDA_CHECK(cudaStreamSynchronize(m.stream));
    const auto copyStart = Clock::now();
    rgba.resize(bytes / sizeof(float));
    std::memcpy(rgba.data(), m.pinned, bytes);
    const auto end = Clock::now();
    const double total = msBetween(t0, end);
    if (times) {
        m.eventTimes(*times);
        times->totalMs = total;
        times->prepareMs = m.prepareMs;
        times->copyOutMs = msBetween(copyStart, end);
    }
    if (stats) {
        unsigned long long c[2];
        VX_CUDA_CHECK(cudaMemcpyAsync(c, ctr, sizeof c, cudaMemcpyDeviceToHost, m.stream));
        VX_CUDA_CHECK(cudaStreamSynchronize(m.stream));
        stats->samplesTaken = c[0];
        stats->samplesSkipped = c[1];
        stats->milliseconds = total;
    }
}

void CudaRenderer::renderBatch(const std::vector<RenderOptions>& frames, const TransferFunction& tf,
                               std::vector<std::vector<std::uint8_t>>& rgba8, GpuSampler sampler, GpuFrameTimes* times) {
    submitBatch(frames, {&tf}, sampler);
    finishBatch(rgba8, times);
}

void CudaRenderer::submitBatch(const std::vector<RenderOptions>& frames, const std::vector<const TransferFunction*>& tfs,
                               GpuSampler sampler) {
    Impl& m = *mImpl;
    m.requireIdle();
    if (tfs.size() != 1 && tfs.size() != frames.size())
        throw std::invalid_argument("A batch takes one transfer function, or one per frame.");
    for (const TransferFunction* tf : tfs)
        if (tf == nullptr) throw std::invalid_argument("A batch's transfer function is missing.");
    const auto tfOf = [&](std::size_t f) -> const TransferFunction& { return *tfs[tfs.size() == 1 ? 0 : f]; };
    std::vector<const TransferFunction*> distinct;
    for (const TransferFunction* tf : tfs)
        if (std::none_of(distinct.begin(), distinct.end(), [&](const TransferFunction* d) { return *d == *tf; }))
            distinct.push_back(tf);
    if (distinct.size() > kMaxTfsPerBatch)
        throw std::invalid_argument("A batch holds at most " + std::to_string(kMaxTfsPerBatch) + " transfer functions.");
    const auto t0 = Clock::now();
    m.beginFrames();
    VX_CUDA_CHECK(cudaSetDevice(m.device));
    std::vector<FrameParams> fps;
    std::vector<Impl::TableSlot*> slots(frames.size());
    fps.reserve(frames.size());
    for (std::size_t f = 0; f < frames.size(); ++f) {
        const RenderOptions& o = frames[f];
        // The segment tables are built from the frame's TF: one copy per launch.
        if (m.labels && !(tfOf(f) == tfOf(0)))
            throw std::invalid_argument("The frames of a batch over a label volume must share their transfer function.");
        fps.push_back(m.prepare(o, tfOf(f), slots[f]));
        const FrameParams& a = fps.front();
        const FrameParams& b = fps.back();
        if (b.width != a.width || b.height != a.height || b.mode != a.mode || b.preintegrate != a.preintegrate ||
            b.shade != a.shade || o.float64 != frames.front().float64 || o.skip != frames.front().skip)
            throw std::invalid_argument("The frames of a batch must share size, mode, shading, pre-integration, "
                                        "skipping and precision.");
        // One copy of the segment tables and brick classes serves the whole launch.
        if (o.hiddenLabels != frames.front().hiddenLabels || o.segmentTfs != frames.front().segmentTfs)
            throw std::invalid_argument("The frames of a batch must share their hidden labels and segment TFs.");
    }
    Impl::InFlight flight;
    flight.started = t0;
    flight.frames = fps.size();
    if (fps.empty()) {
        m.inFlight = flight;
        return;
    }
    for (std::size_t f = 0; f < fps.size(); ++f) m.ready(fps[f], sampler, *slots[f]);
    flight.bytesPerFrame = std::size_t(fps[0].width) * std::size_t(fps[0].height) * 4;
    m.enqueueLaunch<true>(fps.data(), fps.size(), frames.front().float64, sampler, flight.bytesPerFrame * fps.size(),
                          nullptr);
    flight.prepareMs = m.prepareMs;
    m.inFlight = flight;
}

GpuBatchImages CudaRenderer::finishBatchInPlace(GpuFrameTimes* times) {
    Impl& m = *mImpl;
    if (!m.inFlight) throw std::logic_error("CudaRenderer::finishBatch: no batch was submitted.");
    const Impl::InFlight f = *m.inFlight;
    m.inFlight.reset();  // whatever happens below, the renderer takes the next batch
    GpuBatchImages images;
    if (f.frames == 0) return images;
    VX_CUDA_CHECK(cudaSetDevice(m.device));
    VX_CUDA_CHECK(cudaStreamSynchronize(m.stream));
    if (times) {
        times->totalMs = msBetween(f.started);
        m.eventTimes(*times);
        times->prepareMs = f.prepareMs;
        times->copyOutMs = 0.0;
    }
    images.data = static_cast<const std::uint8_t*>(m.pinned);
    images.frames = f.frames;
    images.bytesPerFrame = f.bytesPerFrame;
    return images;
}

void CudaRenderer::finishBatch(std::vector<std::vector<std::uint8_t>>& rgba8, GpuFrameTimes* times) {
    const GpuBatchImages images = finishBatchInPlace(times);
    const auto copyStart = Clock::now();
    rgba8.resize(images.frames);
    for (std::size_t i = 0; i < images.frames; ++i)
        rgba8[i].assign(images.frame(i), images.frame(i) + images.bytesPerFrame);
    if (times) {
        const double copyMs = msBetween(copyStart);
        times->copyOutMs = copyMs;
        times->totalMs += copyMs;
    }
}

}  // namespace vx
