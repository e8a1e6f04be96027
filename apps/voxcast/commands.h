#pragma once
// Each subcommand registers its options on the CLI11 app and returns the function that runs it.
#include <functional>

#include <string>
#include <utility>

#include <CLI/CLI.hpp>

#include "vx/kernels/frame_params.h"
#include "vx/tf/transfer_function.h"

namespace vx::cli {

/// A registered subcommand and what runs it once parsed.
struct Command {
    CLI::App* app;
    std::function<int()> run;
};

Command addInfoCommand(CLI::App& app);
Command addPhantomCommand(CLI::App& app);
Command addRenderCommand(CLI::App& app);
Command addBenchCommand(CLI::App& app);
Command addConvertCommand(CLI::App& app);
Command addSegExportCommand(CLI::App& app);
Command addServeCommand(CLI::App& app);
Command addReplayCommand(CLI::App& app);
Command addKeygenCommand(CLI::App& app);

/// "WxH" → {W, H}, each 1…99999; throws std::invalid_argument naming `option` otherwise.
std::pair<int, int> parseImageSize(const std::string& text, const std::string& option);
/// composite | mip | minip | average.
IntegrationMode parseMode(const std::string& text);
/// A transfer function by file path, by product preset name (data/presets), or by the name of one
/// of the TR's stand-in presets (../shared/presets: bones, internal, muscle, native).
TransferFunction loadTransferFunction(const std::string& nameOrFile);

/// Progress and warnings of long steps go to stderr, so stdout stays machine-readable.
void progressToStderr(double fraction, const std::string& step);
void warningToStderr(const std::string& message);

}  // namespace vx::cli
