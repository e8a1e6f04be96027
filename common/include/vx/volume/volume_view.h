#pragma once
/// @file volume_view.h
/// The trivially copyable view of a volume's voxels that kernels read by value (STYLE.md G3).

#include <cstdint>
#include <type_traits>

#include "vx/core/hostdev.h"

namespace vx {

template <class T>
struct VolumeView {
    const T* voxels = nullptr;  ///< x fastest, then y, then z
    int nx = 0, ny = 0, nz = 0;

    VX_HOSTDEV T at(int x, int y, int z) const {
        return voxels[(static_cast<std::int64_t>(z) * ny + y) * nx + x];
    }
    VX_HOSTDEV bool empty() const { return voxels == nullptr || nx <= 0 || ny <= 0 || nz <= 0; }
};

static_assert(std::is_trivially_copyable_v<VolumeView<std::int16_t>>);
static_assert(std::is_trivially_copyable_v<VolumeView<float>>);

}  // namespace vx
