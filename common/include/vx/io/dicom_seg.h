#pragma once
/// @file dicom_seg.h
/// DICOM Segmentation objects (SEG, SOP Class 1.2.840.10008.5.1.4.1.1.66.4) through DCMTK's dcmseg:
/// a binary SEG read into a label map on a CT's grid, and a label map written as one
/// (docs/SEGMENTS.md). Host only.

#include <filesystem>
#include <string>
#include <vector>

#include "vx/io/load_error.h"
#include "vx/volume/segment_stats.h"
#include "vx/volume/volume.h"

namespace vx {

inline constexpr const char* kSegmentationStorageUid = "1.2.840.10008.5.1.4.1.1.66.4";

/// Whether `file` is a DICOM file of the Segmentation Storage SOP class (reads its header only;
/// false for anything else, unreadable files included).
bool isDicomSegFile(const std::filesystem::path& file);

/// The series a SEG segments: the Series Instance UIDs of its Referenced Series Sequence (reads the
/// header only; empty for a file without one or that does not read).
std::vector<std::string> dicomSegReferencedSeries(const std::filesystem::path& file);

/// A binary SEG as a label map on the grid of `grid` (uint8, or uint16 past 255). Labels are the
/// segment numbers, or the label values Voxcast wrote (Tracking ID "voxcast label N" on every
/// segment, since segment numbers must run 1, 2, …). Frames are placed on slices by Image Position
/// (Patient) in the per-frame or shared functional groups, and must match the grid's orientation,
/// pixel spacing and size; slices without a frame are background. Where segments overlap, the
/// later one (the higher segment number) wins and `cb` warns with the voxel count. `names`, when
/// given, receives each segment's Segment Label and its Recommended Display CIELab Value as RGB.
/// Throws LoadError naming the file for a file that is not a readable SEG, a fractional SEG, a SEG
/// whose Referenced Series Sequence names other series than `grid.seriesInstanceUid` (when both are
/// known), or frames off the grid.
Volume loadDicomSeg(const std::filesystem::path& file, const Volume& grid,
                    const LoadCallbacks& cb = {}, std::vector<LabelName>* names = nullptr);

/// Writes `labels` (on the grid of the CT series in `ctSeriesDir`; `seriesInstanceUid` chooses one
/// when the folder holds several) as a binary SEG: one segment per label present, ascending (names
/// and colours from `segments`, e.g. segmentStatistics + readLabelNames; labels not listed get
/// "label N" and labelColour), one frame per segment and slice that holds it, each frame
/// referencing its CT slice (Derivation Image, Image Position (Patient) copied from the slice), the
/// patient, study and frame of reference taken over from the CT. Throws LoadError for a CT folder
/// it cannot read, a label map off the CT's grid, or a file it cannot write.
void saveDicomSeg(const Volume& labels, const std::filesystem::path& ctSeriesDir,
                  const std::filesystem::path& out, const std::vector<SegmentStats>& segments = {},
                  const std::string& seriesInstanceUid = "", const LoadCallbacks& cb = {});

}  // namespace vx
