#pragma once
/// @file gpu_tables.h
/// The transfer-function tables and the brick classification on the GPU (DESIGN.md §4: a TF edit
/// reclassifies bricks without rebuilding the pyramid), rebuilt exactly when CpuRenderer's
/// prepareFrame rebuilds its own, from the same inputs:
/// - the 1D table: the host's buildLut1D (so whatever its entries mean, the device has the same),
///   uploaded through pinned memory;
/// - the range table (TfRangeTable's 256 bins over the 1D table) on the device from the uploaded
///   1D table, as a sparse table of bin maxima and minima: every answer equals the host table's;
/// - the pre-integrated table by two kernels in double, mirroring buildLut2D and
///   TransferFunction::extinctionIntegral (the same grid, prefix differences, 8 × 8-point
///   Gauss–Legendre per linear piece, summed in the host's order): only the device's log1p
///   differs from glibc's (≤ 1 ulp in double), so entries agree within float rounding;
/// - the classification of every pyramid level by one kernel in double with the host's
///   operations in the host's order (gpu_tables.cu is compiled with -fmad=false): occupancy and
///   minOpacity equal SkipPyramid::classify's bit for bit.
/// The kernels' arithmetic is gpu_tables_math.h's, which the tests also run on the host against
/// the functions it mirrors. Host API (no CUDA syntax): tests include it as well.

#include <array>
#include <cstdint>
#include <optional>
#include <vector>

#include <cuda_runtime.h>

#include "device_buffer.h"
#include "gpu_pyramid.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/tf/transfer_function.h"

namespace vx {

class GpuTables {
public:
    GpuTables() = default;
    ~GpuTables();
    GpuTables(const GpuTables&) = delete;
    GpuTables& operator=(const GpuTables&) = delete;

    /// Brings the tables up to date for `tf` and the table options of `o` (lut1DSize; lut2DSize
    /// when o.preintegrate, even outside composite, as the CPU backend), and, when `pyramid` is
    /// not null, the pyramid's classification for (tf, o.theta, the pre-integrated widening). The
    /// tables span [min(TF, volume), max(TF, volume)], `volumeRange` being Volume::valueRange().
    /// Work is enqueued on `stream`; when any was, the stream is synchronised before returning
    /// (errors surface here as vx::CudaError). Returns whether anything was rebuilt.
    bool update(const TransferFunction& tf, const RenderOptions& o, std::array<double, 2> volumeRange,
                GpuPyramid* pyramid, cudaStream_t stream = nullptr);

    /// The 1D table's view (device pointer), valid after an update.
    TfLut1DView lut1D() const;
    /// The pre-integrated table's view (device pointer), valid after an update with o.preintegrate.
    TfLut2DView lut2D() const;
    /// Level `i` (fine 0 … coarse) of `pyramid` with this TF's classification of it (device
    /// pointers), valid after an update with that pyramid.
    SkipLevelView levelView(const GpuPyramid& pyramid, int i) const;
    /// Whether the tables were last built for `tf` (a cheap test for a cache of several tables;
    /// update still decides what else is stale).
    bool holds(const TransferFunction& tf) const { return mTf && *mTf == tf; }
    /// The host copy of the 1D table (what buildLut1D returned).
    const TfLut1D& hostLut1D() const { return mLut1d; }
    /// Bumped whenever the 1D or the 2D table changed (for copies such as textures).
    std::uint64_t version() const { return mVersion; }
    std::uint64_t bytes() const;

private:
    void uploadPoints(const TransferFunction& tf, cudaStream_t stream);
    void build2D(double lo, double hi, int n, cudaStream_t stream);
    void* staging(std::size_t bytes);

    // What the tables were built for (the CPU backend's cache keys).
    std::optional<TransferFunction> mTf;
    int mLut1DSize = 0, mLut2DSize = 0;
    TfLut1D mLut1d;  ///< host copy; its entries are on the device in mDevLut1d
    double mLo2 = 0.0, mHi2 = 1.0;
    float mUnit2 = 1.0f;
    // What the classification was computed for.
    std::optional<TransferFunction> mClassTf;
    float mClassTheta = -1.0f;
    double mClassWiden = -1.0;
    const GpuPyramid* mClassPyramid = nullptr;
    std::uint64_t mClassGeneration = 0;
    std::uint64_t mVersion = 0;

    DeviceBuffer mPoints;    ///< the TF's keypoints and extinction prefix integrals (double)
    DeviceBuffer mDevLut1d;  ///< Vec4f × n1
    DeviceBuffer mDevLut2d;  ///< Vec4f × n2², row = a, column = b
    DeviceBuffer mGrid;      ///< per grid point of the 2D table: x, prefix and density (double)
    DeviceBuffer mRange;     ///< sparse tables of the range table's bin maxima and minima
    // The classification of each pyramid level: BrickClass and minOpacity per brick.
    std::vector<DeviceBuffer> mOccupancy, mMinOpacity;
    int mPointCount = 0;
    void* mPinned = nullptr;
    std::size_t mPinnedBytes = 0;
    bool mInFlight = false;  ///< copies from mPinned may still be pending (an update threw)
};

}  // namespace vx
