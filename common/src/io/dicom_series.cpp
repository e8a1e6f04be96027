#include "vx/io/dicom_series.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <map>
#include <mutex>
#include <optional>
#include <sstream>

#include <dcmtk/config/osconfig.h>  // must come first
#include <dcmtk/dcmdata/dccodec.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcrledrg.h>
#include <dcmtk/dcmdata/dcxfer.h>
#include <dcmtk/dcmjpeg/djdecode.h>
#include <dcmtk/dcmjpls/djdecode.h>
#include <dcmtk/oflog/oflog.h>

namespace fs = std::filesystem;

namespace vx {
namespace {

/// Registers the decoders DCMTK ships (JPEG, JPEG-LS, RLE) once per process. DCMTK has no
/// JPEG 2000 codec; such files are reported as unsupported.
void registerDecoders() {
    static std::once_flag once;
    std::call_once(once, [] {
        // DCMTK logs parse problems itself; our errors carry the message instead.
        OFLog::configure(OFLogger::FATAL_LOG_LEVEL);
        DJDecoderRegistration::registerCodecs();
        DJLSDecoderRegistration::registerCodecs();
        DcmRLEDecoderRegistration::registerCodecs();
    });
}

struct SliceHeader {
    fs::path file;
    std::string seriesUid, modality, description;
    E_TransferSyntax xfer = EXS_Unknown;
    long rows = 0, cols = 0, bitsAllocated = 0, bitsStored = 0, pixelRepresentation = 0;
    long samplesPerPixel = 1, frames = 1;
    double rowSpacing = 0, colSpacing = 0;  // PixelSpacing[0] (between rows), [1] (between columns)
    Vec3d rowDir, colDir, position;
    double slope = 1, intercept = 0;
    bool hasOrientation = false, hasPosition = false, hasSpacing = false;
    double along = 0;  // position projected on the slice normal, mm
};

std::string str(const fs::path& p) { return p.string(); }

std::string xferDescription(E_TransferSyntax ts) {
    const DcmXfer x(ts);
    return std::string(x.getXferName()) + " (" + x.getXferID() + ")";
}

bool isJpeg2000(E_TransferSyntax ts) {
    return ts == EXS_JPEG2000LosslessOnly || ts == EXS_JPEG2000 ||
           ts == EXS_JPEG2000MulticomponentLosslessOnly || ts == EXS_JPEG2000Multicomponent;
}

/// Whether DCMTK, with the decoders registered above, can give us native pixels for `ts`.
bool decodable(E_TransferSyntax ts) {
    const DcmXfer x(ts);
    if (!x.isEncapsulated()) return true;
    return DcmCodecList::canChangeCoding(ts, EXS_LittleEndianExplicit);
}

std::string getString(DcmDataset* ds, const DcmTagKey& tag) {
    OFString v;
    if (ds->findAndGetOFStringArray(tag, v).good()) return std::string(v.c_str());
    return {};
}

bool getDoubles(DcmDataset* ds, const DcmTagKey& tag, double* out, int n) {
    for (int i = 0; i < n; ++i) {
        Float64 v = 0;
        if (ds->findAndGetFloat64(tag, v, static_cast<unsigned long>(i)).bad()) return false;
        if (!std::isfinite(v)) return false;
        out[i] = v;
    }
    return true;
}

long getLong(DcmDataset* ds, const DcmTagKey& tag, long fallback) {
    Uint16 u = 0;
    if (ds->findAndGetUint16(tag, u).good()) return u;
    Sint32 s = 0;
    if (ds->findAndGetSint32(tag, s).good()) return s;
    OFString v;
    if (ds->findAndGetOFString(tag, v).good() && !v.empty()) {
        try { return std::stol(v.c_str()); } catch (...) {}
    }
    return fallback;
}

/// Opens one file; throws LoadError if it is not DICOM or cannot be parsed (e.g. truncated).
void openFile(const fs::path& file, DcmFileFormat& ff) {
    const OFCondition c = ff.loadFile(file.c_str(), EXS_Unknown, EGL_noChange, DCM_MaxReadLength,
                                      ERM_autoDetect);
    if (c.bad())
        throw LoadError(str(file) + ": not a readable DICOM file (" + c.text() +
                        "); it may be truncated or not DICOM at all");
}

/// Reads one file's header. Returns nullopt for a well-formed DICOM object that is no image (a
/// structured report, a presentation state): such files sit in real series folders.
std::optional<SliceHeader> readHeader(const fs::path& file) {
    DcmFileFormat ff;
    openFile(file, ff);
    DcmDataset* ds = ff.getDataset();
    SliceHeader h;
    h.file = file;
    h.xfer = ds->getOriginalXfer();
    h.seriesUid = getString(ds, DCM_SeriesInstanceUID);
    h.modality = getString(ds, DCM_Modality);
    h.description = getString(ds, DCM_SeriesDescription);
    h.rows = getLong(ds, DCM_Rows, 0);
    h.cols = getLong(ds, DCM_Columns, 0);
    const bool hasPixels = ds->tagExists(DCM_PixelData);
    if (!hasPixels && h.rows <= 0 && ds->tagExists(DCM_SOPClassUID)) return std::nullopt;
    if (h.rows <= 0 || h.cols <= 0 || !hasPixels)
        throw LoadError(str(file) + ": not a DICOM image (no Rows, Columns or PixelData); it may "
                                    "be truncated or not an image at all");
    h.bitsAllocated = getLong(ds, DCM_BitsAllocated, 0);
    h.bitsStored = getLong(ds, DCM_BitsStored, h.bitsAllocated);
    h.pixelRepresentation = getLong(ds, DCM_PixelRepresentation, 0);
    h.samplesPerPixel = getLong(ds, DCM_SamplesPerPixel, 1);
    h.frames = getLong(ds, DCM_NumberOfFrames, 1);
    double iop[6], ipp[3], ps[2];
    h.hasOrientation = getDoubles(ds, DCM_ImageOrientationPatient, iop, 6);
    h.hasPosition = getDoubles(ds, DCM_ImagePositionPatient, ipp, 3);
    h.hasSpacing = getDoubles(ds, DCM_PixelSpacing, ps, 2);
    if (h.hasOrientation) {
        h.rowDir = {iop[0], iop[1], iop[2]};
        h.colDir = {iop[3], iop[4], iop[5]};
    }
    if (h.hasPosition) h.position = {ipp[0], ipp[1], ipp[2]};
    if (h.hasSpacing) {
        h.rowSpacing = ps[0];
        h.colSpacing = ps[1];
    }
    double v = 0;
    if (getDoubles(ds, DCM_RescaleSlope, &v, 1)) h.slope = v;
    if (getDoubles(ds, DCM_RescaleIntercept, &v, 1)) h.intercept = v;
    return h;
}

/// Checks everything about a series that can be checked from headers, sorts it, and returns the
/// slice step vector (mm per slice index) in `step`.
void validateAndSort(std::vector<SliceHeader>& s, const std::string& uid, Vec3d& step,
                     const LoadCallbacks& cb) {
    const std::string what = uid.empty() ? std::string("series (no SeriesInstanceUID)")
                                         : "series " + uid;
    for (const auto& h : s) {
        if (!decodable(h.xfer)) {
            if (isJpeg2000(h.xfer))
                throw LoadError(str(h.file) + ": unsupported transfer syntax JPEG 2000: " +
                                xferDescription(h.xfer) +
                                "; DCMTK has no JPEG 2000 decoder (transcode the series first, e.g. "
                                "with GDCM's gdcmconv --raw)");
            throw LoadError(str(h.file) + ": unsupported transfer syntax " + xferDescription(h.xfer));
        }
    }
    if (uid.empty())
        throw LoadError(str(s.front().file) + ": missing SeriesInstanceUID (" +
                        std::to_string(s.size()) + " files have none); cannot tell series apart");
    const SliceHeader& ref = s.front();
    for (const auto& h : s) {
        if (h.frames > 1)
            throw LoadError(str(h.file) + ": multi-frame images (" + std::to_string(h.frames) +
                            " frames) are not supported; give a folder of single-frame slices");
        if (h.samplesPerPixel != 1)
            throw LoadError(str(h.file) + ": SamplesPerPixel is " + std::to_string(h.samplesPerPixel) +
                            "; only greyscale images can be rendered as a volume");
        if (h.bitsAllocated != 8 && h.bitsAllocated != 16)
            throw LoadError(str(h.file) + ": BitsAllocated " + std::to_string(h.bitsAllocated) +
                            " is not supported (8 or 16)");
        if (h.bitsStored <= 0 || h.bitsStored > h.bitsAllocated)
            throw LoadError(str(h.file) + ": BitsStored " + std::to_string(h.bitsStored) +
                            " does not fit BitsAllocated " + std::to_string(h.bitsAllocated));
        if (!h.hasOrientation) throw LoadError(str(h.file) + ": missing ImageOrientationPatient");
        if (!h.hasPosition) throw LoadError(str(h.file) + ": missing ImagePositionPatient");
        if (!h.hasSpacing || h.rowSpacing <= 0 || h.colSpacing <= 0)
            throw LoadError(str(h.file) + ": missing or invalid PixelSpacing");
        if (!(std::isfinite(h.slope) && std::isfinite(h.intercept)) || h.slope == 0)
            throw LoadError(str(h.file) + ": invalid RescaleSlope/RescaleIntercept");
        if (h.rows != ref.rows || h.cols != ref.cols)
            throw LoadError(what + " mixes image sizes: " + str(ref.file) + " is " +
                            std::to_string(ref.cols) + "x" + std::to_string(ref.rows) + ", " +
                            str(h.file) + " is " + std::to_string(h.cols) + "x" + std::to_string(h.rows));
        if (length(h.rowDir - ref.rowDir) > 1e-4 || length(h.colDir - ref.colDir) > 1e-4)
            throw LoadError(what + " mixes orientations: ImageOrientationPatient of " + str(h.file) +
                            " differs from that of " + str(ref.file));
        if (std::abs(h.rowSpacing - ref.rowSpacing) > 1e-4 * ref.rowSpacing ||
            std::abs(h.colSpacing - ref.colSpacing) > 1e-4 * ref.colSpacing)
            throw LoadError(what + " mixes pixel spacings: " + str(h.file) + " and " + str(ref.file));
        if (h.bitsAllocated != ref.bitsAllocated || h.pixelRepresentation != ref.pixelRepresentation)
            throw LoadError(what + " mixes pixel formats: " + str(h.file) + " and " + str(ref.file));
    }
    const double rowLen = length(ref.rowDir), colLen = length(ref.colDir);
    if (std::abs(rowLen - 1) > 1e-3 || std::abs(colLen - 1) > 1e-3 ||
        std::abs(dot(ref.rowDir, ref.colDir)) > 1e-3)
        throw LoadError(str(ref.file) + ": ImageOrientationPatient is not two orthonormal vectors");
    if (s.size() < 2)
        throw LoadError(what + " has a single slice (" + str(ref.file) +
                        "); a volume needs at least two");

    const Vec3d normal = normalize(cross(normalize(ref.rowDir), normalize(ref.colDir)));
    for (auto& h : s) h.along = dot(h.position, normal);
    std::sort(s.begin(), s.end(), [](const SliceHeader& a, const SliceHeader& b) { return a.along < b.along; });

    std::vector<double> gaps(s.size() - 1);
    for (std::size_t i = 0; i + 1 < s.size(); ++i) {
        gaps[i] = s[i + 1].along - s[i].along;
        if (gaps[i] < 1e-3)
            throw LoadError(what + " has duplicated slices: " + str(s[i].file) + " and " +
                            str(s[i + 1].file) + " are both at " + std::to_string(s[i].along) +
                            " mm along the slice normal");
    }
    std::vector<double> sorted = gaps;
    std::nth_element(sorted.begin(), sorted.begin() + static_cast<long>(sorted.size() / 2), sorted.end());
    const double median = sorted[sorted.size() / 2];
    std::ostringstream bad;
    int badCount = 0;
    for (std::size_t i = 0; i < gaps.size(); ++i) {
        if (std::abs(gaps[i] - median) > 0.01 * median) {
            if (badCount < 5)
                bad << "\n  " << str(s[i].file) << " (" << s[i].along << " mm) -> " << str(s[i + 1].file)
                    << " (" << s[i + 1].along << " mm): " << gaps[i] << " mm";
            ++badCount;
        }
    }
    if (badCount > 0)
        throw LoadError(what + ": slice spacing varies by more than 1 % (typical " +
                        std::to_string(median) + " mm; missing or extra slices?) between " +
                        std::to_string(badCount) + " neighbour pair(s):" + bad.str());

    step = (s.back().position - s.front().position) / static_cast<double>(s.size() - 1);
    // Every slice must lie on the line the first and last define (else the series is not one grid).
    for (std::size_t i = 0; i < s.size(); ++i) {
        const Vec3d expect = s.front().position + step * static_cast<double>(i);
        if (length(s[i].position - expect) > 0.01 * median + 1e-3)
            throw LoadError(what + ": " + str(s[i].file) +
                            " lies off the line of the other slice positions by " +
                            std::to_string(length(s[i].position - expect)) + " mm");
    }
    const double shear = length(cross(step, normal)) / length(step);
    if (shear > 1e-3)
        cb.warn(what + ": slice positions are not along the slice normal (gantry tilt of " +
                std::to_string(std::asin(std::min(1.0, shear)) * 180.0 / 3.14159265358979) +
                " degrees); the sheared geometry is kept as it is");
}

/// Reads one slice's stored values as integers (sign-extended or masked to BitsStored).
void readPixels(const SliceHeader& h, std::vector<std::int32_t>& out) {
    DcmFileFormat ff;
    openFile(h.file, ff);
    DcmDataset* ds = ff.getDataset();
    if (DcmXfer(h.xfer).isEncapsulated()) {
        const OFCondition c = ds->chooseRepresentation(EXS_LittleEndianExplicit, nullptr);
        if (c.bad() || !ds->canWriteXfer(EXS_LittleEndianExplicit))
            throw LoadError(str(h.file) + ": cannot decode pixel data in " + xferDescription(h.xfer) +
                            " (" + c.text() + ")");
    }
    DcmElement* el = nullptr;
    if (ds->findAndGetElement(DCM_PixelData, el).bad() || el == nullptr)
        throw LoadError(str(h.file) + ": no PixelData");
    const std::size_t n = static_cast<std::size_t>(h.rows) * static_cast<std::size_t>(h.cols);
    out.resize(n);
    const int stored = static_cast<int>(h.bitsStored);
    const bool isSigned = h.pixelRepresentation == 1;
    const std::uint32_t mask = stored >= 32 ? 0xffffffffu : ((1u << stored) - 1u);
    auto convert = [&](std::uint32_t raw) -> std::int32_t {
        raw &= mask;
        if (isSigned && (raw & (1u << (stored - 1)))) return static_cast<std::int32_t>(raw) - (1 << stored);
        return static_cast<std::int32_t>(raw);
    };
    if (h.bitsAllocated == 16) {
        Uint16* p = nullptr;
        if (el->getUint16Array(p).bad() || p == nullptr || el->getLength() < n * 2)
            throw LoadError(str(h.file) + ": PixelData is shorter than " + std::to_string(h.cols) + "x" +
                            std::to_string(h.rows) + " 16-bit pixels (truncated file?)");
        for (std::size_t i = 0; i < n; ++i) out[i] = convert(p[i]);
    } else {
        Uint8* p = nullptr;
        if (el->getUint8Array(p).bad() || p == nullptr || el->getLength() < n)
            throw LoadError(str(h.file) + ": PixelData is shorter than " + std::to_string(h.cols) + "x" +
                            std::to_string(h.rows) + " 8-bit pixels (truncated file?)");
        for (std::size_t i = 0; i < n; ++i) out[i] = convert(p[i]);
    }
}

bool isIntegral(double v) { return std::abs(v - std::round(v)) < 1e-9; }

Volume buildVolume(std::vector<SliceHeader> s, const std::string& uid, const LoadCallbacks& cb) {
    Vec3d step;
    validateAndSort(s, uid, step, cb);
    const SliceHeader& ref = s.front();
    const int w = static_cast<int>(ref.cols), h = static_cast<int>(ref.rows);
    const int d = static_cast<int>(s.size());
    const std::size_t plane = static_cast<std::size_t>(w) * static_cast<std::size_t>(h);

    // Output type: CT is always int16 HU; other modalities keep their range in the narrowest type
    // that holds every rescaled value exactly.
    const bool isCt = ref.modality == "CT";
    bool integral = true;
    for (const auto& sl : s) integral = integral && isIntegral(sl.slope) && isIntegral(sl.intercept);

    std::vector<double> values(plane * static_cast<std::size_t>(d));
    std::vector<std::int32_t> raw;
    for (int z = 0; z < d; ++z) {
        cb.report(0.1 + 0.9 * z / d, "reading slice " + std::to_string(z + 1) + "/" + std::to_string(d));
        readPixels(s[static_cast<std::size_t>(z)], raw);
        const double slope = s[static_cast<std::size_t>(z)].slope, icpt = s[static_cast<std::size_t>(z)].intercept;
        double* dst = values.data() + plane * static_cast<std::size_t>(z);
        for (std::size_t i = 0; i < plane; ++i) dst[i] = raw[i] * slope + icpt;
    }
    const auto [lo, hi] = std::minmax_element(values.begin(), values.end());
    Volume vol;
    vol.dims = {w, h, d};
    if (isCt || (integral && *lo >= -32768 && *hi <= 32767)) {
        std::vector<std::int16_t> v(values.size());
        std::size_t clamped = 0;
        for (std::size_t i = 0; i < values.size(); ++i) {
            const double r = std::round(values[i]);
            const double c = std::clamp(r, -32768.0, 32767.0);
            clamped += (c != r);
            v[i] = static_cast<std::int16_t>(c);
        }
        if (clamped > 0)
            cb.warn("series " + uid + ": " + std::to_string(clamped) +
                    " voxels outside the int16 range were clamped to [-32768, 32767] HU");
        vol.setStorage(std::move(v));
    } else if (integral && *lo >= 0 && *hi <= 65535) {
        std::vector<std::uint16_t> v(values.size());
        for (std::size_t i = 0; i < values.size(); ++i) v[i] = static_cast<std::uint16_t>(std::round(values[i]));
        vol.setStorage(std::move(v));
    } else {
        std::vector<float> v(values.begin(), values.end());
        vol.setStorage(std::move(v));
    }

    // IndexToPatient: columns are the index axes in LPS mm. Index x runs along a row (the row
    // direction cosine, spaced by PixelSpacing[1]); y runs down the columns (PixelSpacing[0]).
    const Vec3d ax = ref.rowDir * ref.colSpacing, ay = ref.colDir * ref.rowSpacing;
    Mat4d m = Mat4d::identity();
    for (int r = 0; r < 3; ++r) {
        m.m[r][0] = ax[r];
        m.m[r][1] = ay[r];
        m.m[r][2] = step[r];
        m.m[r][3] = ref.position[r];
    }
    vol.indexToPatient = m;
    vol.spacing = {ref.colSpacing, ref.rowSpacing, length(step)};
    vol.modality = ref.modality;
    vol.seriesInstanceUid = uid;
    vol.id = uid;
    vol.description = ref.description;
    cb.report(1.0, "loaded series " + uid);
    return vol;
}

std::map<std::string, std::vector<SliceHeader>> scanHeaders(const fs::path& folder, const LoadCallbacks& cb) {
    registerDecoders();
    std::error_code ec;
    if (!fs::is_directory(folder, ec))
        throw LoadError(str(folder) + ": not a folder");
    std::vector<fs::path> files;
    for (auto it = fs::recursive_directory_iterator(folder, fs::directory_options::skip_permission_denied, ec);
         it != fs::recursive_directory_iterator(); it.increment(ec)) {
        if (ec) throw LoadError(str(folder) + ": cannot list the folder (" + ec.message() + ")");
        if (!it->is_regular_file()) continue;
        const std::string name = it->path().filename().string();
        // DICOMDIR indexes a media set; it holds no pixels. Hidden files are editor/OS litter.
        if (name == "DICOMDIR" || name.front() == '.') continue;
        files.push_back(it->path());
    }
    if (ec) throw LoadError(str(folder) + ": cannot list the folder (" + ec.message() + ")");
    if (files.empty()) throw LoadError(str(folder) + ": the folder holds no files (no DICOM series)");
    std::sort(files.begin(), files.end());
    std::map<std::string, std::vector<SliceHeader>> groups;
    for (std::size_t i = 0; i < files.size(); ++i) {
        if (i % 16 == 0)
            cb.report(0.1 * static_cast<double>(i) / static_cast<double>(files.size()),
                      "reading headers " + std::to_string(i + 1) + "/" + std::to_string(files.size()));
        std::optional<SliceHeader> h = readHeader(files[i]);
        if (!h) {
            cb.warn(str(files[i]) + ": a DICOM object without pixel data; skipped");
            continue;
        }
        groups[h->seriesUid].push_back(std::move(*h));
    }
    if (groups.empty()) throw LoadError(str(folder) + ": the folder holds no DICOM images");
    return groups;
}

}  // namespace

bool looksLikeDicomFile(const fs::path& file) {
    std::ifstream in(file, std::ios::binary);
    char buf[132] = {};
    in.read(buf, sizeof buf);
    return in.gcount() == 132 && std::string(buf + 128, 4) == "DICM";
}

std::vector<DicomSeriesEntry> scanDicomFolder(const fs::path& folder, const LoadCallbacks& cb) {
    std::vector<DicomSeriesEntry> out;
    for (auto& [uid, slices] : scanHeaders(folder, cb)) {
        DicomSeriesEntry e;
        e.seriesInstanceUid = uid;
        e.modality = slices.front().modality;
        e.description = slices.front().description;
        for (const auto& sl : slices) e.files.push_back(sl.file);
        out.push_back(std::move(e));
    }
    return out;
}

Volume loadDicomSeries(const DicomSeriesEntry& entry, const LoadCallbacks& cb) {
    registerDecoders();
    std::vector<SliceHeader> slices;
    const std::size_t n = entry.files.size();
    for (std::size_t i = 0; i < n; ++i) {
        // The headers take the first tenth of the load, as in scanHeaders.
        if (i % 16 == 0)
            cb.report(0.1 * static_cast<double>(i) / static_cast<double>(n),
                      "reading headers " + std::to_string(i + 1) + "/" + std::to_string(n));
        if (auto h = readHeader(entry.files[i])) slices.push_back(std::move(*h));
    }
    if (slices.empty()) throw LoadError("series " + entry.seriesInstanceUid + ": no images");
    return buildVolume(std::move(slices), entry.seriesInstanceUid, cb);
}

Volume loadDicomSeries(const fs::path& folder, const std::string& seriesInstanceUid, const LoadCallbacks& cb) {
    auto groups = scanHeaders(folder, cb);
    if (seriesInstanceUid.empty()) {
        if (groups.size() > 1) {
            std::string list;
            for (const auto& [uid, sl] : groups) list += "\n  " + uid + " (" + std::to_string(sl.size()) + " files)";
            throw LoadError(str(folder) + " holds " + std::to_string(groups.size()) +
                            " series; choose one by SeriesInstanceUID:" + list);
        }
        auto& [uid, slices] = *groups.begin();
        return buildVolume(std::move(slices), uid, cb);
    }
    auto it = groups.find(seriesInstanceUid);
    if (it == groups.end())
        throw LoadError(str(folder) + ": no series with SeriesInstanceUID " + seriesInstanceUid);
    return buildVolume(std::move(it->second), it->first, cb);
}

}  // namespace vx
