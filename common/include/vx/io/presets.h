#pragma once
/// @file presets.h
/// Where the product's transfer-function presets (`data/presets/*.json`, voxcast.tf/1) are found.

#include <filesystem>
#include <string>
#include <vector>

namespace vx {

/// The preset folders searched, in order: $VOXCAST_PRESETS_DIR, the source tree's data/presets
/// (for a build tree), and <prefix>/share/voxcast/presets beside the running executable.
std::vector<std::filesystem::path> presetSearchPath();

/// The file of preset `name` (e.g. "ct-bone"). Throws std::invalid_argument listing the presets
/// that exist when there is none of that name. Names are plain: no path separators.
std::filesystem::path findPreset(const std::string& name);

/// The names of every preset found, sorted.
std::vector<std::string> listPresets();

}  // namespace vx
