#include "gradient_volume.h"

#include <algorithm>

#include "vx/core/thread_pool.h"

namespace vx {

CpuGradientVolume::CpuGradientVolume(const VolumeView<std::int16_t>& v, ThreadPool* pool)
    : nx(v.nx), ny(v.ny), nz(v.nz) {
    mData.resize(std::size_t(nx) * std::size_t(ny) * std::size_t(nz) * 4);
    const std::int64_t sy = nx, sz = std::int64_t(nx) * ny;
    auto slice = [&](int z) {
        const int zm = std::max(z - 1, 0), zp = std::min(z + 1, nz - 1);
        for (int y = 0; y < ny; ++y) {
            const int ym = std::max(y - 1, 0), yp = std::min(y + 1, ny - 1);
            const std::int16_t* row = v.voxels + std::int64_t(z) * sz + std::int64_t(y) * sy;
            const std::int16_t* rowYm = v.voxels + std::int64_t(z) * sz + std::int64_t(ym) * sy;
            const std::int16_t* rowYp = v.voxels + std::int64_t(z) * sz + std::int64_t(yp) * sy;
            const std::int16_t* rowZm = v.voxels + std::int64_t(zm) * sz + std::int64_t(y) * sy;
            const std::int16_t* rowZp = v.voxels + std::int64_t(zp) * sz + std::int64_t(y) * sy;
            std::int16_t* out = mData.data() + 4 * (std::int64_t(z) * sz + std::int64_t(y) * sy);
            for (int x = 0; x < nx; ++x) {
                const int xm = std::max(x - 1, 0), xp = std::min(x + 1, nx - 1);
                // |D| ≤ max − min ≤ 32767 (fits()), so the int16 narrowing is exact.
                out[4 * x + 0] = static_cast<std::int16_t>(int(row[xp]) - int(row[xm]));
                out[4 * x + 1] = static_cast<std::int16_t>(int(rowYp[x]) - int(rowYm[x]));
                out[4 * x + 2] = static_cast<std::int16_t>(int(rowZp[x]) - int(rowZm[x]));
                out[4 * x + 3] = row[x];
            }
        }
    };
    if (pool) {
        pool->parallelFor(nz, slice);
    } else {
        for (int z = 0; z < nz; ++z) slice(z);
    }
}

}  // namespace vx
