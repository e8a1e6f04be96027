// voxcast replay --server ADDR --clients N[,N2,…] SESSION…: recorded sessions played back by N
// simulated clients at once, the latency of every render scored GOLD and SILVER (TR §6.3,
// docs/REPLAY.md). The replay itself is vx::net::replaySessions; this file is its command line.
#include <sys/utsname.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <ctime>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <thread>

#include "commands.h"
#include "server_options.h"
#include "vx/core/utc_time.h"
#include "vx/net/command_log.h"
#include "vx/net/replay.h"

namespace vx::cli {

namespace {

namespace fs = std::filesystem;

struct ReplayArgs {
    ServerClientArgs server;
    std::string clients = "1", series, json, plot;
    std::vector<std::string> sessions;
    int repeat = 1;
    double stagger = 5, maxRun = 0, pause = 3;
};

std::vector<int> parseClientCounts(const std::string& text) {
    std::vector<int> out;
    std::size_t pos = 0;
    while (pos <= text.size()) {
        const std::size_t comma = text.find(',', pos);
        const std::string item = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
        if (item.empty() || item.find_first_not_of("0123456789") != std::string::npos || item.size() > 5 ||
            std::stoi(item) < 1 || std::stoi(item) > net::kMaxReplayClients)
            throw std::invalid_argument("--clients takes a comma-separated list of counts 1 … " +
                                        std::to_string(net::kMaxReplayClients) + " (got '" + item + "')");
        out.push_back(std::stoi(item));
        if (comma == std::string::npos) break;
        pos = comma + 1;
    }
    return out;
}

std::vector<std::string> splitCommas(const std::string& text) {
    std::vector<std::string> out;
    std::size_t pos = 0;
    while (!text.empty() && pos <= text.size()) {
        const std::size_t comma = text.find(',', pos);
        out.push_back(text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos));
        if (comma == std::string::npos) break;
        pos = comma + 1;
    }
    return out;
}

/// SESSION arguments: log files, or folders whose *.vxlog files are taken in name order.
std::vector<fs::path> sessionFiles(const std::vector<std::string>& args) {
    std::vector<fs::path> out;
    for (const auto& a : args) {
        if (fs::is_directory(a)) {
            std::vector<fs::path> in;
            for (const auto& e : fs::directory_iterator(a))
                if (e.path().extension() == ".vxlog") in.push_back(e.path());
            if (in.empty()) throw std::invalid_argument("replay: no *.vxlog session in " + a);
            std::sort(in.begin(), in.end());
            out.insert(out.end(), in.begin(), in.end());
        } else if (fs::is_regular_file(a)) {
            out.emplace_back(a);
        } else {
            throw std::invalid_argument("replay: no session file " + a);
        }
    }
    return out;
}

/// scripts/plot_replay.py: beside the executable (the device bundle), else in the source tree.
fs::path plotScript() {
    std::error_code ec;
    const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec && fs::exists(exe.parent_path() / "plot_replay.py")) return exe.parent_path() / "plot_replay.py";
    return fs::path(VOXCAST_SOURCE_DIR) / "scripts" / "plot_replay.py";
}


}  // namespace

Command addReplayCommand(CLI::App& app) {
    auto* cmd = app.add_subcommand(
        "replay",
        "Play recorded sessions (command logs of voxcast serve --log-commands; data/sessions/) against a "
        "server with N simulated clients at once, each its own connection, with the original timing, and "
        "score every render GOLD (< 67 ms) and SILVER (< 100 ms), as JSON (docs/REPLAY.md).");
    auto a = std::make_shared<ReplayArgs>();
    cmd->add_option("--server", a->server.server, "The server: tcp://HOST:PORT or ipc://PATH")->required();
    cmd->add_option("--server-key", a->server.serverKey,
                    "CurveZMQ: the server's public key (40 Z85 characters, or its .pub file)");
    cmd->add_option("--client-key", a->server.clientKey, "CurveZMQ: the clients' secret-key file (voxcast keygen)");
    cmd->add_option("--timeout", a->server.timeoutMs, "Milliseconds after which a reply counts as lost")
        ->capture_default_str();
    cmd->add_option("--clients", a->clients,
                    "Simultaneous clients; a comma-separated list (1,8,32,…) runs one after another and plots "
                    "GOLD and SILVER against N")
        ->capture_default_str();
    cmd->add_option("--series", a->series,
                    "Series ids of the server's catalog that replace the recorded ones, comma-separated, "
                    "spread over the clients [default: round-robin over the whole catalog]");
    cmd->add_option("--repeat", a->repeat,
                    "1: each client plays its session once, its session clock offset by D/N and the starts "
                    "spread over --stagger; 3: the TR's scheme (starts offset by D/N, each session played 3 "
                    "times, statistics from the middle one)")
        ->capture_default_str();
    cmd->add_option("--stagger", a->stagger, "With --repeat 1: the clients' start times spread over this, s")
        ->capture_default_str();
    cmd->add_option("--max-run", a->maxRun, "End each run this long after its start, s (0: when the first client ends)")
        ->capture_default_str();
    cmd->add_option("--pause", a->pause, "Seconds between the runs of a list of client counts")->capture_default_str();
    cmd->add_option("--json", a->json, "Write the results here (else to stdout)");
    cmd->add_option("--plot", a->plot,
                    "Write the plot of GOLD and SILVER against N here [default: the --json path with .png, when "
                    "several N are given]");
    cmd->add_option("sessions", a->sessions, "Session logs (*.vxlog), or folders of them")->required();
    return {cmd, [a]() {
        const std::vector<int> counts = parseClientCounts(a->clients);
        std::vector<net::RecordedSession> sessions;
        nlohmann::json sessionJson = nlohmann::json::array();
        for (const auto& f : sessionFiles(a->sessions)) {
            try {
                sessions.push_back(net::loadRecordedSession(f));
            } catch (const net::CommandLogError& e) {
                throw std::invalid_argument(e.what());
            }
            const auto& s = sessions.back();
            std::size_t renders = 0;
            for (const auto& q : s.requests) renders += q.render;
            sessionJson.push_back({{"name", s.name}, {"file", f.string()}, {"duration_s", s.durationS},
                                   {"requests", s.requests.size()}, {"renders", renders}, {"skipped", s.skipped}});
        }
        net::ReplayOptions o;
        o.connection = clientOptions(a->server, "voxcast replay");
        o.repeat = a->repeat;
        o.staggerS = a->stagger;
        o.maxRunS = a->maxRun;
        o.series = splitCommas(a->series);
        o.progress = [](const std::string& line) { std::fprintf(stderr, "%s\n", line.c_str()); };
        nlohmann::json runs = nlohmann::json::array();
        std::vector<std::string> devices;
        {
            net::Client probe(o.connection);
            devices = probe.hello().devices;
        }
        for (std::size_t k = 0; k < counts.size(); ++k) {
            if (k > 0) std::this_thread::sleep_for(std::chrono::duration<double>(a->pause));
            o.clients = counts[k];
            progressToStderr(double(k) / double(counts.size()), "replay: " + std::to_string(counts[k]) + " clients");
            const net::ReplayRun run = net::replaySessions(sessions, o);
            nlohmann::json j = net::summarizeRun(run);
            std::fprintf(stderr,
                         "replay: %d clients: %zu renders in %.1f s, p50 %.1f ms, p99 %.1f ms, GOLD %.1f %%, "
                         "SILVER %.1f %%%s\n",
                         counts[k], j["renders"].get<std::size_t>(), j["window"]["seconds"].get<double>(),
                         j["latency_ms"]["p50"].get<double>(), j["latency_ms"]["p99"].get<double>(),
                         100 * j["gold"].get<double>(), 100 * j["silver"].get<double>(),
                         run.errors + run.timeouts ? (" (" + std::to_string(run.errors) + " errors, " +
                                                      std::to_string(run.timeouts) + " timeouts)").c_str()
                                                   : "");
            runs.push_back(std::move(j));
        }
        progressToStderr(1.0, "replay: done");
        utsname u{};
        uname(&u);
        const bool tr = a->repeat >= 2;
        nlohmann::json out{
            {"benchmark", "voxcast replay (TR §6.3)"},
            {"date", utcTimestamp()},
            {"machine", std::string(u.nodename) + " " + u.machine},
            {"server", a->server.server},
            {"server_devices", devices},
            {"sessions", sessionJson},
            {"scheme",
             {{"name", tr ? "tr-middle-repetition" : "phase-offset"},
              {"repeat", a->repeat},
              {"stagger_s", tr ? 0.0 : a->stagger},
              {"max_run_s", a->maxRun},
              {"description",
               tr ? "TR §6.3: client i starts at i·D/N, plays its session " + std::to_string(a->repeat) +
                        " times; statistics from the middle repetitions, while all clients are active"
                  : "client i starts at i·stagger/N at the point i·D/N of its session (the state requests "
                    "before that point replayed at once, untimed); statistics from when all clients are "
                    "active until the first one finishes"}}},
            {"latency", "request sent → reply received by the replay client (frames not decoded); a request "
                        "whose time has passed when the previous reply arrives goes at once (late_sends)"},
            {"gold_ms", net::kGoldMs},
            {"silver_ms", net::kSilverMs},
            {"runs", runs}};
        if (a->json.empty()) {
            std::cout << out.dump(2) << std::endl;
        } else {
            std::ofstream f(a->json);
            f << out.dump(2) << "\n";
            if (!f) throw std::runtime_error("cannot write " + a->json);
            std::fprintf(stderr, "replay: wrote %s\n", a->json.c_str());
        }
        std::string plot = a->plot;
        if (plot.empty() && counts.size() > 1 && !a->json.empty()) plot = fs::path(a->json).replace_extension(".png").string();
        if (!plot.empty()) {
            if (a->json.empty()) throw std::invalid_argument("--plot needs --json (the plot is drawn from it)");
            // Run by its own #! line: Debian's /usr/bin/python3 has matplotlib, a python3 earlier on the
            // PATH may not.
            const std::string command = "'" + plotScript().string() + "' '" + a->json + "' '" + plot + "'";
            if (std::system(command.c_str()) != 0)
                warningToStderr("the plot failed (python3-matplotlib?); draw it elsewhere with: " + command);
            else
                std::fprintf(stderr, "replay: wrote %s\n", plot.c_str());
        }
        return 0;
    }};
}

}  // namespace vx::cli
