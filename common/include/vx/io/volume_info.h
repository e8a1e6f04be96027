#pragma once
/// @file volume_info.h
/// The metadata of a volume as JSON, as `voxcast info` prints it and the server's catalog lists it.

#include <cstdint>
#include <vector>

#include <nlohmann/json.hpp>

#include "vx/volume/volume.h"

namespace vx {

/// {dims, spacing, indexToPatient (16 numbers, row-major), valueRange, scalarType, modality,
///  seriesInstanceUid, id, description}
nlohmann::json volumeInfoJson(const Volume& volume);

/// Bins of the histogram the server sends in VolumeInfo.
inline constexpr int kValueHistogramBins = 256;

/// The exact histogram of the voxel values: `bins` equal bins over [lo, hi]; a value v counts in
/// bin min(bins − 1, floor((v − lo) · bins / (hi − lo))) (double precision), all in bin 0 when
/// hi ≤ lo. Values outside [lo, hi] and non-finite ones are not counted.
std::vector<std::uint64_t> valueHistogram(const Volume& volume, double lo, double hi,
                                          int bins = kValueHistogramBins);

}  // namespace vx
