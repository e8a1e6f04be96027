#pragma once
/// @file volume_io.h
/// One entry point for every volume format Voxcast reads: DICOM series folders (DCMTK), NRRD
/// (teem) and NIfTI-1/2, gzip too (nifticlib). Orientation always ends up as IndexToPatient in LPS mm.

#include <filesystem>
#include <string>
#include <vector>

#include "vx/io/load_error.h"
#include "vx/volume/segment_stats.h"
#include "vx/volume/volume.h"

namespace vx {

enum class VolumeFormat { DicomFolder, Nrrd, Nifti };

/// Detects the format of `path`: a folder is a DICOM series folder; files by content (NRRD magic,
/// NIfTI header) with the extension as a fallback. Throws LoadError for anything else.
VolumeFormat detectFormat(const std::filesystem::path& path);

/// Every volume at `path`: each series of a DICOM folder, or the one volume of a file.
std::vector<Volume> loadVolumes(const std::filesystem::path& path, const LoadCallbacks& cb = {});

/// One volume. For a DICOM folder holding several series, `seriesInstanceUid` chooses one.
Volume loadVolume(const std::filesystem::path& path, const std::string& seriesInstanceUid = "",
                  const LoadCallbacks& cb = {});

Volume loadNrrd(const std::filesystem::path& file, const LoadCallbacks& cb = {});
Volume loadNifti(const std::filesystem::path& file, const LoadCallbacks& cb = {});

/// Writes a volume as NRRD (gzip, `space: left-posterior-superior`, space directions and origin from
/// IndexToPatient). Throws LoadError on failure.
void saveNrrd(const Volume& volume, const std::filesystem::path& file);

/// A label map that must lie on the grid of `grid`: a uint8/uint16 (or integer-valued) NRRD or
/// NIfTI file, or a binary DICOM SEG (detected by its SOP Class UID; loadDicomSeg, which also fills
/// `names` with its segments' names and colours). Throws LoadError naming what differs otherwise.
Volume loadLabelMap(const std::filesystem::path& file, const Volume& grid, const LoadCallbacks& cb = {},
                    std::vector<LabelName>* names = nullptr);

/// A stable id for a volume file: its format and a 64-bit FNV-1a hash of its bytes, so the same
/// file keeps its id wherever it is copied.
std::string fileContentId(const std::filesystem::path& file, const char* prefix);

}  // namespace vx
