// NRRD through teem's nrrd library (DESIGN.md: a maintained reader, not a hand-written parser).
#include <cmath>
#include <cstdlib>
#include <memory>

#include <teem/nrrd.h>

#include "vx/io/volume_io.h"

namespace fs = std::filesystem;

namespace vx {
namespace {

struct NrrdDeleter {
    void operator()(Nrrd* n) const { nrrdNuke(n); }
};

std::string takeBiffError() {
    char* err = biffGetDone(NRRD);
    std::string s = err ? err : "unknown teem error";
    std::free(err);
    while (!s.empty() && (s.back() == '\n' || s.back() == ' ')) s.pop_back();
    return s;
}

/// Sign flips that take a NRRD space's axes to LPS.
bool spaceToLps(int space, Vec3d& flip) {
    switch (space) {
        case nrrdSpaceLeftPosteriorSuperior:
        case nrrdSpaceScannerXYZ: flip = {1, 1, 1}; return true;  // teem: scanner-xyz ≡ LPS
        case nrrdSpaceRightAnteriorSuperior: flip = {-1, -1, 1}; return true;
        case nrrdSpaceLeftAnteriorSuperior: flip = {1, -1, 1}; return true;
        default: return false;
    }
}

template <class Src>
VoxelStorage convertVoxels(const Src* p, std::size_t n, bool& lossy) {
    lossy = false;
    if constexpr (std::is_same_v<Src, std::uint8_t> || std::is_same_v<Src, std::int16_t> ||
                  std::is_same_v<Src, std::uint16_t> || std::is_same_v<Src, float>) {
        return std::vector<Src>(p, p + n);
    } else {
        // Wider or narrower types: keep integers in int16 when they fit, else float32.
        bool fitsInt16 = true;
        for (std::size_t i = 0; i < n && fitsInt16; ++i) {
            const double v = static_cast<double>(p[i]);
            fitsInt16 = v == std::floor(v) && v >= -32768 && v <= 32767;
        }
        if (fitsInt16) {
            std::vector<std::int16_t> out(n);
            for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<std::int16_t>(p[i]);
            return out;
        }
        std::vector<float> out(n);
        for (std::size_t i = 0; i < n; ++i) {
            out[i] = static_cast<float>(p[i]);
            lossy = lossy || static_cast<double>(out[i]) != static_cast<double>(p[i]);
        }
        return out;
    }
}

}  // namespace

Volume loadNrrd(const fs::path& file, const LoadCallbacks& cb) {
    cb.report(0.0, "reading " + file.filename().string());
    std::unique_ptr<Nrrd, NrrdDeleter> nrrd(nrrdNew());
    if (nrrdLoad(nrrd.get(), file.c_str(), nullptr))
        throw LoadError(file.string() + ": cannot read NRRD: " + takeBiffError());
    Nrrd* n = nrrd.get();
    if (n->dim != 3)
        throw LoadError(file.string() + ": NRRD has " + std::to_string(n->dim) +
                        " axes; only 3-D scalar volumes are supported");
    std::array<int, 3> dims{};
    for (int i = 0; i < 3; ++i) {
        if (n->axis[i].size == 0 || n->axis[i].size > (1u << 20))
            throw LoadError(file.string() + ": NRRD axis " + std::to_string(i) + " has size " +
                            std::to_string(n->axis[i].size));
        dims[i] = static_cast<int>(n->axis[i].size);
    }
    const std::size_t count = static_cast<std::size_t>(dims[0]) * dims[1] * dims[2];
    bool lossy = false;
    VoxelStorage storage;
    switch (n->type) {
        case nrrdTypeChar: storage = convertVoxels(static_cast<const std::int8_t*>(n->data), count, lossy); break;
        case nrrdTypeUChar: storage = convertVoxels(static_cast<const std::uint8_t*>(n->data), count, lossy); break;
        case nrrdTypeShort: storage = convertVoxels(static_cast<const std::int16_t*>(n->data), count, lossy); break;
        case nrrdTypeUShort: storage = convertVoxels(static_cast<const std::uint16_t*>(n->data), count, lossy); break;
        case nrrdTypeInt: storage = convertVoxels(static_cast<const std::int32_t*>(n->data), count, lossy); break;
        case nrrdTypeUInt: storage = convertVoxels(static_cast<const std::uint32_t*>(n->data), count, lossy); break;
        case nrrdTypeFloat: storage = convertVoxels(static_cast<const float*>(n->data), count, lossy); break;
        case nrrdTypeDouble: storage = convertVoxels(static_cast<const double*>(n->data), count, lossy); break;
        default:
            throw LoadError(file.string() + ": NRRD voxel type " + airEnumStr(nrrdType, n->type) +
                            " is not supported");
    }
    if (lossy) cb.warn(file.string() + ": voxel values rounded to float32");

    Volume vol;
    vol.dims = dims;
    vol.setStorage(std::move(storage));
    Mat4d m = Mat4d::identity();
    Vec3d flip;
    const bool hasDirections = n->spaceDim == 3 && !std::isnan(n->axis[0].spaceDirection[0]);
    if (hasDirections) {
        if (!spaceToLps(n->space, flip)) {
            cb.warn(file.string() + ": NRRD space '" + (n->space ? airEnumStr(nrrdSpace, n->space) : "unnamed") +
                    "' is not an anatomical space; taken as LPS");
            flip = {1, 1, 1};
        }
        for (int c = 0; c < 3; ++c)
            for (int r = 0; r < 3; ++r) {
                const double v = n->axis[c].spaceDirection[r];
                if (!std::isfinite(v)) throw LoadError(file.string() + ": NRRD space directions are not finite");
                m.m[r][c] = flip[r] * v;
            }
        for (int r = 0; r < 3; ++r) {
            const double o = std::isnan(n->spaceOrigin[r]) ? 0.0 : n->spaceOrigin[r];
            m.m[r][3] = flip[r] * o;
        }
    } else {
        for (int c = 0; c < 3; ++c) {
            const double s = n->axis[c].spacing;
            m.m[c][c] = (std::isfinite(s) && s > 0) ? s : 1.0;
        }
        cb.warn(file.string() + ": NRRD has no space directions; axes taken as L, P, S with its spacings");
    }
    vol.indexToPatient = m;
    for (int c = 0; c < 3; ++c) vol.spacing[c] = length(column3(m, c));
    if (vol.spacing.x <= 0 || vol.spacing.y <= 0 || vol.spacing.z <= 0)
        throw LoadError(file.string() + ": NRRD has a zero-length space direction");
    Mat4d inv;
    if (!invert(m, inv)) throw LoadError(file.string() + ": NRRD space directions are degenerate");
    if (char* modality = nrrdKeyValueGet(n, "modality")) {
        vol.modality = modality;
        std::free(modality);
    }
    if (n->content) vol.description = n->content;
    vol.id = fileContentId(file, "nrrd");
    cb.report(1.0, "loaded " + file.filename().string());
    return vol;
}

void saveNrrd(const Volume& volume, const fs::path& file) {
    int type = nrrdTypeUnknown;
    const void* data = nullptr;
    std::visit(
        [&](const auto& v) {
            using T = typename std::decay_t<decltype(v)>::value_type;
            data = v.data();
            if constexpr (std::is_same_v<T, std::uint8_t>) type = nrrdTypeUChar;
            else if constexpr (std::is_same_v<T, std::int16_t>) type = nrrdTypeShort;
            else if constexpr (std::is_same_v<T, std::uint16_t>) type = nrrdTypeUShort;
            else type = nrrdTypeFloat;
        },
        volume.storage());
    Nrrd* n = nrrdNew();
    auto fail = [&](const std::string& what) {
        const std::string err = takeBiffError();
        nrrdNix(n);
        throw LoadError(file.string() + ": cannot write NRRD (" + what + "): " + err);
    };
    if (nrrdWrap_va(n, const_cast<void*>(data), type, 3, static_cast<size_t>(volume.dims[0]),
                    static_cast<size_t>(volume.dims[1]), static_cast<size_t>(volume.dims[2])))
        fail("wrap");
    if (nrrdSpaceSet(n, nrrdSpaceLeftPosteriorSuperior)) fail("space");
    double origin[NRRD_SPACE_DIM_MAX] = {};
    double dirs[3][NRRD_SPACE_DIM_MAX] = {};
    for (int r = 0; r < 3; ++r) {
        origin[r] = volume.indexToPatient.m[r][3];
        for (int c = 0; c < 3; ++c) dirs[c][r] = volume.indexToPatient.m[r][c];
    }
    if (nrrdSpaceOriginSet(n, origin)) fail("origin");
    nrrdAxisInfoSet_va(n, nrrdAxisInfoSpaceDirection, dirs[0], dirs[1], dirs[2]);
    const int kinds[3] = {nrrdKindDomain, nrrdKindDomain, nrrdKindDomain};
    nrrdAxisInfoSet_nva(n, nrrdAxisInfoKind, kinds);
    if (!volume.modality.empty()) nrrdKeyValueAdd(n, "modality", volume.modality.c_str());
    if (!volume.description.empty()) n->content = airStrdup(volume.description.c_str());
    NrrdIoState* nio = nrrdIoStateNew();
    if (nrrdEncodingGzip->available()) nio->encoding = nrrdEncodingGzip;
    const int rc = nrrdSave(file.c_str(), n, nio);
    nrrdIoStateNix(nio);
    if (rc) fail("save");
    nrrdNix(n);  // the voxels belong to `volume`
}

}  // namespace vx
