// Option parsing shared by the subcommands.
#include <filesystem>
#include <regex>
#include <stdexcept>

#include "commands.h"
#include "vx/io/presets.h"

namespace vx::cli {

std::pair<int, int> parseImageSize(const std::string& text, const std::string& option) {
    static const std::regex re(R"((\d{1,5})x(\d{1,5}))");
    std::smatch m;
    if (!std::regex_match(text, m, re) || std::stoi(m[1]) == 0 || std::stoi(m[2]) == 0)
        throw std::invalid_argument(option + " must be WxH with positive sizes, e.g. 512x512 (got '" + text + "')");
    return {std::stoi(m[1]), std::stoi(m[2])};
}

IntegrationMode parseMode(const std::string& text) {
    if (text == "composite") return IntegrationMode::Composite;
    if (text == "mip") return IntegrationMode::MaximumIntensity;
    if (text == "minip") return IntegrationMode::MinimumIntensity;
    if (text == "average") return IntegrationMode::AverageIntensity;
    throw std::invalid_argument("--mode must be composite, mip, minip or average (got '" + text + "')");
}

TransferFunction loadTransferFunction(const std::string& nameOrFile) {
    namespace fs = std::filesystem;
    if (fs::is_regular_file(nameOrFile)) return TransferFunction::load(nameOrFile);
    try {
        return TransferFunction::load(findPreset(nameOrFile));
    } catch (const std::invalid_argument&) {
        const fs::path standIn = fs::path(VOXCAST_SHARED_PRESETS_DIR) / (nameOrFile + ".json");
        if (nameOrFile.find('/') == std::string::npos && fs::is_regular_file(standIn))
            return TransferFunction::load(standIn);
        throw;
    }
}

}  // namespace vx::cli
