#pragma once
// The options every client subcommand (info, render) takes to talk to a `voxcast serve`.
#include <memory>
#include <string>

#include <CLI/CLI.hpp>

#include "vx/net/client.h"
#include "vx/net/curve.h"

namespace vx::cli {

struct ServerClientArgs {
    std::string server;     ///< tcp://HOST:PORT or ipc://PATH; empty: render locally
    std::string serverKey;  ///< the server's public key (Z85, or a .pub file)
    std::string clientKey;  ///< this client's secret-key file (voxcast keygen)
    int timeoutMs = 60000;
};

inline CLI::Option* addServerClientOptions(CLI::App* cmd, ServerClientArgs& a) {
    auto* server = cmd->add_option("--server", a.server,
                                   "Ask a voxcast serve at tcp://HOST:PORT or ipc://PATH instead of reading PATH");
    cmd->add_option("--server-key", a.serverKey,
                    "CurveZMQ: the server's public key (40 Z85 characters, or its .pub file)")
        ->needs(server);
    cmd->add_option("--client-key", a.clientKey, "CurveZMQ: this client's secret-key file (voxcast keygen)")
        ->needs(server);
    cmd->add_option("--timeout", a.timeoutMs, "Milliseconds to wait for each reply from the server")
        ->capture_default_str()
        ->needs(server);
    return server;
}

inline net::ClientOptions clientOptions(const ServerClientArgs& a, const std::string& name) {
    net::ClientOptions o;
    o.address = a.server;
    o.timeoutMs = a.timeoutMs;
    o.clientName = name;
    if (!a.serverKey.empty()) o.serverPublicKey = net::publicKeyArgument(a.serverKey);
    if (!a.clientKey.empty()) {
        if (a.serverKey.empty()) throw std::invalid_argument("--client-key needs --server-key");
        o.clientSecretKey = net::readSecretKeyFile(a.clientKey);
    }
    return o;
}

}  // namespace vx::cli
