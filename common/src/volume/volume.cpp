#include "vx/volume/volume.h"

#include <algorithm>
#include <limits>
#include <stdexcept>

namespace vx {

const char* toString(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8: return "uint8";
        case ScalarType::Int16: return "int16";
        case ScalarType::UInt16: return "uint16";
        case ScalarType::Float32: return "float32";
    }
    return "?";
}

std::size_t byteSize(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8: return 1;
        case ScalarType::Int16:
        case ScalarType::UInt16: return 2;
        case ScalarType::Float32: return 4;
    }
    return 0;
}

Volume::Volume(std::array<int, 3> d, ScalarType type) : dims(d) {
    for (int n : d)
        if (n <= 0) throw std::invalid_argument("volume dimensions must be positive");
    const std::size_t n = static_cast<std::size_t>(d[0]) * static_cast<std::size_t>(d[1]) *
                          static_cast<std::size_t>(d[2]);
    switch (type) {
        case ScalarType::UInt8: mVoxels = std::vector<std::uint8_t>(n); break;
        case ScalarType::Int16: mVoxels = std::vector<std::int16_t>(n); break;
        case ScalarType::UInt16: mVoxels = std::vector<std::uint16_t>(n); break;
        case ScalarType::Float32: mVoxels = std::vector<float>(n); break;
    }
}

ScalarType Volume::type() const {
    return static_cast<ScalarType>(mVoxels.index());  // variant order matches the enum
}

std::size_t Volume::voxelCount() const {
    return std::visit([](const auto& v) { return v.size(); }, mVoxels);
}

void Volume::setStorage(VoxelStorage s) {
    const std::size_t n = std::visit([](const auto& v) { return v.size(); }, s);
    const std::size_t expected = static_cast<std::size_t>(dims[0]) * static_cast<std::size_t>(dims[1]) *
                                 static_cast<std::size_t>(dims[2]);
    if (n != expected) throw std::invalid_argument("voxel count does not match the dimensions");
    mVoxels = std::move(s);
    mRangeValid = false;
}

std::array<double, 2> Volume::valueRange() const {
    if (!mRangeValid) {
        mRange = std::visit(
            [](const auto& v) -> std::array<double, 2> {
                if (v.empty()) return {0, 0};
                const auto [lo, hi] = std::minmax_element(v.begin(), v.end());
                return {static_cast<double>(*lo), static_cast<double>(*hi)};
            },
            mVoxels);
        mRangeValid = true;
    }
    return mRange;
}

double Volume::at(int x, int y, int z) const {
    const std::size_t i = (static_cast<std::size_t>(z) * static_cast<std::size_t>(dims[1]) +
                           static_cast<std::size_t>(y)) * static_cast<std::size_t>(dims[0]) +
                          static_cast<std::size_t>(x);
    return std::visit([i](const auto& v) { return static_cast<double>(v.at(i)); }, mVoxels);
}

bool sameGrid(const Volume& a, const Volume& b, double toleranceMm) {
    if (a.dims != b.dims) return false;
    for (int corner = 0; corner < 8; ++corner) {
        const Vec3d p{(corner & 1) ? a.dims[0] - 1.0 : 0.0, (corner & 2) ? a.dims[1] - 1.0 : 0.0,
                      (corner & 4) ? a.dims[2] - 1.0 : 0.0};
        if (length(transformPoint(a.indexToPatient, p) - transformPoint(b.indexToPatient, p)) > toleranceMm)
            return false;
    }
    return true;
}

}  // namespace vx
