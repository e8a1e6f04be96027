#pragma once
/// @file segments.h
/// Segments on the host (TR §7, DESIGN.md §3 "Segments", docs/SEGMENTS.md): a label volume turned
/// into dense segment indices, the segments present per brick, and per frame the segment tables
/// and the brick classification that both backends hand their kernels (frame_params.h,
/// SegmentsView). Host only; the CPU and the CUDA backend share it.

#include <array>
#include <cstdint>
#include <vector>

#include "vx/kernels/frame_params.h"
#include "vx/tf/transfer_function.h"
#include "vx/volume/volume.h"

namespace vx {

struct RenderOptions;

/// 256 bits, one per segment index: the segments present in a brick.
using LabelMask = std::array<std::uint64_t, 4>;

/// A transfer function of its own for one label value.
struct SegmentTf {
    int label = 0;
    TransferFunction tf;
    bool operator==(const SegmentTf&) const = default;
};

/// A label map (uint8 or uint16, on the volume's grid) as the kernels read it: per voxel a dense
/// segment index, 0 for label 0 (the background) and 1, 2, … for the other label values present,
/// ascending. At most kMaxSegments − 1 labels besides the background.
class SegmentLabels {
public:
    /// Throws std::invalid_argument for another voxel type or too many distinct labels.
    explicit SegmentLabels(const Volume& labelMap);

    std::array<int, 3> dims() const { return mDims; }
    const std::vector<std::uint8_t>& indices() const { return mIndices; }
    /// The label value of each segment index; labels()[0] == 0, present or not.
    const std::vector<int>& labels() const { return mLabels; }
    /// The segment index of a label value, or −1 where the map holds none.
    int indexOf(int label) const;
    /// Per brick of a pyramid level (edge `brickSize` voxels, `bricks` per axis, x fastest), the
    /// segments of its voxels and of the one-voxel apron around it: the voxels whose values its
    /// min/max range covers, and every voxel a sample inside the brick takes label weights from.
    std::vector<LabelMask> brickMasks(int brickSize, std::array<int, 3> bricks) const;

private:
    std::array<int, 3> mDims{0, 0, 0};
    std::vector<std::uint8_t> mIndices;
    std::vector<int> mLabels;
};

/// The per-frame host state of segments: the tables of every distinct TF (the frame's TF is table
/// 0; segments without a TF of their own use it), which table each segment takes, and the
/// classification of the bricks. The CPU backend reads the tables in place, the CUDA backend
/// copies them to the device.
class SegmentTables {
public:
    /// Brings the tables up to date for the frame's `tf`, the segment TFs and table sizes of `o`
    /// (the 2D tables only when o.preintegrate), spanning every TF's keypoints and `volumeRange`.
    /// Throws std::invalid_argument for a label that the map does not hold (in o.segmentTfs or
    /// o.hiddenLabels), a label given two TFs, or a segment TF whose unitDistance differs from the
    /// frame TF's (the kernels correct every table with one exponent per ray). Returns whether the
    /// tables were rebuilt.
    bool update(const SegmentLabels& labels, const TransferFunction& tf, const RenderOptions& o,
                std::array<double, 2> volumeRange);

    /// Per segment index its table, −1 for the hidden ones (o.hiddenLabels) and unused indices.
    std::array<std::int16_t, kMaxSegments> segmentTables(const SegmentLabels& labels,
                                                         const RenderOptions& o) const;

    int tableCount() const { return int(mTfs.size()); }
    /// Every table's 1D entries, table after table (n each).
    const std::vector<Vec4f>& entries1D() const { return mEntries1D; }
    /// Every table's pre-integrated entries, table after table (n² each); empty without.
    const std::vector<Vec4f>& entries2D() const { return mEntries2D; }
    /// The view of table 0 over `rgba` (entries1D() or a device copy of it).
    TfLut1DView view1D(const Vec4f* rgba) const;
    TfLut2DView view2D(const Vec4f* rgba) const;
    /// How far bilinear T2D lookups reach beyond a segment's values (0 without pre-integration),
    /// as SkipPyramid::classify's `widen`.
    double widen(bool preintegrate) const;
    /// Bumped whenever the tables change.
    std::uint64_t version() const { return mVersion; }

    /// Classifies one pyramid level (`minMax`: 2 floats per brick, `masks`: the segments per
    /// brick): a brick is transparent iff every segment present in it is hidden or has a maximum α
    /// below `theta` over [min − widen, max + widen] (the larger of the range table's and the TF's
    /// exact bound, as SkipPyramid::classify). A sample's α is a convex mix of its segments'
    /// (TfSegmented), so the largest bound of the segments present bounds it from above and the
    /// smallest (0 for a hidden one) from below. Fills `occupancy` and `minOpacity` as
    /// SkipPyramid::Level holds them.
    void classify(const float* minMax, const std::vector<LabelMask>& masks,
                  const std::array<std::int16_t, kMaxSegments>& table, float theta, double widen,
                  std::vector<std::uint8_t>& occupancy, std::vector<float>& minOpacity) const;

private:
    // What the tables were built for.
    std::vector<TransferFunction> mTfs;  ///< distinct TFs, the frame's first
    std::vector<int> mTableOfIndex;      ///< per segment index its table (visibility aside)
    int mLut1DSize = 0, mLut2DSize = 0;
    std::array<double, 2> mVolumeRange{0.0, 0.0};

    std::vector<TfLut1D> mLuts;  ///< per table
    std::vector<TfRangeTable> mRanges;
    std::vector<Vec4f> mEntries1D, mEntries2D;
    double mLo = 0.0, mHi = 1.0;
    float mUnitDistance = 1.0f;
    std::uint64_t mVersion = 0;
};

}  // namespace vx
