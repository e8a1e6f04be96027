#pragma once
/// @file latency_summary.h
/// The one summary of a sample of times that the benchmarks and `voxcast replay` print: p50, p90,
/// p99 (linear interpolation between order statistics), mean, min and max. Host only.
#include <algorithm>
#include <numeric>
#include <vector>

#include <nlohmann/json.hpp>

namespace vx {

/// The q-quantile (q in [0, 1]) of `sorted` (ascending), interpolated; 0 for an empty sample.
inline double quantileOfSorted(const std::vector<double>& sorted, double q) {
    if (sorted.empty()) return 0.0;
    const double idx = q * double(sorted.size() - 1);
    const auto lo = std::size_t(idx);
    const auto hi = std::min(lo + 1, sorted.size() - 1);
    return sorted[lo] + (sorted[hi] - sorted[lo]) * (idx - double(lo));
}

/// The q-quantile of `v` (in any order), interpolated as quantileOfSorted().
inline double quantile(std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return quantileOfSorted(v, q);
}

/// {p50, p90, p99, mean, min, max} of `v`, in its units; all 0 for an empty sample.
inline nlohmann::json latencySummary(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    const double mean = v.empty() ? 0.0 : std::accumulate(v.begin(), v.end(), 0.0) / double(v.size());
    return {{"p50", quantileOfSorted(v, 0.50)}, {"p90", quantileOfSorted(v, 0.90)},
            {"p99", quantileOfSorted(v, 0.99)}, {"mean", mean},
            {"min", v.empty() ? 0.0 : v.front()},   {"max", v.empty() ? 0.0 : v.back()}};
}

}  // namespace vx
