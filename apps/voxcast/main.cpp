// voxcast: remote GPU volume rendering for hospitals — the command-line entry point.
#include <cstdio>
#include <exception>
#include <iostream>

#include <unistd.h>

#include "commands.h"
#include "vx/io/load_error.h"

namespace vx::cli {

void progressToStderr(double fraction, const std::string& step) {
    // One line per step when stderr is a file or pipe; an updating line on a terminal.
    static const bool tty = isatty(2);
    if (tty)
        std::fprintf(stderr, "\r[%3d%%] %-60s%s", static_cast<int>(fraction * 100 + 0.5), step.c_str(),
                     fraction >= 1.0 ? "\n" : "");
    else
        std::fprintf(stderr, "[%3d%%] %s\n", static_cast<int>(fraction * 100 + 0.5), step.c_str());
}

void warningToStderr(const std::string& message) { std::fprintf(stderr, "warning: %s\n", message.c_str()); }

}  // namespace vx::cli

int main(int argc, char** argv) {
    CLI::App app{"voxcast — remote GPU volume rendering of CT and MR series.\n"
                 "Each subcommand has its own --help."};
    app.set_version_flag("--version", "voxcast 0.1.0");
    app.require_subcommand(1);
    const vx::cli::Command commands[] = {vx::cli::addInfoCommand(app), vx::cli::addPhantomCommand(app),
                                         vx::cli::addRenderCommand(app),
                                         vx::cli::addBenchCommand(app),
                                         vx::cli::addConvertCommand(app),
                                         vx::cli::addSegExportCommand(app),
                                         vx::cli::addServeCommand(app), vx::cli::addReplayCommand(app),
                                         vx::cli::addKeygenCommand(app)};
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    try {
        for (const auto& c : commands)
            if (c.app->parsed()) return c.run();
    } catch (const std::invalid_argument& e) {  // a bad option or request
        std::fprintf(stderr, "voxcast: %s\n", e.what());
        return 2;
    } catch (const vx::LoadError& e) {
        std::fprintf(stderr, "voxcast: %s\n", e.what());
        return 2;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "voxcast: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
