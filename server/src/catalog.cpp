#include "catalog.h"

#include <dcmtk/config/osconfig.h>  // must come first
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/oflog/oflog.h>

#include <algorithm>

#include "vx/io/dicom_seg.h"
#include "vx/io/volume_info.h"
#include "vx/io/volume_io.h"

namespace fs = std::filesystem;

namespace vx::server {

namespace {

bool endsWith(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

bool isVolumeFileName(const std::string& name) {
    return endsWith(name, ".nrrd") || endsWith(name, ".nhdr") || endsWith(name, ".nii") ||
           endsWith(name, ".nii.gz");
}

struct DicomHeader {
    std::string uid, modality, description;
};

/// The series tags of a DICOM file, reading no pixel data.
bool readDicomHeader(const fs::path& file, DicomHeader& h) {
    DcmFileFormat ff;
    if (ff.loadFileUntilTag(file.c_str(), EXS_Unknown, EGL_noChange, 4096, ERM_autoDetect,
                            DCM_PixelData)
            .bad())
        return false;
    DcmDataset* ds = ff.getDataset();
    OFString v;
    if (ds->findAndGetOFString(DCM_SeriesInstanceUID, v).good()) h.uid = v.c_str();
    if (ds->findAndGetOFString(DCM_Modality, v).good()) h.modality = v.c_str();
    if (ds->findAndGetOFString(DCM_SeriesDescription, v).good()) h.description = v.c_str();
    return true;
}

/// A label grid of `e`'s geometry (its dims, IndexToPatient and series), for checking a label map.
Volume labelGridOf(const CatalogEntry& e) {
    Volume grid(e.dims, ScalarType::UInt8);
    grid.indexToPatient = e.indexToPatient;
    grid.seriesInstanceUid = e.seriesInstanceUid;
    return grid;
}

/// `file` (`map` as it loaded against labelGridOf(e)) becomes `e`'s label map.
void attachLabelMap(CatalogEntry& e, const fs::path& file, const Volume& map) {
    e.labelFile = file;
    e.labelVoxels = std::uint64_t(e.dims[0]) * std::uint64_t(e.dims[1]) * std::uint64_t(e.dims[2]);
    e.labelBytes = map.sizeBytes();
}

void fillFromVolume(CatalogEntry& e, const Volume& v) {
    e.dims = v.dims;
    e.spacing = v.spacing;
    e.indexToPatient = v.indexToPatient;
    e.valueRange = v.valueRange();
    e.histogram = valueHistogram(v, e.valueRange[0], e.valueRange[1]);
    e.scalarType = v.type();
    e.voxelBytes = v.sizeBytes();
    if (e.modality.empty()) e.modality = v.modality;
    if (e.description.empty()) e.description = v.description;
}

}  // namespace

Catalog Catalog::scan(const fs::path& root, const std::function<void(const std::string&)>& log) {
    Catalog cat;
    // Reading headers only makes DCMTK warn for every file that it stopped at the pixel data.
    OFLog::configure(OFLogger::ERROR_LOG_LEVEL);
    std::error_code ec;
    if (!fs::is_directory(root, ec))
        throw std::invalid_argument("--data " + root.string() + ": not a folder");
    std::map<std::string, DicomSeriesEntry> dicom;
    std::map<std::string, fs::path> dicomFolder;  // the common folder of each series' first file
    std::vector<fs::path> volumeFiles, labelFiles, segFiles;
    for (auto it = fs::recursive_directory_iterator(
             root, fs::directory_options::follow_directory_symlink | fs::directory_options::skip_permission_denied, ec);
         it != fs::recursive_directory_iterator(); it.increment(ec)) {
        if (ec) break;
        if (!it->is_regular_file(ec)) continue;
        const fs::path& p = it->path();
        const std::string name = p.filename().string();
        if (name.empty() || name.front() == '.' || name == "DICOMDIR") continue;
        if (isVolumeFileName(name)) {
            (name.find("label") != std::string::npos ? labelFiles : volumeFiles).push_back(p);
            continue;
        }
        if (!looksLikeDicomFile(p)) continue;
        DicomHeader h;
        if (!readDicomHeader(p, h)) continue;
        if (h.uid.empty()) {
            log("catalog: " + p.string() + ": DICOM file without a SeriesInstanceUID; skipped");
            continue;
        }
        if (h.modality == "SEG") {  // a segmentation: a label map of another series, not a series
            segFiles.push_back(p);
            continue;
        }
        auto& e = dicom[h.uid];
        if (e.files.empty()) {
            e.seriesInstanceUid = h.uid;
            e.modality = h.modality;
            e.description = h.description;
            dicomFolder[h.uid] = p.parent_path();
        }
        e.files.push_back(p);
    }
    if (ec) log("catalog: " + root.string() + ": listing stopped early (" + ec.message() + ")");

    auto add = [&](CatalogEntry e) {
        if (cat.mIndex.count(e.id)) {
            log("catalog: " + e.id + " appears twice; the copy at " +
                (e.dicom ? dicomFolder[e.id].string() : e.file.string()) + " is ignored");
            return;
        }
        cat.mIndex[e.id] = cat.mEntries.size();
        cat.mEntries.push_back(std::move(e));
    };
    std::vector<std::pair<std::size_t, fs::path>> folders;  // entry index, folder (label matching)
    for (auto& [uid, entry] : dicom) {
        std::sort(entry.files.begin(), entry.files.end());
        CatalogEntry e;
        e.id = uid;
        e.seriesInstanceUid = uid;
        e.modality = entry.modality;
        e.description = entry.description;
        e.dicom = true;
        e.dicomEntry = entry;
        try {
            fillFromVolume(e, loadDicomSeries(entry));
        } catch (const std::exception& err) {
            log("catalog: series " + uid + " skipped: " + err.what());
            continue;
        }
        folders.emplace_back(cat.mEntries.size(), dicomFolder[uid]);
        log("catalog: DICOM " + uid + " " + std::to_string(e.dims[0]) + "x" +
            std::to_string(e.dims[1]) + "x" + std::to_string(e.dims[2]) + " " + e.modality +
            " (" + std::to_string(entry.files.size()) + " files)");
        add(std::move(e));
    }
    std::sort(volumeFiles.begin(), volumeFiles.end());
    for (const fs::path& f : volumeFiles) {
        CatalogEntry e;
        e.file = f;
        try {
            const Volume v = loadVolume(f);
            e.id = v.id;
            fillFromVolume(e, v);
        } catch (const std::exception& err) {
            log("catalog: " + f.string() + " skipped: " + err.what());
            continue;
        }
        folders.emplace_back(cat.mEntries.size(), f.parent_path());
        log("catalog: " + e.id + " " + std::to_string(e.dims[0]) + "x" + std::to_string(e.dims[1]) +
            "x" + std::to_string(e.dims[2]) + " from " + f.filename().string());
        add(std::move(e));
    }
    // A DICOM SEG belongs to the DICOM series it references (loadDicomSeg checks the reference and
    // the grid), wherever the two lie under the root.
    std::sort(segFiles.begin(), segFiles.end());
    for (const fs::path& sf : segFiles) {
        const std::vector<std::string> refs = dicomSegReferencedSeries(sf);
        CatalogEntry* target = nullptr;
        for (CatalogEntry& e : cat.mEntries)
            if (e.dicom && std::find(refs.begin(), refs.end(), e.seriesInstanceUid) != refs.end())
                target = &e;
        if (target == nullptr) {
            log("catalog: DICOM SEG " + sf.string() +
                " ignored: it references no DICOM series of the catalog");
            continue;
        }
        if (!target->labelFile.empty()) {
            log("catalog: DICOM SEG " + sf.string() + " ignored: " + target->id +
                " has the segmentation " + target->labelFile.filename().string() + " already");
            continue;
        }
        Volume map;
        try {
            map = loadDicomSeg(sf, labelGridOf(*target));
        } catch (const std::exception& err) {
            log(std::string("catalog: DICOM SEG ignored: ") + err.what());
            continue;
        }
        attachLabelMap(*target, sf, map);
        log("catalog: " + target->id + " has the segmentation " + sf.filename().string() +
            " (DICOM SEG)");
    }
    // A label map belongs to a volume of its folder (or below it) on the same grid.
    for (const fs::path& lf : labelFiles) {
        const fs::path dir = lf.parent_path();
        bool attached = false;
        for (auto& [idx, folder] : folders) {
            CatalogEntry& e = cat.mEntries[idx];
            const std::string f = folder.string(), d = dir.string();
            if (!e.labelFile.empty() || f.compare(0, d.size(), d) != 0) continue;
            Volume map;
            try {
                map = loadLabelMap(lf, labelGridOf(e));
            } catch (const std::exception&) {
                continue;
            }
            attachLabelMap(e, lf, map);
            std::string table = "no label table";
            for (const char* csvName : {"labels.csv", "label_names.csv"}) {
                if (!fs::is_regular_file(dir / csvName)) continue;
                try {
                    std::vector<SegmentStats> none;  // reads the whole table, so a bad one is known now
                    readLabelNames(dir / csvName, none);
                    e.labelTable = dir / csvName;
                    table = "names from " + std::string(csvName);
                } catch (const std::exception& err) {
                    table = std::string("its label table is ignored: ") + err.what();
                }
                break;
            }
            log("catalog: " + e.id + " has the label map " + lf.filename().string() + " (" + table + ")");
            attached = true;
            break;
        }
        if (!attached)
            log("catalog: label map " + lf.string() +
                " matches the grid of no volume without one; ignored");
    }
    log("catalog: " + std::to_string(cat.mEntries.size()) + " series under " + root.string());
    return cat;
}

const CatalogEntry* Catalog::find(const std::string& id) const {
    const auto it = mIndex.find(id);
    return it == mIndex.end() ? nullptr : &mEntries[it->second];
}

LoadedSeries Catalog::load(const CatalogEntry& e, const LoadCallbacks& callbacks) {
    // The label map is small beside the volume (1 byte a voxel, gzip): the last 5 % of the load.
    const double volumeShare = e.labelFile.empty() ? 1.0 : 0.95;
    LoadCallbacks volumeCallbacks = callbacks;
    if (callbacks.progress)
        volumeCallbacks.progress = [&](double f, const std::string& stage) { callbacks.progress(f * volumeShare, stage); };
    LoadedSeries out;
    out.volume = e.dicom ? loadDicomSeries(e.dicomEntry, volumeCallbacks) : loadVolume(e.file, "", volumeCallbacks);
    if (!e.labelFile.empty()) {
        LoadCallbacks labelCallbacks = callbacks;
        if (callbacks.progress) {
            callbacks.progress(volumeShare, "reading the label map " + e.labelFile.filename().string());
            labelCallbacks.progress = [&](double f, const std::string& stage) {
                callbacks.progress(volumeShare + f * (1.0 - volumeShare), stage);
            };
        }
        out.labels = loadLabelMap(e.labelFile, out.volume, labelCallbacks, &out.labelNames);
    }
    return out;
}

std::vector<SegmentStats> Catalog::segments(const CatalogEntry& e, const LoadedSeries& loaded) {
    std::vector<SegmentStats> stats = segmentStatistics(*loaded.labels);
    applyLabelNames(loaded.labelNames, stats);
    if (!e.labelTable.empty()) readLabelNames(e.labelTable, stats);
    return stats;
}

}  // namespace vx::server
