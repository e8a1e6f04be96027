#pragma once
/// @file gpu_pyramid.h
/// The min/max pyramid for empty-space skipping (TR §4.2, DESIGN.md §4) built on the GPU from the
/// device copy of the voxels at upload: per brick the range of its voxels plus the one-voxel apron,
/// every level, with the very values of SkipPyramid's host build (kernels/cpu/skip_pyramid.h):
/// the same level sizes, brick order and apron, a coarse level divisible by the finer one built
/// from it, others from the voxels. Min and max are exact (no arithmetic), so the device values
/// equal the host's bit for bit (NaN-free volumes; NaN voxels are ignored here). The per-TF
/// classification of the levels (occupancy, minOpacity) belongs to each TF's tables
/// (GpuTables::levelView), so that several TFs' classifications of one pyramid live side by side.
/// Host API (no CUDA syntax): tests include it as well.

#include <array>
#include <cstdint>
#include <vector>

#include <cuda_runtime.h>

#include "device_buffer.h"
#include "vx/kernels/frame_params.h"
#include "vx/volume/volume.h"

namespace vx {

class GpuPyramid {
public:
    struct Level {
        int brickSize = 0;
        std::array<int, 3> bricks{0, 0, 0};
        DeviceBuffer minMax;  ///< 2 floats per brick (min, max), x fastest
        std::size_t count() const { return std::size_t(bricks[0]) * std::size_t(bricks[1]) * std::size_t(bricks[2]); }
    };

    GpuPyramid() = default;
    GpuPyramid(const GpuPyramid&) = delete;
    GpuPyramid& operator=(const GpuPyramid&) = delete;

    /// (Re)builds every level from `voxels`, the linear device copy (x fastest) of a volume of
    /// `type` and `dims`; `brickSizes` fine to coarse, each in [2, 1024], increasing (else
    /// std::invalid_argument, as SkipPyramid). Enqueued on `stream`, then synchronised, so a
    /// failure surfaces here as a vx::CudaError. Bumps generation(), so that the TF tables
    /// classify the new levels at their next update.
    void build(const void* voxels, ScalarType type, std::array<int, 3> dims, const std::vector<int>& brickSizes,
               cudaStream_t stream = nullptr);

    const std::vector<int>& brickSizes() const { return mSizes; }
    int levelCount() const { return int(mLevels.size()); }
    /// Level by index, fine (0) to coarse, as SkipPyramid::level.
    Level& level(int i) { return mLevels[std::size_t(i)]; }
    const Level& level(int i) const { return mLevels[std::size_t(i)]; }
    /// The view of level i with device pointers (as SkipPyramid::view), without a classification
    /// (occupancy and minOpacity null: GpuTables::levelView adds a TF's).
    SkipLevelView view(int i) const;
    /// Counts the builds, so that a classification knows whether it is still current.
    std::uint64_t generation() const { return mGeneration; }
    std::uint64_t bytes() const;

private:
    std::vector<int> mSizes;
    std::vector<Level> mLevels;
    std::uint64_t mGeneration = 0;
};

}  // namespace vx
