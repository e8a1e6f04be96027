#pragma once
/// @file volume_info.h
/// The metadata of a volume as JSON, as `voxcast info` prints it and the server's catalog lists it.

#include <nlohmann/json.hpp>

#include "vx/volume/volume.h"

namespace vx {

/// {dims, spacing, indexToPatient (16 numbers, row-major), valueRange, scalarType, modality,
///  seriesInstanceUid, id, description}
nlohmann::json volumeInfoJson(const Volume& volume);

}  // namespace vx
