// vx_command_log_bench: what `voxcast serve --log-commands` costs the frontend. An in-process server
// on loopback takes bursts of requests from one client — all sent at once, then all replies read —
// with and without its command log, alternating, and the time per request of each is printed as
// JSON (medians over the rounds). The requests are SetTransferFunction (validated and stored by the
// frontend, ≈ 400 bytes like a preset) and Ping: frontend work only, so the log's share is not
// hidden behind renders. A program, not a test: its figures go to docs/BENCHMARKS.md.
//
//   vx_command_log_bench [--burst 20000] [--rounds 5] [--dir /tmp/vx-log-bench]
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <zmq.hpp>

#include "voxcast.pb.h"
#include "vx/core/latency_summary.h"
#include "vx/server/server.h"
#include "wire.h"

namespace {

namespace fs = std::filesystem;
namespace v1 = voxcast::v1;
using Clock = std::chrono::steady_clock;

/// Microseconds per request of one burst of `n` requests against `endpoint`.
double burstUsPerRequest(zmq::context_t& ctx, const std::string& endpoint, int n) {
    zmq::socket_t s(ctx, zmq::socket_type::dealer);
    s.set(zmq::sockopt::linger, 0);
    s.set(zmq::sockopt::sndhwm, 0);
    s.set(zmq::sockopt::rcvhwm, 0);
    s.connect(endpoint);
    const auto header = vx::wire::headerBytes();
    auto exchange = [&](const v1::Request& r) {
        const std::string body = r.SerializeAsString();
        s.send(zmq::buffer(header), zmq::send_flags::sndmore);
        s.send(zmq::buffer(body), zmq::send_flags::none);
    };
    auto receiveOne = [&] {
        zmq::message_t m;
        do {
            if (!s.recv(m, zmq::recv_flags::none)) throw std::runtime_error("no reply");
        } while (m.more());
    };
    v1::Request hello;
    hello.set_request_id(1);
    hello.mutable_hello()->set_client_name("vx_command_log_bench");
    exchange(hello);
    receiveOne();
    v1::Request tf, ping;
    v1::SetTransferFunction& t = *tf.mutable_set_transfer_function();
    t.set_tf_id(1);
    t.set_name("bench");
    for (int i = 0; i < 8; ++i) {
        v1::TfPoint* p = t.add_points();
        p->set_x(-1000 + 300 * i);
        p->set_a(0.1 * i / 8);
        p->set_r(0.05 * i / 8);
        p->set_g(0.04 * i / 8);
        p->set_b(0.03 * i / 8);
    }
    ping.mutable_ping();
    const auto t0 = Clock::now();
    for (int i = 0; i < n; ++i) {
        v1::Request& r = i % 2 ? ping : tf;
        r.set_request_id(std::uint64_t(i + 2));
        exchange(r);
    }
    for (int i = 0; i < n; ++i) receiveOne();
    return std::chrono::duration<double, std::micro>(Clock::now() - t0).count() / n;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"The frontend's cost of --log-commands: bursts of requests with and without the command log."};
    int burst = 20000, rounds = 5;
    std::string dir = (fs::temp_directory_path() / "vx-command-log-bench").string();
    app.add_option("--burst", burst, "Requests per burst")->capture_default_str();
    app.add_option("--rounds", rounds, "Bursts with and without the log, alternating")->capture_default_str();
    app.add_option("--dir", dir, "Scratch folder (the logs are written under it, then removed)")->capture_default_str();
    CLI11_PARSE(app, argc, argv);
    try {
        fs::remove_all(dir);
        fs::create_directories(fs::path(dir) / "data");
        zmq::context_t ctx(1);
        std::vector<double> plain, logged;
        std::uintmax_t logBytes = 0;
        for (int r = 0; r < rounds; ++r) {
            for (const bool log : {false, true}) {
                vx::server::ServerConfig cfg;
                cfg.listen = {"tcp://127.0.0.1:0"};
                cfg.dataDir = fs::path(dir) / "data";
                cfg.devices = {vx::server::DeviceSpec{}};
                cfg.log = [](const std::string&) {};
                if (log) cfg.commandLogDir = fs::path(dir) / ("logs-" + std::to_string(r));
                vx::server::Server srv(cfg);
                (log ? logged : plain).push_back(burstUsPerRequest(ctx, srv.endpoints().front(), burst));
                srv.stop();
                if (log)
                    for (const auto& e : fs::directory_iterator(cfg.commandLogDir)) logBytes += fs::file_size(e.path());
            }
        }
        const nlohmann::json j{{"benchmark", "frontend cost of --log-commands: one client, bursts of SetTransferFunction and Ping"},
                               {"burst", burst},
                               {"rounds", rounds},
                               {"usPerRequestWithoutLog", vx::latencySummary(plain)},
                               {"usPerRequestWithLog", vx::latencySummary(logged)},
                               {"logBytesPerRequest", double(logBytes) / (double(rounds) * (burst + 1))}};
        std::cout << j.dump(2) << std::endl;
        fs::remove_all(dir);
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vx_command_log_bench: %s\n", e.what());
        return 1;
    }
}
