#pragma once
/// @file segment_stats.h
/// Per-segment statistics of a label map (issue 8: what OpenVolume will report for each segment,
/// and what one-click navigation frames): voxel count, bounding box and centroid, with a name and
/// a colour. Host only.

#include <array>
#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "vx/core/math.h"
#include "vx/volume/volume.h"

namespace vx {

struct SegmentStats {
    int label = 0;
    std::string name;                 ///< from a label table (readLabelNames), else "label N"
    Vec3d colour{1, 1, 1};            ///< RGB in [0, 1]: labelColour(label) unless a table gives one
    std::uint64_t voxels = 0;
    std::array<int, 3> boxMin{0, 0, 0};  ///< voxel index space, inclusive
    std::array<int, 3> boxMax{0, 0, 0};  ///< voxel index space, inclusive
    Vec3d centroid{0, 0, 0};          ///< mean voxel index (volume space)
    Vec3d centroidPatient{0, 0, 0};   ///< IndexToPatient · centroid, LPS mm
};

/// One entry per label present other than 0 (the background), ascending by label. Throws
/// std::invalid_argument unless the map is uint8 or uint16.
std::vector<SegmentStats> segmentStatistics(const Volume& labelMap);

/// A fixed, well-spread colour per label (golden-ratio hues), for labels without a table colour.
Vec3d labelColour(int label);

/// Names (and colours, where the table has r, g, b columns in [0, 1] or [0, 255]) from a CSV label
/// table with a header naming at least the columns `label` and `name` (the shared data's
/// labels.csv). Rows of labels absent from `stats` are ignored. Throws std::invalid_argument naming
/// the file and line for a table it cannot read.
void readLabelNames(const std::filesystem::path& csv, std::vector<SegmentStats>& stats);

/// A segment's name and colour as a label map file gives them (a DICOM SEG's Segment Label and
/// Recommended Display CIELab Value; loadLabelMap).
struct LabelName {
    int label = 0;
    std::string name;
    bool hasColour = false;
    Vec3d colour{1, 1, 1};  ///< RGB in [0, 1], when hasColour
};

/// Sets the names (and colours, where given) of the entries of `stats` that `names` lists.
void applyLabelNames(const std::vector<LabelName>& names, std::vector<SegmentStats>& stats);

}  // namespace vx
