// The TF tables and the brick classification on the device (gpu_tables.h). The arithmetic is
// gpu_tables_math.h's, which repeats the host's (common/src/tf/transfer_function.cpp,
// kernels/cpu/skip_pyramid.cpp) operation for operation; this file is compiled with -fmad=false
// (kernels/cuda/CMakeLists.txt), since a contracted a·b + c would round differently from the
// host's separate multiply and add.

#include "gpu_tables.h"

#include <algorithm>
#include <cstring>
#include <stdexcept>

#include "cuda_check.h"
#include "gpu_tables_math.h"

namespace vx {
namespace {

using namespace gputables;

/// integratePiece(x0, x1) (x1 > x0) by one warp: lane t computes pieceTerm t, and every lane
/// adds the 32 terms in the host's order. All 32 lanes must call it with the same arguments.
__device__ D4 integratePieceWarp(const DevTf& tf, double x0, double x1, int lane) {
    const D4 term = pieceTerm(tf, x0, x1, lane);
    D4 sum{0.0, 0.0, 0.0, 0.0};
    for (int t = 0; t < kPieceTerms; ++t) {
        const D4 u{__shfl_sync(0xffffffffu, term.x, t), __shfl_sync(0xffffffffu, term.y, t),
                   __shfl_sync(0xffffffffu, term.z, t), __shfl_sync(0xffffffffu, term.w, t)};
        sum = add(sum, u);
    }
    return sum;
}

/// Per grid point k (one warp each): x_k, extinctionIntegral(x_k) and the density at x_k (the
/// diagonal, meanExtinctionOver(x, x)).
__global__ void __launch_bounds__(128) gridPrefixKernel(DevTf tf, double lo, double hi, int n, double* __restrict__ xs,
                                                        D4* __restrict__ prefix, D4* __restrict__ diag) {
    const int k = int((blockIdx.x * blockDim.x + threadIdx.x) / 32);
    const int lane = int(threadIdx.x & 31);
    if (k >= n) return;  // whole warps
    const double x = gridX(lo, hi, n, k);
    // Warp-uniform: every lane takes the same branch of extinctionIntegral.
    const D4 p = extinctionIntegral(tf, x, [&](double x0, double x1) { return integratePieceWarp(tf, x0, x1, lane); });
    if (lane == 0) {
        xs[k] = x;
        prefix[k] = p;
        diag[k] = extinctionDensity(tf, x);
    }
}

/// buildLut2D's entries: row i = a, column j = b.
__global__ void table2DKernel(const double* __restrict__ xs, const D4* __restrict__ prefix, const D4* __restrict__ diag,
                              int n, Vec4f* __restrict__ out) {
    const int j = int(blockIdx.x * blockDim.x + threadIdx.x);
    const int i = int(blockIdx.y);
    if (j >= n) return;
    out[static_cast<long long>(i) * n + j] = table2DEntry(xs, prefix, diag, i, j);
}

/// TfRangeTable's bins over the 1D table's α (one thread per bin), then the sparse tables of
/// their maxima and minima: st[L][i] over bins i … i + 2^L − 1. Max and min are exact, so any
/// range's answer equals the host's mMax[i][j] / mMin[i][j].
__global__ void __launch_bounds__(kRangeBins) rangeTableKernel(const float4* __restrict__ lut, int n,
                                                               float* __restrict__ stMax, float* __restrict__ stMin) {
    __shared__ float sMax[kRangeBins], sMin[kRangeBins];
    const int b = int(threadIdx.x);
    const int bins = kRangeBins;
    int e0 = 0, e1 = 0;
    binEntries(b, n, e0, e1);
    float mx = lut[e0].w, mn = mx;
    for (int e = e0; e <= e1; ++e) {
        mx = stdMax(mx, lut[e].w);
        mn = stdMin(mn, lut[e].w);
    }
    sMax[b] = mx;
    sMin[b] = mn;
    stMax[b] = mx;
    stMin[b] = mn;
    for (int level = 1; level < kRangeLevels; ++level) {
        __syncthreads();
        const int span = 1 << (level - 1);
        float nmx = sMax[b], nmn = sMin[b];
        const bool valid = b + 2 * span <= bins;
        if (valid) {
            nmx = stdMax(nmx, sMax[b + span]);
            nmn = stdMin(nmn, sMin[b + span]);
        }
        __syncthreads();
        sMax[b] = nmx;
        sMin[b] = nmn;
        if (valid) {
            stMax[level * bins + b] = nmx;
            stMin[level * bins + b] = nmn;
        }
    }
}

struct ClassifyArgs {
    const float* minMax[kMaxSkipLevels];
    std::uint8_t* occupancy[kMaxSkipLevels];
    float* minOpacity[kMaxSkipLevels];
    long long count[kMaxSkipLevels];
    int levels;
    long long total;
    DevTf tf;
    const float* stMax;
    const float* stMin;
    RangeMap range;
    double widen;
    float theta;
};

/// SkipPyramid::classify over every level's bricks (one thread per brick, levels concatenated).
__global__ void classifyKernel(ClassifyArgs a) {
    for (long long g = static_cast<long long>(blockIdx.x) * blockDim.x + threadIdx.x; g < a.total;
         g += static_cast<long long>(gridDim.x) * blockDim.x) {
        int l = 0;
        long long i = g;
        while (l < a.levels - 1 && i >= a.count[l]) {
            i -= a.count[l];
            ++l;
        }
        const BrickClassification c = classifyBrick(a.tf, a.range, a.stMax, a.stMin, a.widen, a.theta,
                                                    a.minMax[l][2 * i], a.minMax[l][2 * i + 1]);
        a.occupancy[l][i] = c.occupancy;
        a.minOpacity[l][i] = c.minOpacity;
    }
}

std::size_t alignUp(std::size_t v, std::size_t a) { return (v + a - 1) / a * a; }

}  // namespace

GpuTables::~GpuTables() {
    if (mPinned) {
        if (mInFlight) cudaDeviceSynchronize();  // no throw from a destructor
        cudaFreeHost(mPinned);
    }
}

void* GpuTables::staging(std::size_t bytes) {
    if (bytes > mPinnedBytes) {
        if (mPinned) cudaFreeHost(mPinned);
        mPinned = nullptr;
        mPinnedBytes = 0;
        VX_CUDA_CHECK(cudaMallocHost(&mPinned, bytes));
        mPinnedBytes = bytes;
    }
    return mPinned;
}

void GpuTables::uploadPoints(const TransferFunction& tf, cudaStream_t stream) {
    const std::vector<DevTfPoint> pts = packPoints(tf);
    const std::size_t bytes = pts.size() * sizeof(DevTfPoint);
    std::memcpy(mPinned, pts.data(), bytes);  // sized by update()
    mPoints.resize(bytes);
    VX_CUDA_CHECK(cudaMemcpyAsync(mPoints.get<void>(), mPinned, bytes, cudaMemcpyHostToDevice, stream));
    mInFlight = true;
    mPointCount = int(pts.size());
}

void GpuTables::build2D(double lo, double hi, int n, cudaStream_t stream) {
    const std::size_t un = std::size_t(n);
    const std::size_t xsBytes = alignUp(un * sizeof(double), 256), d4Bytes = alignUp(un * sizeof(D4), 256);
    mGrid.resize(xsBytes + 2 * d4Bytes);
    auto* base = mGrid.get<unsigned char>();
    auto* xs = reinterpret_cast<double*>(base);
    auto* prefix = reinterpret_cast<D4*>(base + xsBytes);
    auto* diag = reinterpret_cast<D4*>(base + xsBytes + d4Bytes);
    mDevLut2d.resize(un * un * sizeof(Vec4f));
    const DevTf tf{mPoints.get<DevTfPoint>(), mPointCount};
    const unsigned warpsPerBlock = 4;
    gridPrefixKernel<<<unsigned((un + warpsPerBlock - 1) / warpsPerBlock), 32 * warpsPerBlock, 0, stream>>>(
        tf, lo, hi, n, xs, prefix, diag);
    VX_CUDA_CHECK_LAUNCH();
    table2DKernel<<<dim3(unsigned((n + 255) / 256), unsigned(n)), 256, 0, stream>>>(xs, prefix, diag, n,
                                                                                  mDevLut2d.get<Vec4f>());
    VX_CUDA_CHECK_LAUNCH();
    mLo2 = lo;
    mHi2 = hi;
}

bool GpuTables::update(const TransferFunction& tf, const RenderOptions& o, std::array<double, 2> volumeRange,
                       GpuPyramid* pyramid, cudaStream_t stream) {
    if (mInFlight) {  // an earlier update threw between its copies and its synchronisation
        VX_CUDA_CHECK(cudaStreamSynchronize(stream));
        mInFlight = false;
    }
    bool changed = false;
    if (!mTf || !(*mTf == tf) || mLut1DSize != o.lut1DSize) {
        // Forget the old state first: should anything below throw, the next update starts over.
        mTf.reset();
        mClassTf.reset();
        mLut2DSize = 0;
        // As CpuRenderer::prepareFrame: the tables span the TF's keypoints and the volume's values.
        const double lo = std::min(tf.xMin(), volumeRange[0]);
        const double hi = std::max(tf.xMax(), volumeRange[1]);
        // buildLut1D widens a degenerate range by ±0.5; predicted here so that the device builds
        // the 2D table while the host builds the 1D one, and checked against the 1D table below.
        double lo2 = lo, hi2 = hi;
        if (hi2 == lo2) {
            lo2 -= 0.5;
            hi2 += 0.5;
        }
        const std::size_t pointBytes = alignUp(tf.points().size() * sizeof(DevTfPoint), 256);
        const std::size_t lutBytes = std::size_t(o.lut1DSize) * sizeof(Vec4f);
        staging(pointBytes + lutBytes);
        uploadPoints(tf, stream);
        if (o.preintegrate) build2D(lo2, hi2, o.lut2DSize, stream);
        mLut1d = buildLut1D(tf, lo, hi, o.lut1DSize);  // the host's table, overlapping the 2D build
        if (o.preintegrate && (mLut1d.lo != lo2 || mLut1d.hi != hi2)) build2D(mLut1d.lo, mLut1d.hi, o.lut2DSize, stream);
        const std::size_t n1 = mLut1d.rgba.size();
        void* h = static_cast<unsigned char*>(mPinned) + pointBytes;
        std::memcpy(h, mLut1d.rgba.data(), n1 * sizeof(Vec4f));
        mDevLut1d.resize(n1 * sizeof(Vec4f));
        VX_CUDA_CHECK(cudaMemcpyAsync(mDevLut1d.get<void>(), h, n1 * sizeof(Vec4f), cudaMemcpyHostToDevice, stream));
        mRange.resize(2 * std::size_t(kRangeLevels) * kRangeBins * sizeof(float));
        float* st = mRange.get<float>();
        rangeTableKernel<<<1, kRangeBins, 0, stream>>>(mDevLut1d.get<float4>(), int(n1), st,
                                                       st + std::size_t(kRangeLevels) * kRangeBins);
        VX_CUDA_CHECK_LAUNCH();
        mUnit2 = float(tf.unitDistance());
        mLut2DSize = o.preintegrate ? o.lut2DSize : 0;
        mLut1DSize = o.lut1DSize;
        mTf = tf;
        ++mVersion;
        changed = true;
    }
    if (o.preintegrate && mLut2DSize != o.lut2DSize) {
        mLut2DSize = 0;
        build2D(mLut1d.lo, mLut1d.hi, o.lut2DSize, stream);
        mUnit2 = float(tf.unitDistance());
        mLut2DSize = o.lut2DSize;
        ++mVersion;
        changed = true;
    }
    if (pyramid != nullptr && pyramid->levelCount() > 0) {
        // As the CPU backend: bilinear T2D lookups reach one grid cell beyond a segment's values.
        const double widen = o.preintegrate ? (mHi2 - mLo2) / double(mLut2DSize - 1) : 0.0;
        if (!mClassTf || !(*mClassTf == tf) || mClassTheta != o.theta || mClassWiden != widen ||
            mClassPyramid != pyramid || mClassGeneration != pyramid->generation()) {
            mClassTf.reset();
            ClassifyArgs a{};
            a.levels = pyramid->levelCount();
            a.total = 0;
            mOccupancy.resize(std::size_t(a.levels));
            mMinOpacity.resize(std::size_t(a.levels));
            for (int l = 0; l < a.levels; ++l) {
                const GpuPyramid::Level& lv = pyramid->level(l);
                mOccupancy[std::size_t(l)].resize(lv.count());
                mMinOpacity[std::size_t(l)].resize(lv.count() * sizeof(float));
                a.minMax[l] = lv.minMax.get<float>();
                a.occupancy[l] = mOccupancy[std::size_t(l)].get<std::uint8_t>();
                a.minOpacity[l] = mMinOpacity[std::size_t(l)].get<float>();
                a.count[l] = static_cast<long long>(lv.count());
                a.total += a.count[l];
            }
            a.tf = DevTf{mPoints.get<DevTfPoint>(), mPointCount};
            const float* st = mRange.get<float>();
            a.stMax = st;
            a.stMin = st + std::size_t(kRangeLevels) * kRangeBins;
            // TfRangeTable(mLut1d, bins)'s mapping, computed as its constructor does.
            const int n1 = int(mLut1d.rgba.size());
            a.range.lo = mLut1d.lo;
            a.range.scale = double(n1 - 1) / (mLut1d.hi - mLut1d.lo);
            a.range.entries = n1;
            a.widen = widen;
            a.theta = o.theta;
            const int threads = 256;
            const long long blocks = std::min<long long>((a.total + threads - 1) / threads, 1 << 20);
            classifyKernel<<<unsigned(blocks), threads, 0, stream>>>(a);
            VX_CUDA_CHECK_LAUNCH();
            mClassTf = tf;
            mClassTheta = o.theta;
            mClassWiden = widen;
            mClassPyramid = pyramid;
            mClassGeneration = pyramid->generation();
            changed = true;
        }
    }
    if (changed) VX_CUDA_CHECK(cudaStreamSynchronize(stream));
    mInFlight = false;
    return changed;
}

TfLut1DView GpuTables::lut1D() const {
    TfLut1DView v = mLut1d.view();  // the host's n, lo, scale and unit distance
    v.rgba = mDevLut1d.get<Vec4f>();
    return v;
}

TfLut2DView GpuTables::lut2D() const {
    TfLut2D shape;  // no entries: only the host's view arithmetic
    shape.n = mLut2DSize;
    shape.lo = mLo2;
    shape.hi = mHi2;
    shape.unitDistance = mUnit2;
    TfLut2DView v = shape.view();
    v.rgba = mDevLut2d.get<Vec4f>();
    return v;
}

SkipLevelView GpuTables::levelView(const GpuPyramid& pyramid, int i) const {
    SkipLevelView v = pyramid.view(i);
    if (std::size_t(i) < mOccupancy.size()) {
        v.occupancy = mOccupancy[std::size_t(i)].get<std::uint8_t>();
        v.minOpacity = mMinOpacity[std::size_t(i)].get<float>();
    }
    return v;
}

std::uint64_t GpuTables::bytes() const {
    std::uint64_t b = mPoints.bytes() + mDevLut1d.bytes() + mDevLut2d.bytes() + mGrid.bytes() + mRange.bytes();
    for (std::size_t l = 0; l < mOccupancy.size(); ++l) b += mOccupancy[l].bytes() + mMinOpacity[l].bytes();
    return b;
}

}  // namespace vx
