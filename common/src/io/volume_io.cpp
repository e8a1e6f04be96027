#include "vx/io/volume_io.h"

#include <fstream>

#include "vx/io/dicom_seg.h"
#include "vx/io/dicom_series.h"

namespace fs = std::filesystem;

namespace vx {

namespace {
bool endsWith(const std::string& s, const std::string& suffix) {
    return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}
}  // namespace

VolumeFormat detectFormat(const fs::path& path) {
    std::error_code ec;
    if (!fs::exists(path, ec)) throw LoadError(path.string() + ": no such file or folder");
    if (fs::is_directory(path, ec)) return VolumeFormat::DicomFolder;
    std::ifstream in(path, std::ios::binary);
    char head[352] = {};
    in.read(head, sizeof head);
    const auto got = in.gcount();
    if (got >= 4 && std::string(head, 4) == "NRRD") return VolumeFormat::Nrrd;
    // NIfTI-1 ("n+1\0" at 344) or NIfTI-2 ("n+2\0" at 4) single-file headers.
    if (got >= 348 && std::string(head + 344, 3) == "n+1") return VolumeFormat::Nifti;
    if (got >= 8 && std::string(head + 4, 3) == "n+2") return VolumeFormat::Nifti;
    const std::string name = path.filename().string();
    if (endsWith(name, ".nrrd") || endsWith(name, ".nhdr")) return VolumeFormat::Nrrd;
    if (endsWith(name, ".nii") || endsWith(name, ".nii.gz")) return VolumeFormat::Nifti;
    if (isDicomSegFile(path))
        throw LoadError(path.string() + ": a DICOM SEG (segmentation) is a label map, not a volume; give it "
                                        "as the label map of its CT series (render --labels)");
    if (looksLikeDicomFile(path))
        throw LoadError(path.string() + ": a single DICOM file; give the folder of its series");
    throw LoadError(path.string() + ": not a DICOM folder, NRRD or NIfTI file");
}

std::vector<Volume> loadVolumes(const fs::path& path, const LoadCallbacks& cb) {
    std::vector<Volume> out;
    switch (detectFormat(path)) {
        case VolumeFormat::DicomFolder:
            for (const auto& entry : scanDicomFolder(path, cb)) out.push_back(loadDicomSeries(entry, cb));
            break;
        case VolumeFormat::Nrrd: out.push_back(loadNrrd(path, cb)); break;
        case VolumeFormat::Nifti: out.push_back(loadNifti(path, cb)); break;
    }
    return out;
}

Volume loadVolume(const fs::path& path, const std::string& seriesInstanceUid, const LoadCallbacks& cb) {
    const VolumeFormat f = detectFormat(path);
    if (f == VolumeFormat::DicomFolder) return loadDicomSeries(path, seriesInstanceUid, cb);
    if (!seriesInstanceUid.empty())
        throw LoadError(path.string() + ": a series UID was given, but this is not a DICOM folder");
    return f == VolumeFormat::Nrrd ? loadNrrd(path, cb) : loadNifti(path, cb);
}

Volume loadLabelMap(const fs::path& file, const Volume& grid, const LoadCallbacks& cb, std::vector<LabelName>* names) {
    if (names) names->clear();
    std::error_code ec;
    if (fs::is_regular_file(file, ec) && isDicomSegFile(file)) return loadDicomSeg(file, grid, cb, names);
    const VolumeFormat f = detectFormat(file);
    if (f == VolumeFormat::DicomFolder)
        throw LoadError(file.string() + ": label maps are read from NRRD or NIfTI files or a DICOM SEG file");
    Volume labels = f == VolumeFormat::Nrrd ? loadNrrd(file, cb) : loadNifti(file, cb);
    if (labels.type() != ScalarType::UInt8 && labels.type() != ScalarType::UInt16) {
        // Label maps are often stored as int16 or float; accept them when every value is a label.
        const auto r = labels.valueRange();
        bool integral = true;
        std::visit([&](const auto& v) { for (auto x : v) integral = integral && double(x) == double(std::int64_t(x)); },
                   labels.storage());
        if (!integral || r[0] < 0 || r[1] > 65535)
            throw LoadError(file.string() + ": a label map must hold integer labels 0…65535 (found " +
                            toString(labels.type()) + " values " + std::to_string(r[0]) + "…" +
                            std::to_string(r[1]) + ")");
        std::vector<std::uint16_t> v(labels.voxelCount());
        std::size_t i = 0;
        std::visit([&](const auto& src) { for (auto x : src) v[i++] = static_cast<std::uint16_t>(x); },
                   labels.storage());
        labels.setStorage(std::move(v));
    }
    if (labels.dims != grid.dims)
        throw LoadError(file.string() + ": label map is " + std::to_string(labels.dims[0]) + "x" +
                        std::to_string(labels.dims[1]) + "x" + std::to_string(labels.dims[2]) +
                        ", the volume " + std::to_string(grid.dims[0]) + "x" + std::to_string(grid.dims[1]) +
                        "x" + std::to_string(grid.dims[2]));
    if (!sameGrid(labels, grid, 0.01 * std::min({grid.spacing.x, grid.spacing.y, grid.spacing.z})))
        throw LoadError(file.string() + ": label map is not on the volume's grid (its IndexToPatient "
                                        "differs by more than 1 % of a voxel)");
    return labels;
}

std::string fileContentId(const fs::path& file, const char* prefix) {
    std::ifstream in(file, std::ios::binary);
    if (!in) throw LoadError(file.string() + ": cannot open");
    std::uint64_t h = 1469598103934665603ull;  // FNV-1a 64 offset basis
    std::vector<char> buf(1 << 20);
    while (in) {
        in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
        const auto n = in.gcount();
        for (std::streamsize i = 0; i < n; ++i) {
            h ^= static_cast<unsigned char>(buf[static_cast<std::size_t>(i)]);
            h *= 1099511628211ull;
        }
    }
    char hex[17];
    std::snprintf(hex, sizeof hex, "%016llx", static_cast<unsigned long long>(h));
    return std::string(prefix) + ":" + hex;
}

}  // namespace vx
