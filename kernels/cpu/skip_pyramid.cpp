#include "skip_pyramid.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace vx {

namespace {

int bricksAlong(int n, int b) { return std::max(1, (n - 1 + b - 1) / b); }

template <class T>
void buildFromVoxels(const VolumeView<T>& v, SkipPyramid::Level& lv, ThreadPool& pool) {
    const int b = lv.brickSize;
    const int nb[3] = {lv.bricks[0], lv.bricks[1], lv.bricks[2]};
    pool.parallelFor(nb[2], [&](int bz) {
        // Brick k covers [k·B, (k+1)·B]; its apron adds one voxel on each side.
        const int z0 = std::max(0, bz * b - 1), z1 = std::min(v.nz - 1, (bz + 1) * b + 1);
        for (int by = 0; by < nb[1]; ++by) {
            const int y0 = std::max(0, by * b - 1), y1 = std::min(v.ny - 1, (by + 1) * b + 1);
            for (int bx = 0; bx < nb[0]; ++bx) {
                const int x0 = std::max(0, bx * b - 1), x1 = std::min(v.nx - 1, (bx + 1) * b + 1);
                T mn = v.at(x0, y0, z0), mx = mn;
                for (int z = z0; z <= z1; ++z) {
                    for (int y = y0; y <= y1; ++y) {
                        const T* row = v.voxels + (std::int64_t(z) * v.ny + y) * v.nx;
                        for (int x = x0; x <= x1; ++x) {
                            mn = std::min(mn, row[x]);
                            mx = std::max(mx, row[x]);
                        }
                    }
                }
                const std::size_t i = std::size_t((bz * nb[1] + by) * nb[0] + bx);
                lv.minMax[2 * i] = float(mn);
                lv.minMax[2 * i + 1] = float(mx);
            }
        }
    });
}

// A coarse brick of k·B covers exactly k fine bricks per axis, and the union of their aproned
// ranges is its own aproned range.
void buildFromFiner(const SkipPyramid::Level& fine, int k, SkipPyramid::Level& lv) {
    for (int bz = 0; bz < lv.bricks[2]; ++bz) {
        for (int by = 0; by < lv.bricks[1]; ++by) {
            for (int bx = 0; bx < lv.bricks[0]; ++bx) {
                float mn = std::numeric_limits<float>::max(), mx = -mn;
                for (int z = bz * k; z < std::min((bz + 1) * k, fine.bricks[2]); ++z) {
                    for (int y = by * k; y < std::min((by + 1) * k, fine.bricks[1]); ++y) {
                        for (int x = bx * k; x < std::min((bx + 1) * k, fine.bricks[0]); ++x) {
                            const std::size_t f =
                                std::size_t((z * fine.bricks[1] + y) * fine.bricks[0] + x);
                            mn = std::min(mn, fine.minMax[2 * f]);
                            mx = std::max(mx, fine.minMax[2 * f + 1]);
                        }
                    }
                }
                const std::size_t i = std::size_t((bz * lv.bricks[1] + by) * lv.bricks[0] + bx);
                lv.minMax[2 * i] = mn;
                lv.minMax[2 * i + 1] = mx;
            }
        }
    }
}

}  // namespace

SkipPyramid::SkipPyramid(const Volume& volume, const std::vector<int>& brickSizes, ThreadPool& pool)
    : mSizes(brickSizes) {
    if (brickSizes.empty() || int(brickSizes.size()) > kMaxSkipLevels) {
        throw std::invalid_argument("The skip pyramid needs between 1 and " +
                                    std::to_string(kMaxSkipLevels) + " brick sizes.");
    }
    for (std::size_t i = 0; i < brickSizes.size(); ++i) {
        if (brickSizes[i] < 2 || brickSizes[i] > 1024 ||
            (i > 0 && brickSizes[i] <= brickSizes[i - 1])) {
            throw std::invalid_argument(
                "Brick sizes must lie in [2, 1024] and increase from fine "
                "to coarse.");
        }
    }
    const auto& d = volume.dims;
    for (std::size_t i = 0; i < brickSizes.size(); ++i) {
        Level lv;
        lv.brickSize = brickSizes[i];
        for (int a = 0; a < 3; ++a)
            lv.bricks[std::size_t(a)] = bricksAlong(d[std::size_t(a)], lv.brickSize);
        const std::size_t n = std::size_t(lv.bricks[0]) * lv.bricks[1] * lv.bricks[2];
        lv.minMax.assign(2 * n, 0.0f);
        lv.occupancy.assign(n, kBrickVisible);
        lv.minOpacity.assign(n, 0.0f);
        if (i > 0 && brickSizes[i] % brickSizes[i - 1] == 0) {
            buildFromFiner(mLevels[i - 1], brickSizes[i] / brickSizes[i - 1], lv);
        } else {
            std::visit(
                [&](const auto& vec) {
                    using T = typename std::decay_t<decltype(vec)>::value_type;
                    buildFromVoxels(VolumeView<T>{vec.data(), d[0], d[1], d[2]}, lv, pool);
                },
                volume.storage());
        }
        mLevels.push_back(std::move(lv));
    }
}

void SkipPyramid::classify(const TransferFunction& tf, const TfRangeTable& range, float theta,
                           double widen) {
    for (Level& lv : mLevels) {
        const std::size_t n = lv.occupancy.size();
        for (std::size_t i = 0; i < n; ++i) {
            const double lo = double(lv.minMax[2 * i]) - widen;
            const double hi = double(lv.minMax[2 * i + 1]) + widen;
            const double maxAlpha =
                std::max(double(range.maxOpacity(lo, hi)), tf.maxOpacity(lo, hi));
            const bool transparent = maxAlpha < double(theta);
            lv.occupancy[i] = transparent ? kBrickTransparent : kBrickVisible;
            // A transparent brick carries its upper bound (rounded up), which the ray's skip
            // budget is charged with; a visible one its lower bound, for opaque-brick termination.
            const double minAlpha =
                std::min(double(range.minOpacity(lo, hi)), tf.minOpacity(lo, hi));
            lv.minOpacity[i] =
                transparent ? std::nextafter(float(maxAlpha), 1.0f) : float(minAlpha);
        }
    }
}

SkipLevelView SkipPyramid::view(int i) const {
    const Level& lv = mLevels[std::size_t(i)];
    SkipLevelView v;
    v.minMax = lv.minMax.data();
    v.occupancy = lv.occupancy.data();
    v.minOpacity = lv.minOpacity.data();
    v.nbx = lv.bricks[0];
    v.nby = lv.bricks[1];
    v.nbz = lv.bricks[2];
    v.brickSize = lv.brickSize;
    return v;
}

}  // namespace vx
