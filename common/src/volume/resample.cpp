#include "vx/volume/resample.h"

#include <cmath>
#include <stdexcept>
#include <string>

namespace vx {

Volume resampleTrilinear(const Volume& src, const std::array<int, 3>& dims) {
    for (int a = 0; a < 3; ++a)
        if (dims[a] < 1 || (dims[a] == 1 && src.dims[a] != 1) || dims[a] > 8192)
            throw std::invalid_argument("resample: dimension " + std::to_string(dims[a]) + " is out of range");
    Volume out(dims, src.type());
    // scale[a]: source index per destination index along axis a.
    double scale[3];
    for (int a = 0; a < 3; ++a) scale[a] = dims[a] > 1 ? double(src.dims[a] - 1) / double(dims[a] - 1) : 0.0;
    std::visit(
        [&](const auto& in) {
            using T = typename std::decay_t<decltype(in)>::value_type;
            auto& dst = out.voxels<T>();
            const int sw = src.dims[0], sh = src.dims[1], sd = src.dims[2];
            auto at = [&](int x, int y, int z) {
                return double(in[(static_cast<std::size_t>(z) * sh + y) * sw + x]);
            };
            for (int z = 0; z < dims[2]; ++z) {
                const double fz = z * scale[2];
                const int z0 = std::min(static_cast<int>(fz), sd - 1), z1 = std::min(z0 + 1, sd - 1);
                const double tz = fz - z0;
                for (int y = 0; y < dims[1]; ++y) {
                    const double fy = y * scale[1];
                    const int y0 = std::min(static_cast<int>(fy), sh - 1), y1 = std::min(y0 + 1, sh - 1);
                    const double ty = fy - y0;
                    for (int x = 0; x < dims[0]; ++x) {
                        const double fx = x * scale[0];
                        const int x0 = std::min(static_cast<int>(fx), sw - 1), x1 = std::min(x0 + 1, sw - 1);
                        const double tx = fx - x0;
                        const double c00 = at(x0, y0, z0) * (1 - tx) + at(x1, y0, z0) * tx;
                        const double c10 = at(x0, y1, z0) * (1 - tx) + at(x1, y1, z0) * tx;
                        const double c01 = at(x0, y0, z1) * (1 - tx) + at(x1, y0, z1) * tx;
                        const double c11 = at(x0, y1, z1) * (1 - tx) + at(x1, y1, z1) * tx;
                        const double v = (c00 * (1 - ty) + c10 * ty) * (1 - tz) + (c01 * (1 - ty) + c11 * ty) * tz;
                        T& d = dst[(static_cast<std::size_t>(z) * dims[1] + y) * dims[0] + x];
                        if constexpr (std::is_floating_point_v<T>) d = static_cast<T>(v);
                        else d = static_cast<T>(std::lround(v));
                    }
                }
            }
        },
        src.storage());
    out.indexToPatient = src.indexToPatient;
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r) out.indexToPatient.m[r][a] *= scale[a] > 0 ? scale[a] : 1.0;
    for (int a = 0; a < 3; ++a) out.spacing[a] = length(column3(out.indexToPatient, a));
    out.modality = src.modality;
    out.seriesInstanceUid = src.seriesInstanceUid;
    out.description = src.description;
    out.id = src.id + "@" + std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" + std::to_string(dims[2]);
    out.invalidateRange();
    return out;
}

std::array<int, 3> dimsForSpacing(const Volume& v, double spacingMm) {
    if (!(spacingMm > 0) || !std::isfinite(spacingMm)) throw std::invalid_argument("resample: spacing must be positive");
    std::array<int, 3> d{};
    for (int a = 0; a < 3; ++a) {
        const double extent = (v.dims[a] - 1) * v.spacing[a];
        d[a] = v.dims[a] == 1 ? 1 : std::max(2, static_cast<int>(std::lround(extent / spacingMm)) + 1);
    }
    return d;
}

}  // namespace vx
