#pragma once
// The CPU-built min/max pyramid for empty-space skipping (TR §4.2, STYLE.md G6): built once per
// volume, reclassified per transfer function.

#include <array>
#include <cstdint>
#include <vector>

#include "vx/core/thread_pool.h"
#include "vx/kernels/frame_params.h"
#include "vx/tf/transfer_function.h"
#include "vx/volume/volume.h"

namespace vx {

class SkipPyramid {
public:
    struct Level {
        int brickSize = 0;
        std::array<int, 3> bricks{0, 0, 0};
        std::vector<float> minMax;            ///< 2 per brick, with the one-voxel apron
        std::vector<std::uint8_t> occupancy;  ///< BrickClass for the last classify()
        /// Per brick, same TF: the lower bound of α over the range for a visible brick, the
        /// upper bound for a transparent one (SkipLevelView::minOpacity).
        std::vector<float> minOpacity;
    };

    SkipPyramid() = default;
    /// `brickSizes` fine to coarse; each in [2, 1024], increasing.
    SkipPyramid(const Volume& volume, const std::vector<int>& brickSizes, ThreadPool& pool);

    /// Marks bricks whose maximum α over [min − widen, max + widen] is below theta transparent.
    /// The bound is the larger of the range table's (what the 1D table can return) and the exact TF
    /// maximum (what the pre-integrated table integrates); the minimum, for opaque bricks, is the
    /// smaller of the two lower bounds; a transparent brick keeps its maximum there instead.
    void classify(const TransferFunction& tf, const TfRangeTable& range, float theta, double widen);

    const std::vector<int>& brickSizes() const { return mSizes; }
    int levelCount() const { return int(mLevels.size()); }
    /// Level by index, fine (0) to coarse.
    const Level& level(int i) const { return mLevels[std::size_t(i)]; }
    SkipLevelView view(int i) const;

private:
    std::vector<int> mSizes;
    std::vector<Level> mLevels;
};

}  // namespace vx
