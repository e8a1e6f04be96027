// voxcast keygen NAME: a CurveZMQ key pair for `voxcast serve --curve-secret` and its clients.
#include <cstdio>
#include <filesystem>
#include <iostream>

#include "commands.h"
#include "vx/net/curve.h"

namespace vx::cli {

Command addKeygenCommand(CLI::App& app) {
    auto* cmd = app.add_subcommand(
        "keygen", "Make a CurveZMQ key pair: NAME.key (secret, mode 0600) and NAME.pub (public).");
    auto base = std::make_shared<std::string>();
    auto force = std::make_shared<bool>(false);
    cmd->add_option("NAME", *base, "Path and base name of the two files, e.g. keys/server")->required();
    cmd->add_flag("--force", *force, "Overwrite existing files");
    return {cmd, [base, force]() {
        if (!*force && (std::filesystem::exists(*base + ".key") || std::filesystem::exists(*base + ".pub")))
            throw std::invalid_argument(*base + ".key or .pub exists; --force overwrites");
        const net::CurveKeyPair keys = net::generateCurveKeyPair();
        net::writeKeyFiles(*base, keys);
        std::cout << keys.publicKey << std::endl;
        std::fprintf(stderr, "wrote %s.key (secret) and %s.pub\n", base->c_str(), base->c_str());
        return 0;
    }};
}

}  // namespace vx::cli
