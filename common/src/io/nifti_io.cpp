// NIfTI-1 and NIfTI-2 (.nii, .nii.gz) through nifticlib's nifti2 reader.
#include <cmath>
#include <memory>

#include <nifti2_io.h>

#include "vx/io/volume_io.h"

namespace fs = std::filesystem;

namespace vx {
namespace {

struct NiftiDeleter {
    void operator()(nifti_image* n) const { nifti_image_free(n); }
};

template <class Src>
VoxelStorage scaledVoxels(const Src* p, std::size_t n, double slope, double inter) {
    const bool identity = slope == 1.0 && inter == 0.0;
    if constexpr (std::is_same_v<Src, std::uint8_t> || std::is_same_v<Src, std::int16_t> ||
                  std::is_same_v<Src, std::uint16_t>) {
        if (identity) return std::vector<Src>(p, p + n);
    }
    // Integral scaled values that fit int16 stay integers (CT in HU), otherwise float32.
    bool fitsInt16 = true;
    for (std::size_t i = 0; i < n && fitsInt16; ++i) {
        const double v = static_cast<double>(p[i]) * slope + inter;
        fitsInt16 = v == std::floor(v) && v >= -32768 && v <= 32767;
    }
    if (fitsInt16) {
        std::vector<std::int16_t> out(n);
        for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<std::int16_t>(static_cast<double>(p[i]) * slope + inter);
        return out;
    }
    std::vector<float> out(n);
    for (std::size_t i = 0; i < n; ++i) out[i] = static_cast<float>(static_cast<double>(p[i]) * slope + inter);
    return out;
}

}  // namespace

Volume loadNifti(const fs::path& file, const LoadCallbacks& cb) {
    cb.report(0.0, "reading " + file.filename().string());
    nifti_set_debug_level(0);  // errors are reported by us, with the file name
    std::unique_ptr<nifti_image, NiftiDeleter> nim(nifti_image_read(file.c_str(), 1));
    if (!nim || !nim->data)
        throw LoadError(file.string() + ": cannot read NIfTI (not a NIfTI-1/2 file, or truncated)");
    const nifti_image* n = nim.get();
    if (n->ndim > 3 && n->nt * n->nu * n->nv * n->nw > 1)
        throw LoadError(file.string() + ": NIfTI has " + std::to_string(n->ndim) +
                        " dimensions with more than one volume (a time series?); only 3-D volumes are supported");
    std::array<int, 3> dims{};
    const int64_t sizes[3] = {n->nx, n->ny, n->ndim >= 3 ? n->nz : 1};
    for (int i = 0; i < 3; ++i) {
        if (sizes[i] <= 0 || sizes[i] > (1 << 20))
            throw LoadError(file.string() + ": NIfTI axis " + std::to_string(i) + " has size " + std::to_string(sizes[i]));
        dims[i] = static_cast<int>(sizes[i]);
    }
    const std::size_t count = static_cast<std::size_t>(dims[0]) * dims[1] * dims[2];
    double slope = n->scl_slope, inter = n->scl_inter;
    if (!std::isfinite(slope) || slope == 0.0) { slope = 1.0; inter = 0.0; }  // NIfTI: 0 means "no scaling"
    if (!std::isfinite(inter)) inter = 0.0;
    VoxelStorage storage;
    switch (n->datatype) {
        case DT_UINT8: storage = scaledVoxels(static_cast<const std::uint8_t*>(n->data), count, slope, inter); break;
        case DT_INT8: storage = scaledVoxels(static_cast<const std::int8_t*>(n->data), count, slope, inter); break;
        case DT_INT16: storage = scaledVoxels(static_cast<const std::int16_t*>(n->data), count, slope, inter); break;
        case DT_UINT16: storage = scaledVoxels(static_cast<const std::uint16_t*>(n->data), count, slope, inter); break;
        case DT_INT32: storage = scaledVoxels(static_cast<const std::int32_t*>(n->data), count, slope, inter); break;
        case DT_UINT32: storage = scaledVoxels(static_cast<const std::uint32_t*>(n->data), count, slope, inter); break;
        case DT_FLOAT32: storage = scaledVoxels(static_cast<const float*>(n->data), count, slope, inter); break;
        case DT_FLOAT64: storage = scaledVoxels(static_cast<const double*>(n->data), count, slope, inter); break;
        default:
            throw LoadError(file.string() + ": NIfTI datatype " + nifti_datatype_string(n->datatype) +
                            " is not supported (scalar volumes only)");
    }
    Volume vol;
    vol.dims = dims;
    vol.setStorage(std::move(storage));

    // NIfTI world coordinates are RAS; LPS negates x and y. sform wins over qform (NIfTI-1 rule for
    // "method 3" over "method 2"); neither gives only the spacings (method 1), with a warning.
    const nifti_dmat44* a = nullptr;
    if (n->sform_code > 0) a = &n->sto_xyz;
    else if (n->qform_code > 0) a = &n->qto_xyz;
    Mat4d m = Mat4d::identity();
    if (a) {
        for (int r = 0; r < 3; ++r)
            for (int c = 0; c < 4; ++c) {
                const double v = a->m[r][c];
                if (!std::isfinite(v)) throw LoadError(file.string() + ": NIfTI orientation is not finite");
                m.m[r][c] = (r < 2 ? -1.0 : 1.0) * v;
            }
    } else {
        const double d[3] = {n->dx, n->dy, n->dz};
        for (int c = 0; c < 3; ++c) m.m[c][c] = (std::isfinite(d[c]) && d[c] > 0) ? d[c] : 1.0;
        cb.warn(file.string() + ": NIfTI has neither sform nor qform; axes taken as L, P, S with its pixdim");
    }
    // Millimetres: convert other spatial units (NIfTI xyz_units) so IndexToPatient is always mm.
    const double unit = n->xyz_units == NIFTI_UNITS_METER ? 1000.0 : (n->xyz_units == NIFTI_UNITS_MICRON ? 1e-3 : 1.0);
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) m.m[r][c] *= unit;
    Mat4d inv;
    if (!invert(m, inv)) throw LoadError(file.string() + ": NIfTI orientation matrix is singular");
    vol.indexToPatient = m;
    for (int c = 0; c < 3; ++c) vol.spacing[c] = length(column3(m, c));
    vol.description = n->descrip;
    vol.id = fileContentId(file, "nifti");
    cb.report(1.0, "loaded " + file.filename().string());
    return vol;
}

}  // namespace vx
