#pragma once
/// @file volume.h
/// The host-side volume model: a scalar grid with its geometry in DICOM patient space, and a label
/// volume on the same grid. Kernels never see these: they read the POD views of volume_view.h.

#include <array>
#include <cstddef>
#include <cstdint>
#include <span>
#include <string>
#include <variant>
#include <vector>

#include "vx/core/math.h"
#include "vx/volume/volume_view.h"

namespace vx {

/// The voxel types a volume can hold. CT is always Int16 (Hounsfield units); other modalities keep
/// their stored range in the narrowest type that holds it exactly.
enum class ScalarType { UInt8, Int16, UInt16, Float32 };

const char* toString(ScalarType t);
std::size_t byteSize(ScalarType t);

/// Typed voxel storage, x fastest, then y, then z.
using VoxelStorage = std::variant<std::vector<std::uint8_t>, std::vector<std::int16_t>,
                                  std::vector<std::uint16_t>, std::vector<float>>;

/// A scalar volume.
/// @warning Volume space is continuous voxel index space with voxel centres at integers; the sampled
/// box is [0, w−1] × [0, h−1] × [0, d−1] (DESIGN.md §3). `indexToPatient` maps it to DICOM patient
/// space (LPS, millimetres); its columns are the index axes scaled by the spacing.
class Volume {
public:
    Volume() = default;
    /// Allocates a zero-filled volume.
    Volume(std::array<int, 3> dims, ScalarType type);

    std::array<int, 3> dims{0, 0, 0};
    /// Distance between neighbouring voxel centres along each index axis, mm.
    Vec3d spacing{1, 1, 1};
    Mat4d indexToPatient = Mat4d::identity();
    /// DICOM modality ("CT", "MR", …), or "" when the file format does not say.
    std::string modality;
    /// DICOM SeriesInstanceUID; empty for NRRD/NIfTI.
    std::string seriesInstanceUid;
    /// Catalog id: the SeriesInstanceUID for DICOM, a content hash for NRRD/NIfTI files.
    std::string id;
    std::string description;

    ScalarType type() const;
    std::size_t voxelCount() const;
    std::size_t sizeBytes() const { return voxelCount() * byteSize(type()); }
    /// [min, max] of the voxel values, in output units (HU for CT). Computed lazily and cached;
    /// call invalidateRange() after writing voxels.
    std::array<double, 2> valueRange() const;
    void invalidateRange() { mRangeValid = false; }

    /// Value at an integer voxel, as double (any type).
    double at(int x, int y, int z) const;

    template <class T> std::vector<T>& voxels() { return std::get<std::vector<T>>(mVoxels); }
    template <class T> const std::vector<T>& voxels() const { return std::get<std::vector<T>>(mVoxels); }
    const VoxelStorage& storage() const { return mVoxels; }
    void setStorage(VoxelStorage s);

    /// The POD view kernels read. Throws if T is not the stored type.
    template <class T> VolumeView<T> view() const {
        const auto& v = voxels<T>();
        return VolumeView<T>{v.data(), dims[0], dims[1], dims[2]};
    }

private:
    VoxelStorage mVoxels;
    mutable std::array<double, 2> mRange{0, 0};
    mutable bool mRangeValid = false;
};

/// Whether two grids match: same dims, and IndexToPatient equal within `toleranceMm` at every corner.
bool sameGrid(const Volume& a, const Volume& b, double toleranceMm = 1e-3);

}  // namespace vx
