#include "vx/io/presets.h"

#include <algorithm>
#include <cstdlib>
#include <set>
#include <stdexcept>

#include <unistd.h>

namespace fs = std::filesystem;

namespace vx {

std::vector<fs::path> presetSearchPath() {
    std::vector<fs::path> dirs;
    if (const char* env = std::getenv("VOXCAST_PRESETS_DIR"); env && *env) dirs.emplace_back(env);
    dirs.emplace_back(VOXCAST_SOURCE_PRESETS_DIR);
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) dirs.push_back(exe.parent_path().parent_path() / "share" / "voxcast" / "presets");
    return dirs;
}

std::vector<std::string> listPresets() {
    std::set<std::string> names;
    for (const auto& dir : presetSearchPath()) {
        std::error_code ec;
        for (const auto& e : fs::directory_iterator(dir, ec))
            if (e.path().extension() == ".json") names.insert(e.path().stem().string());
    }
    return {names.begin(), names.end()};
}

fs::path findPreset(const std::string& name) {
    if (name.empty() || name.find('/') != std::string::npos || name.find('\\') != std::string::npos ||
        name.front() == '.')
        throw std::invalid_argument("'" + name + "' is not a preset name (use --tf FILE for a file)");
    for (const auto& dir : presetSearchPath()) {
        const fs::path f = dir / (name + ".json");
        std::error_code ec;
        if (fs::is_regular_file(f, ec)) return f;
    }
    std::string known;
    for (const auto& n : listPresets()) known += (known.empty() ? "" : ", ") + n;
    throw std::invalid_argument("no preset named '" + name + "' (presets: " + (known.empty() ? "none found" : known) + ")");
}

}  // namespace vx
