#pragma once
// Each subcommand registers its options on the CLI11 app and returns the function that runs it.
#include <functional>

#include <CLI/CLI.hpp>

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

/// Progress and warnings of long steps go to stderr, so stdout stays machine-readable.
void progressToStderr(double fraction, const std::string& step);
void warningToStderr(const std::string& message);

}  // namespace vx::cli
