#include "vx/io/dicom_seg.h"

#include <dcmtk/config/osconfig.h>  // must come first among DCMTK's headers
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcsequen.h>
#include <dcmtk/dcmdata/dcuid.h>
#include <dcmtk/dcmfg/fgderimg.h>
#include <dcmtk/dcmfg/fgfracon.h>
#include <dcmtk/dcmfg/fgpixmsr.h>
#include <dcmtk/dcmfg/fgplanor.h>
#include <dcmtk/dcmfg/fgplanpo.h>
#include <dcmtk/dcmfg/fgseg.h>
#include <dcmtk/dcmiod/cielabutil.h>
#include <dcmtk/dcmiod/iodreferences.h>
#include <dcmtk/dcmseg/segdoc.h>
#include <dcmtk/dcmseg/segment.h>
#include <dcmtk/dcmseg/segutils.h>
#include <dcmtk/oflog/oflog.h>

#include <algorithm>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <sstream>

#include "vx/io/dicom_series.h"

namespace fs = std::filesystem;

namespace vx {

namespace {

/// The Tracking ID prefix that carries a label value through a SEG (segment numbers run 1, 2, …).
constexpr const char* kLabelTrackingPrefix = "voxcast label ";

void quietDcmtk() {
    // dcmseg logs every check it fails; our LoadError carries the reason instead.
    static std::once_flag once;
    std::call_once(once, [] { OFLog::configure(OFLogger::FATAL_LOG_LEVEL); });
}

std::string text(const OFCondition& c) {
    return c.text() ? std::string(c.text()) : std::string("unknown error");
}

std::string getString(DcmItem* item, const DcmTagKey& tag) {
    OFString v;
    if (item && item->findAndGetOFStringArray(tag, v).good()) return v.c_str();
    return {};
}

/// The grid's row and column directions, spacings and inverse, for checking frames against it.
struct GridFrame {
    Vec3d rowDir, colDir;
    double colSpacing = 0, rowSpacing = 0;  // along a row (index x), down a column (index y)
    Mat4d inv;
};

GridFrame gridFrame(const Volume& grid, const std::string& what) {
    GridFrame g;
    const Vec3d ax = column3(grid.indexToPatient, 0), ay = column3(grid.indexToPatient, 1);
    g.colSpacing = length(ax);
    g.rowSpacing = length(ay);
    g.rowDir = normalize(ax);
    g.colDir = normalize(ay);
    if (!invert(grid.indexToPatient, g.inv) || !(g.colSpacing > 0) || !(g.rowSpacing > 0))
        throw LoadError(what + ": the volume's IndexToPatient is singular");
    return g;
}

/// The slice index of an image position on the grid, or nullopt when it lies off the grid (by more
/// than 1 % of a voxel in the plane or between slices).
std::optional<int> sliceOf(const GridFrame& g, const Volume& grid, const Vec3d& position) {
    const Vec3d p = transformPoint(g.inv, position);
    const double k = std::round(p.z);
    if (std::abs(p.x) > 0.01 || std::abs(p.y) > 0.01 || std::abs(p.z - k) > 0.01)
        return std::nullopt;
    if (k < 0 || k >= grid.dims[2]) return std::nullopt;
    return int(k);
}

std::string vecText(const Vec3d& v) {
    std::ostringstream s;
    s << "(" << v.x << ", " << v.y << ", " << v.z << ")";
    return s.str();
}

template <class FG>
FG* functionalGroup(DcmSegmentation& seg, std::size_t frame, DcmFGTypes::E_FGType type) {
    OFBool perFrame = OFFalse;
    FGBase* g = seg.getFunctionalGroups().get(Uint32(frame), type, perFrame);
    return g && g->getType() == type ? static_cast<FG*>(g) : nullptr;
}

/// The series UIDs of the Referenced Series Sequence (Common Instance Reference module).
std::vector<std::string> referencedSeries(DcmItem* ds) {
    std::vector<std::string> referenced;
    DcmSequenceOfItems* refs = nullptr;
    if (ds->findAndGetSequence(DCM_ReferencedSeriesSequence, refs).good() && refs)
        for (unsigned long i = 0; i < refs->card(); ++i) {
            const std::string uid = getString(refs->getItem(i), DCM_SeriesInstanceUID);
            if (!uid.empty()) referenced.push_back(uid);
        }
    return referenced;
}

}  // namespace

bool isDicomSegFile(const fs::path& file) {
    std::error_code ec;
    if (!fs::is_regular_file(file, ec) || !looksLikeDicomFile(file)) return false;
    quietDcmtk();
    DcmFileFormat ff;
    // The SOP Class UID (0008,0016) comes before the SOP Instance UID: stop there.
    (void)ff.loadFileUntilTag(file.c_str(), EXS_Unknown, EGL_noChange, 4096, ERM_autoDetect,
                              DCM_SOPInstanceUID);
    return getString(ff.getDataset(), DCM_SOPClassUID) == kSegmentationStorageUid ||
           getString(ff.getMetaInfo(), DCM_MediaStorageSOPClassUID) == kSegmentationStorageUid;
}

std::vector<std::string> dicomSegReferencedSeries(const fs::path& file) {
    quietDcmtk();
    DcmFileFormat ff;
    // The Referenced Series Sequence (0008,1115) comes before the per-frame groups and the pixels.
    if (ff.loadFileUntilTag(file.c_str(), EXS_Unknown, EGL_noChange, 4096, ERM_autoDetect,
                            DCM_PerFrameFunctionalGroupsSequence)
            .bad())
        return {};
    return referencedSeries(ff.getDataset());
}

Volume loadDicomSeg(const fs::path& file, const Volume& grid, const LoadCallbacks& cb,
                    std::vector<LabelName>* names) {
    quietDcmtk();
    const std::string what = file.string();
    cb.report(0.0, "reading DICOM SEG " + file.filename().string());
    DcmFileFormat ff;
    OFCondition c =
        ff.loadFile(file.c_str(), EXS_Unknown, EGL_noChange, DCM_MaxReadLength, ERM_autoDetect);
    if (c.bad())
        throw LoadError(what + ": not a readable DICOM file (" + text(c) +
                        "); it may be truncated");
    DcmDataset* ds = ff.getDataset();
    const std::string sopClass = getString(ds, DCM_SOPClassUID);
    if (sopClass != kSegmentationStorageUid)
        throw LoadError(what + ": not a DICOM SEG (SOP Class UID '" + sopClass + "', not " +
                        kSegmentationStorageUid + ")");
    const std::string type = getString(ds, DCM_SegmentationType);
    if (type == "FRACTIONAL")
        throw LoadError(
            what +
            ": a FRACTIONAL SEG (probability or occupancy per voxel) is not supported; only "
            "BINARY SEGs become label maps");
    if (type != "BINARY")
        throw LoadError(what + ": Segmentation Type '" + type + "' is not supported (BINARY only)");

    // The source series, from the Referenced Series Sequence (Common Instance Reference module).
    const std::vector<std::string> referenced = referencedSeries(ds);
    if (!grid.seriesInstanceUid.empty() && !referenced.empty() &&
        std::find(referenced.begin(), referenced.end(), grid.seriesInstanceUid) ==
            referenced.end()) {
        std::string list;
        for (const std::string& r : referenced) list += (list.empty() ? "" : ", ") + r;
        throw LoadError(what + ": this SEG segments series " + list + ", not the volume's series " +
                        grid.seriesInstanceUid);
    }

    DcmSegmentation* raw = nullptr;
    c = DcmSegmentation::loadDataset(*ds, raw);
    std::unique_ptr<DcmSegmentation> seg(raw);
    if (c.bad() || !seg) throw LoadError(what + ": not a valid DICOM SEG (" + text(c) + ")");
    Uint16 rows = 0, cols = 0;
    ds->findAndGetUint16(DCM_Rows, rows);
    ds->findAndGetUint16(DCM_Columns, cols);
    if (int(cols) != grid.dims[0] || int(rows) != grid.dims[1])
        throw LoadError(what + ": frames of " + std::to_string(cols) + "x" + std::to_string(rows) +
                        " pixels, the volume's slices are " + std::to_string(grid.dims[0]) + "x" +
                        std::to_string(grid.dims[1]));

    // Labels: the segment numbers, or the label values Voxcast wrote on every segment.
    const std::size_t nSegments = seg->getNumberOfSegments();
    if (nSegments == 0) throw LoadError(what + ": the SEG has no segments");
    std::map<Uint16, int> labelOf;
    std::map<int, Uint16> segmentOfLabel;
    bool tracked = true;
    for (std::size_t n = 1; n <= nSegments; ++n) {
        DcmSegment* s = seg->getSegment(n);
        if (!s)
            throw LoadError(what + ": segment " + std::to_string(n) +
                            " is missing (segment numbers must run 1, 2, …)");
        OFString id;
        s->getTrackingID(id);
        const std::string t = id.c_str();
        int label = 0;
        if (t.rfind(kLabelTrackingPrefix, 0) == 0) {
            try {
                std::size_t used = 0;
                const std::string digits = t.substr(std::string(kLabelTrackingPrefix).size());
                label = std::stoi(digits, &used);
                if (used != digits.size()) label = 0;
            } catch (const std::exception&) {
                label = 0;
            }
        }
        if (label < 1 || label > 65535 || segmentOfLabel.count(label)) tracked = false;
        segmentOfLabel[label] = Uint16(n);
        labelOf[Uint16(n)] = label;
    }
    if (!tracked)
        for (auto& [n, label] : labelOf) label = int(n);
    int maxLabel = 0;
    for (const auto& [n, label] : labelOf) maxLabel = std::max(maxLabel, label);
    if (names) {
        names->clear();
        for (const auto& [n, label] : labelOf) {
            DcmSegment* s = seg->getSegment(n);
            LabelName ln;
            ln.label = label;
            OFString name;
            if (s->getSegmentLabel(name).good()) ln.name = name.c_str();
            Uint16 L = 0, A = 0, B = 0;
            if (s->getRecommendedDisplayCIELabValue(L, A, B).good()) {
                double r = 0, g = 0, b = 0;
                IODCIELabUtil::dicomLab2RGB(r, g, b, L, A, B);
                ln.hasColour = true;
                ln.colour = Vec3d{std::clamp(r, 0.0, 1.0), std::clamp(g, 0.0, 1.0),
                                  std::clamp(b, 0.0, 1.0)};
            }
            names->push_back(ln);
        }
    }

    // Frames onto slices, by Image Position (Patient); the later segment wins where two overlap.
    const GridFrame g = gridFrame(grid, what);
    const std::size_t nFrames = seg->getNumberOfFrames();
    struct Placed {
        std::size_t frame;
        Uint16 segment;
        int slice;
    };
    std::vector<Placed> placed;
    for (std::size_t f = 0; f < nFrames; ++f) {
        const std::string where = what + ": frame " + std::to_string(f + 1);
        auto* fgSeg = functionalGroup<FGSegmentation>(*seg, f, DcmFGTypes::EFG_SEGMENTATION);
        auto* fgPos = functionalGroup<FGPlanePosPatient>(*seg, f, DcmFGTypes::EFG_PLANEPOSPATIENT);
        auto* fgOri =
            functionalGroup<FGPlaneOrientationPatient>(*seg, f, DcmFGTypes::EFG_PLANEORIENTPATIENT);
        auto* fgPix = functionalGroup<FGPixelMeasures>(*seg, f, DcmFGTypes::EFG_PIXELMEASURES);
        Uint16 number = 0;
        if (!fgSeg || fgSeg->getReferencedSegmentNumber(number).bad() || !labelOf.count(number))
            throw LoadError(where +
                            " names no segment of the SEG (Segment Identification Sequence)");
        Float64 x = 0, y = 0, z = 0, rx = 0, ry = 0, rz = 0, cx = 0, cy = 0, cz = 0, ps0 = 0,
                ps1 = 0;
        if (!fgPos || fgPos->getImagePositionPatient(x, y, z).bad())
            throw LoadError(where + " has no Image Position (Patient) (Plane Position Sequence)");
        if (!fgOri || fgOri->getImageOrientationPatient(rx, ry, rz, cx, cy, cz).bad())
            throw LoadError(where +
                            " has no Image Orientation (Patient) (Plane Orientation Sequence)");
        if (!fgPix || fgPix->getPixelSpacing(ps0, 0).bad() || fgPix->getPixelSpacing(ps1, 1).bad())
            throw LoadError(where + " has no Pixel Spacing (Pixel Measures Sequence)");
        if (length(Vec3d{rx, ry, rz} - g.rowDir) > 1e-3 ||
            length(Vec3d{cx, cy, cz} - g.colDir) > 1e-3)
            throw LoadError(
                where +
                ": its orientation differs from the volume's (Image Orientation (Patient) " +
                vecText({rx, ry, rz}) + ", " + vecText({cx, cy, cz}) + ")");
        if (std::abs(ps0 - g.rowSpacing) > 0.01 * g.rowSpacing ||
            std::abs(ps1 - g.colSpacing) > 0.01 * g.colSpacing)
            throw LoadError(where + ": pixel spacing " + std::to_string(ps0) + "\\" +
                            std::to_string(ps1) + " mm differs from the volume's");
        const std::optional<int> k = sliceOf(g, grid, Vec3d{x, y, z});
        if (!k)
            throw LoadError(where + " lies at " + vecText({x, y, z}) +
                            " mm, on no slice of the volume's grid");
        placed.push_back({f, number, *k});
    }
    std::stable_sort(placed.begin(), placed.end(),
                     [](const Placed& a, const Placed& b) { return a.segment < b.segment; });

    const std::size_t plane = std::size_t(cols) * rows;
    std::vector<std::uint16_t> voxels(plane * std::size_t(grid.dims[2]), 0);
    std::uint64_t overlaps = 0;
    for (std::size_t i = 0; i < placed.size(); ++i) {
        if (i % 32 == 0)
            cb.report(0.1 + 0.9 * double(i) / double(placed.size()), "placing SEG frames");
        const Placed& p = placed[i];
        const DcmIODTypes::Frame* packed = seg->getFrame(p.frame);
        if (!packed || !packed->pixData ||
            packed->length < DcmSegUtils::getBytesForBinaryFrame(plane))
            throw LoadError(what + ": frame " + std::to_string(p.frame + 1) +
                            " has too few pixel data bytes (truncated?)");
        std::unique_ptr<DcmIODTypes::Frame> frame(
            DcmSegUtils::unpackBinaryFrame(packed, rows, cols));
        if (!frame || !frame->pixData || frame->length < plane)
            throw LoadError(what + ": frame " + std::to_string(p.frame + 1) +
                            " cannot be unpacked");
        const std::uint16_t label = std::uint16_t(labelOf[p.segment]);
        std::uint16_t* dst = voxels.data() + plane * std::size_t(p.slice);
        for (std::size_t j = 0; j < plane; ++j) {
            if (!frame->pixData[j]) continue;
            overlaps += dst[j] != 0 && dst[j] != label;
            dst[j] = label;
        }
    }
    if (overlaps > 0)
        cb.warn(what + ": " + std::to_string(overlaps) +
                " voxels belong to more than one segment; each takes the "
                "label of the later segment (the higher segment number)");

    Volume out;
    out.dims = grid.dims;
    out.spacing = grid.spacing;
    out.indexToPatient = grid.indexToPatient;
    out.description = getString(ds, DCM_SeriesDescription);
    if (maxLabel <= 255) {
        out.setStorage(std::vector<std::uint8_t>(voxels.begin(), voxels.end()));
    } else {
        out.setStorage(std::move(voxels));
    }
    cb.report(1.0, "read DICOM SEG with " + std::to_string(nSegments) + " segments");
    return out;
}

namespace {

/// What a SEG frame needs of the CT slice it segments.
struct SliceRef {
    std::string sopClass, sopInstance;
    std::array<std::string, 3> position;  // Image Position (Patient) as the CT wrote it
    bool present = false;
};

template <class T>
void forEachLabelVoxel(const std::vector<T>& v, const std::function<void(std::size_t, int)>& f) {
    for (std::size_t i = 0; i < v.size(); ++i)
        if (v[i] != 0) f(i, int(v[i]));
}

void check(const OFCondition& c, const std::string& what) {
    if (c.bad()) throw LoadError(what + " (" + text(c) + ")");
}

std::string number(double v) {
    std::ostringstream s;
    s.precision(10);
    s << v;
    return s.str();
}

}  // namespace

void saveDicomSeg(const Volume& labels, const fs::path& ctSeriesDir, const fs::path& out,
                  const std::vector<SegmentStats>& segments, const std::string& seriesInstanceUid,
                  const LoadCallbacks& cb) {
    quietDcmtk();
    const std::string what = out.string();
    if (labels.type() != ScalarType::UInt8 && labels.type() != ScalarType::UInt16)
        throw LoadError(what + ": a label map must be uint8 or uint16 to be written as a SEG");
    // The CT's slices, from their headers: each must sit on a slice of the label map's grid.
    const std::vector<DicomSeriesEntry> series = scanDicomFolder(ctSeriesDir, cb);
    const DicomSeriesEntry* entry = nullptr;
    for (const DicomSeriesEntry& e : series)
        if (seriesInstanceUid.empty() ? series.size() == 1
                                      : e.seriesInstanceUid == seriesInstanceUid)
            entry = &e;
    if (!entry)
        throw LoadError(ctSeriesDir.string() +
                        (seriesInstanceUid.empty()
                             ? ": holds " + std::to_string(series.size()) + " series; choose one"
                             : ": no series " + seriesInstanceUid));
    const GridFrame g = gridFrame(labels, ctSeriesDir.string());
    std::vector<SliceRef> slices(std::size_t(labels.dims[2]));
    for (const fs::path& f : entry->files) {
        DcmFileFormat ff;
        check(ff.loadFileUntilTag(f.c_str(), EXS_Unknown, EGL_noChange, 4096, ERM_autoDetect,
                                  DCM_PixelData),
              f.string() + ": not a readable DICOM file");
        DcmDataset* ds = ff.getDataset();
        Float64 p[3] = {0, 0, 0};
        for (int i = 0; i < 3; ++i)
            check(ds->findAndGetFloat64(DCM_ImagePositionPatient, p[i], unsigned(i)),
                  f.string() + ": no Image Position (Patient)");
        const std::optional<int> k = sliceOf(g, labels, Vec3d{p[0], p[1], p[2]});
        if (!k || slices[std::size_t(*k)].present)
            throw LoadError(
                f.string() +
                ": this CT slice lies on no slice of the label map's grid (or on one taken "
                "twice); the label map must be on the CT's grid");
        SliceRef& s = slices[std::size_t(*k)];
        s.sopClass = getString(ds, DCM_SOPClassUID);
        s.sopInstance = getString(ds, DCM_SOPInstanceUID);
        for (int i = 0; i < 3; ++i) {
            OFString v;
            check(ds->findAndGetOFString(DCM_ImagePositionPatient, v, unsigned(i)),
                  f.string() + ": Image Position (Patient)");
            s.position[std::size_t(i)] = v.c_str();
        }
        if (s.sopClass.empty() || s.sopInstance.empty())
            throw LoadError(f.string() +
                            ": the CT slice has no SOP Class or Instance UID to reference");
        if (getString(ds, DCM_Rows) != std::to_string(labels.dims[1]) ||
            getString(ds, DCM_Columns) != std::to_string(labels.dims[0]))
            throw LoadError(f.string() + ": its size differs from the label map's slices");
        s.present = true;
    }
    for (std::size_t k = 0; k < slices.size(); ++k)
        if (!slices[k].present)
            throw LoadError(ctSeriesDir.string() + ": no CT slice for slice " + std::to_string(k) +
                            " of the label map");

    // Which labels lie on which slices.
    const std::size_t plane = std::size_t(labels.dims[0]) * std::size_t(labels.dims[1]);
    std::map<int, std::vector<bool>> onSlice;
    std::visit(
        [&](const auto& v) {
            using T = typename std::decay_t<decltype(v)>::value_type;
            if constexpr (std::is_same_v<T, std::uint8_t> || std::is_same_v<T, std::uint16_t>)
                forEachLabelVoxel(v, [&](std::size_t i, int label) {
                    auto& s = onSlice[label];
                    if (s.empty()) s.resize(slices.size(), false);
                    s[i / plane] = true;
                });
        },
        labels.storage());
    if (onSlice.empty())
        throw LoadError(what + ": the label map holds no segment (every voxel is 0)");
    if (onSlice.size() > 65535) throw LoadError(what + ": more segments than a SEG can hold");

    IODGeneralEquipmentModule::EquipmentInfo equipment("Voxcast", "voxcast seg-export", "0",
                                                       "0.1.0");
    ContentIdentificationMacro content("1", "SEGMENTATION", "Label map exported by Voxcast",
                                       "Voxcast");
    DcmSegmentation* raw = nullptr;
    check(DcmSegmentation::createBinarySegmentation(raw, Uint16(labels.dims[1]),
                                                    Uint16(labels.dims[0]), equipment, content),
          what + ": cannot create the SEG");
    std::unique_ptr<DcmSegmentation> seg(raw);
    // Patient, study and frame of reference are the CT's: the SEG belongs to its study.
    check(seg->importFromSourceImage(entry->files.front().c_str(), OFTrue),
          what + ": cannot take over patient and study from " + entry->files.front().string());
    OFString frameOfReference;
    if (seg->getFrameOfReference().getFrameOfReferenceUID(frameOfReference).bad() ||
        frameOfReference.empty()) {
        // A SEG needs one (dcmseg insists); CT images carry it as Type 1, so this is a malformed
        // CT.
        char uid[100];
        seg->getFrameOfReference().setFrameOfReferenceUID(
            dcmGenerateUniqueIdentifier(uid, SITE_INSTANCE_UID_ROOT));
        cb.warn(ctSeriesDir.string() +
                ": the CT has no Frame of Reference UID; the SEG gets a new one");
    }
    seg->getSeries().setSeriesDescription("Segmentation (Voxcast)");
    seg->getSeries().setSeriesNumber("99");

    FGPixelMeasures measures;
    check(measures.setPixelSpacing((number(g.rowSpacing) + "\\" + number(g.colSpacing)).c_str()),
          what + ": pixel spacing");
    const double step = length(column3(labels.indexToPatient, 2));
    check(measures.setSliceThickness(number(step).c_str()), what + ": slice thickness");
    check(measures.setSpacingBetweenSlices(number(step).c_str()), what + ": slice spacing");
    FGPlaneOrientationPatient orientation;
    check(orientation.setImageOrientationPatient(
              number(g.rowDir.x).c_str(), number(g.rowDir.y).c_str(), number(g.rowDir.z).c_str(),
              number(g.colDir.x).c_str(), number(g.colDir.y).c_str(), number(g.colDir.z).c_str()),
          what + ": orientation");
    check(seg->addForAllFrames(measures), what + ": pixel measures");
    check(seg->addForAllFrames(orientation), what + ": plane orientation");

    // One segment per label, ascending; its label value rides in the Tracking ID.
    std::map<int, Uint16> numberOf;
    for (const auto& [label, unused] : onSlice) {
        std::string name = "label " + std::to_string(label);
        Vec3d colour = labelColour(label);
        for (const SegmentStats& s : segments)
            if (s.label == label) name = s.name, colour = s.colour;
        DcmSegment* segment = nullptr;
        // Generic codes (SCT 85756007 Tissue): a label map carries no anatomy codes.
        const CodeSequenceMacro category("85756007", "SCT", "Tissue"),
            type("85756007", "SCT", "Tissue");
        check(DcmSegment::create(segment, name.substr(0, 64).c_str(), category, type,
                                 DcmSegTypes::SAT_AUTOMATIC, "Voxcast"),
              what + ": segment " + name);
        std::unique_ptr<DcmSegment> owned(segment);
        double L = 0, A = 0, B = 0;
        IODCIELabUtil::rgb2DicomLab(L, A, B, std::clamp(colour.x, 0.0, 1.0),
                                    std::clamp(colour.y, 0.0, 1.0), std::clamp(colour.z, 0.0, 1.0));
        check(segment->setRecommendedDisplayCIELabValue(
                  Uint16(std::lround(L)), Uint16(std::lround(A)), Uint16(std::lround(B))),
              what + ": colour of " + name);
        char uid[100];
        check(segment->setTrackingID((kLabelTrackingPrefix + std::to_string(label)).c_str()),
              what + ": tracking id");
        check(segment->setTrackingUID(dcmGenerateUniqueIdentifier(uid, SITE_INSTANCE_UID_ROOT)),
              what + ": tracking uid");
        Uint16 n = 0;
        check(seg->addSegment(segment, n), what + ": cannot add segment " + name);
        owned.release();  // the SEG owns it now
        numberOf[label] = n;
    }

    // Frames: one per segment and slice that holds it, referencing that CT slice.
    std::vector<Uint8> mask(plane);
    std::size_t done = 0;
    for (const auto& [label, present] : onSlice) {
        cb.report(double(done++) / double(onSlice.size()),
                  "writing SEG frames of label " + std::to_string(label));
        for (std::size_t k = 0; k < slices.size(); ++k) {
            if (!present[k]) continue;
            std::visit(
                [&](const auto& v) {
                    for (std::size_t i = 0; i < plane; ++i)
                        mask[i] = Uint8(int(v[k * plane + i]) == label);
                },
                labels.storage());
            FGPlanePosPatient position;
            check(position.setImagePositionPatient(slices[k].position[0].c_str(),
                                                   slices[k].position[1].c_str(),
                                                   slices[k].position[2].c_str()),
                  what + ": image position");
            FGFrameContent frameContent;
            check(frameContent.setDimensionIndexValues(numberOf[label], 0),
                  what + ": dimension index");
            check(frameContent.setDimensionIndexValues(Uint32(k + 1), 1),
                  what + ": dimension index");
            FGSegmentation segmentation;
            check(segmentation.setReferencedSegmentNumber(numberOf[label]),
                  what + ": segment number");
            ImageSOPInstanceReferenceMacro source;
            check(source.setReferencedSOPClassUID(slices[k].sopClass.c_str()),
                  what + ": source image");
            check(source.setReferencedSOPInstanceUID(slices[k].sopInstance.c_str()),
                  what + ": source image");
            std::unique_ptr<FGDerivationImage> derivation(DcmSegmentation::createDerivationImageFG(
                OFVector<ImageSOPInstanceReferenceMacro>(1, source),
                "Label map exported by Voxcast"));
            if (!derivation)
                throw LoadError(what + ": cannot reference CT slice " + slices[k].sopInstance);
            OFVector<FGBase*> perFrame;
            perFrame.push_back(&position);
            perFrame.push_back(&frameContent);
            perFrame.push_back(&segmentation);
            perFrame.push_back(derivation.get());
            check(seg->addFrame(mask.data(), numberOf[label], perFrame),
                  what + ": cannot add a frame of label " + std::to_string(label));
        }
    }
    IODMultiframeDimensionModule& dims = seg->getDimensions();
    char org[100];
    dcmGenerateUniqueIdentifier(org, SITE_INSTANCE_UID_ROOT);
    check(dims.addDimensionIndex(DCM_ReferencedSegmentNumber, org,
                                 DCM_SegmentIdentificationSequence, "Segment"),
          what + ": dimensions");
    check(dims.addDimensionIndex(DCM_ImagePositionPatient, org, DCM_PlanePositionSequence,
                                 "Position"),
          what + ": dimensions");
    // The Referenced Series Sequence: every CT slice this SEG was derived from.
    IODReferences references;
    OFVector<OFString> files;
    for (const fs::path& f : entry->files) files.push_back(f.c_str());
    if (references.addFromFiles(files, IODReference::LEVEL_STUDY) != files.size())
        throw LoadError(what + ": cannot reference every slice of the CT series");
    OFString study;
    seg->getStudy().getStudyInstanceUID(study);
    seg->getCommonInstanceReference().addReferences(references, study);
    check(seg->saveFile(out.c_str(), EXS_LittleEndianExplicit), what + ": cannot write the SEG");
    cb.report(
        1.0, "wrote " + std::to_string(onSlice.size()) + " segments to " + out.filename().string());
}

}  // namespace vx
