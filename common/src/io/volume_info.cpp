#include "vx/io/volume_info.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <type_traits>
#include <variant>

namespace vx {

nlohmann::json volumeInfoJson(const Volume& v) {
    nlohmann::json m = nlohmann::json::array();
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) m.push_back(v.indexToPatient.m[r][c]);
    const auto range = v.valueRange();
    return {{"dims", {v.dims[0], v.dims[1], v.dims[2]}},
            {"spacing", {v.spacing.x, v.spacing.y, v.spacing.z}},
            {"indexToPatient", m},
            {"valueRange", {range[0], range[1]}},
            {"scalarType", toString(v.type())},
            {"modality", v.modality},
            {"seriesInstanceUid", v.seriesInstanceUid},
            {"id", v.id},
            {"description", v.description}};
}

namespace {

/// The bin of `v`, or −1 when it is not counted (the formula of volume_info.h).
int binOf(double v, double lo, double hi, int bins) {
    if (!std::isfinite(v) || v < lo || v > hi) return -1;
    if (!(hi > lo)) return 0;
    return std::min(bins - 1, static_cast<int>(std::floor((v - lo) * bins / (hi - lo))));
}

}  // namespace

std::vector<std::uint64_t> valueHistogram(const Volume& volume, double lo, double hi, int bins) {
    if (bins < 1) throw std::invalid_argument("a histogram has at least one bin");
    std::vector<std::uint64_t> counts(static_cast<std::size_t>(bins), 0);
    std::visit(
        [&](const auto& voxels) {
            using T = typename std::decay_t<decltype(voxels)>::value_type;
            if constexpr (std::is_integral_v<T>) {
                // Count each stored value once, then bin the values: as exact, and the per-voxel
                // work is one increment (a CT series has ~10⁸ voxels of a few thousand values).
                constexpr auto kMin = static_cast<std::int64_t>(std::numeric_limits<T>::min());
                constexpr auto kMax = static_cast<std::int64_t>(std::numeric_limits<T>::max());
                std::vector<std::uint64_t> perValue(static_cast<std::size_t>(kMax - kMin + 1), 0);
                for (const T v : voxels) ++perValue[static_cast<std::size_t>(static_cast<std::int64_t>(v) - kMin)];
                for (std::size_t i = 0; i < perValue.size(); ++i) {
                    if (perValue[i] == 0) continue;
                    const int k = binOf(static_cast<double>(static_cast<std::int64_t>(i) + kMin), lo, hi, bins);
                    if (k >= 0) counts[static_cast<std::size_t>(k)] += perValue[i];
                }
            } else {
                for (const T v : voxels) {
                    const int k = binOf(static_cast<double>(v), lo, hi, bins);
                    if (k >= 0) ++counts[static_cast<std::size_t>(k)];
                }
            }
        },
        volume.storage());
    return counts;
}

}  // namespace vx
