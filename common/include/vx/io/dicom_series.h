#pragma once
/// @file dicom_series.h
/// DICOM series folders through DCMTK. Slices are sorted by ImagePositionPatient projected on the
/// slice normal (file names and InstanceNumber are not trusted); the slice step comes from those
/// positions, never from SliceThickness; oblique and gantry-tilted series keep their true geometry.

#include <filesystem>
#include <string>
#include <vector>

#include "vx/io/load_error.h"
#include "vx/volume/volume.h"

namespace vx {

/// One series found in a folder, from the headers alone.
struct DicomSeriesEntry {
    std::string seriesInstanceUid;
    std::string modality;
    std::string description;
    std::vector<std::filesystem::path> files;
};

/// Lists the series in a folder (recursively), reading headers only. Throws LoadError for an empty
/// folder, or a file that is not DICOM or is truncated.
std::vector<DicomSeriesEntry> scanDicomFolder(const std::filesystem::path& folder,
                                              const LoadCallbacks& cb = {});

/// Loads one series of `folder`. With an empty `seriesInstanceUid` the folder must hold exactly one
/// series. Throws LoadError naming the file and the problem (unsupported transfer syntax, missing or
/// duplicated slices, mixed orientation or size, …).
Volume loadDicomSeries(const std::filesystem::path& folder, const std::string& seriesInstanceUid = "",
                       const LoadCallbacks& cb = {});

/// Loads the series described by `entry` (as returned by scanDicomFolder).
Volume loadDicomSeries(const DicomSeriesEntry& entry, const LoadCallbacks& cb = {});

/// True if `file` starts like a DICOM Part 10 file ("DICM" at byte 128).
bool looksLikeDicomFile(const std::filesystem::path& file);

}  // namespace vx
