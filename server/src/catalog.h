#pragma once
// The server's catalog (DESIGN.md §5 "Data"): every series under --data DIR, by id. Clients name a
// series by its id (the SeriesInstanceUID for DICOM, a content id for NRRD/NIfTI), never by path;
// no path from a client is ever opened. Immutable after the scan, so device threads may read it.
#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "vx/io/dicom_series.h"
#include "vx/volume/segment_stats.h"
#include "vx/volume/volume.h"

namespace vx::server {

struct CatalogEntry {
    std::string id;
    std::string seriesInstanceUid, modality, description;
    std::array<int, 3> dims{0, 0, 0};
    Vec3d spacing{1, 1, 1};
    Mat4d indexToPatient = Mat4d::identity();
    std::array<double, 2> valueRange{0, 0};
    /// The exact histogram of the voxel values over valueRange (vx::valueHistogram), computed once
    /// at the scan and sent in every VolumeInfo.
    std::vector<std::uint64_t> histogram;
    ScalarType scalarType = ScalarType::Int16;
    std::uint64_t voxelBytes = 0;  ///< the scalar grid's size in memory
    // Where it comes from (never sent to clients).
    bool dicom = false;
    DicomSeriesEntry dicomEntry;
    std::filesystem::path file;
    std::filesystem::path labelFile;   ///< a label map on the same grid, when one was found
    std::filesystem::path labelTable;  ///< its label table (labels.csv), when one was found and reads
    std::uint64_t labelVoxels = 0;     ///< voxels of the label map (0 without one), for the cache ledger
    std::uint64_t labelBytes = 0;      ///< its size in memory (uint8 or uint16 a voxel), likewise
};

/// A series as a device loads it: the volume and, when the catalog found one, its label map.
struct LoadedSeries {
    Volume volume;
    std::optional<Volume> labels;
    std::vector<LabelName> labelNames;  ///< the names and colours a DICOM SEG carries (NRRD: none)
};

class Catalog {
public:
    Catalog() = default;
    /// Scans `root` recursively (following folder links): DICOM files grouped into series by
    /// SeriesInstanceUID, and NRRD/NIfTI files. Each series is loaded once to learn its geometry;
    /// series that fail to load are logged and left out. Files whose name contains "label" are
    /// label maps: attached to the volume of the same folder (or its sub-folders) on the same grid,
    /// with the label table (labels.csv or label_names.csv) beside the map. A DICOM SEG (modality
    /// SEG) is attached wherever it lies to the DICOM series its Referenced Series Sequence names,
    /// on that series' grid; it names its segments itself, and takes precedence over a label file.
    static Catalog scan(const std::filesystem::path& root,
                        const std::function<void(const std::string&)>& log);

    const CatalogEntry* find(const std::string& id) const;
    const std::vector<CatalogEntry>& entries() const { return mEntries; }

    /// Loads the volume of an entry and its label map (a device thread calls this), reporting the
    /// progress of both as one load to `callbacks`. Throws LoadError.
    static LoadedSeries load(const CatalogEntry& entry, const LoadCallbacks& callbacks = {});

    /// The segments of a loaded entry's label map: segmentStatistics, named (and coloured) by the
    /// SEG's own segments or from its label table by readLabelNames. Throws std::invalid_argument
    /// for a table that no longer reads.
    static std::vector<SegmentStats> segments(const CatalogEntry& entry,
                                              const LoadedSeries& loaded);

private:
    std::vector<CatalogEntry> mEntries;
    std::map<std::string, std::size_t> mIndex;
};

}  // namespace vx::server
