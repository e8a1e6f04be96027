#pragma once
/// @file replay.h
/// `voxcast replay` (DESIGN.md §5, TR §6.3, docs/REPLAY.md): recorded sessions (command logs of
/// `voxcast serve --log-commands`) played back against a server by N simulated clients at once, each
/// its own DEALER connection, with the original timing, and the latency of every render scored GOLD
/// (< 67 ms) and SILVER (< 100 ms). One thread drives all clients through one poll loop, so 200+
/// clients cost no thread each. Host only; no ZeroMQ or protobuf in this header.

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "vx/net/client.h"

namespace vx::net {

inline constexpr double kGoldMs = 67.0;    ///< TR §6.3: a render answered within this is GOLD
inline constexpr double kSilverMs = 100.0; ///< … and within this SILVER
inline constexpr int kMaxReplayClients = 1000;  ///< the server keeps ≤ 1024 sessions

/// One well-formed request of a recorded session.
struct RecordedRequest {
    double timeS = 0;                 ///< arrival at the recording server, s after the first request
    std::vector<std::uint8_t> body;   ///< the serialized voxcast.v1.Request, as received
    std::uint64_t requestId = 0;
    bool render = false, hello = false, close = false;
    bool navigate = false;            ///< a Navigate (1.3): replayed in its place, never in a prologue
    bool endsSession = false;         ///< a Close of the whole session
};

struct RecordedSession {
    std::string name;                 ///< the file's stem
    std::filesystem::path file;
    std::vector<RecordedRequest> requests;
    double durationS = 0;             ///< the last request's time
    /// The series the session opened, in order of first use, with their recorded dims (from the
    /// log's Series records; {0, 0, 0} where the log has none).
    std::vector<std::pair<std::string, std::array<int, 3>>> series;
    std::size_t skipped = 0;          ///< records of malformed requests, not replayed
};

/// Reads a command log as a session. Throws CommandLogError (unreadable, or nothing to replay).
RecordedSession loadRecordedSession(const std::filesystem::path& file);

/// The series a replayed client uses in place of a recorded one.
struct SeriesTarget {
    std::string id;
    std::array<int, 3> dims{0, 0, 0};
};

/// A recorded request body rewritten for `targets` (recorded series id → target): series ids
/// replaced, and where the dims differ the projection and clip planes rescaled so that the camera
/// sees the target volume as the recorded one was seen (both live in volume index space). The body
/// is returned byte for byte when nothing changes.
std::vector<std::uint8_t> retargetRequest(const std::vector<std::uint8_t>& body,
                                          const std::map<std::string, SeriesTarget>& targets,
                                          const std::map<std::string, std::array<int, 3>>& recordedDims);

struct ReplayOptions {
    ClientOptions connection;  ///< address, CurveZMQ keys; timeoutMs bounds each reply
    int clients = 1;
    /// 1: each client plays its session once, its session clock offset by D/N (client i starts at
    /// the point i·D/N of the session, after replaying the state requests before it at once), the
    /// start times spread over `staggerS`. ≥ 2: the TR's scheme: start times offset by D/N, each
    /// session played `repeat` times from the start, statistics only from the middle repetitions.
    int repeat = 1;
    double staggerS = 5;
    /// Target series, recorded series mapped in turn; empty: round-robin over the server's catalog.
    std::vector<std::string> series;
    double maxRunS = 0;        ///< end the run this long after its start even if no client finished (0: no limit)
    std::function<void(const std::string&)> progress;  ///< a line every few seconds; null: silent
};

/// One render request of a replay.
struct RenderSample {
    int client = 0;
    int repetition = 0;
    double sentS = 0;          ///< after the run's start
    double latencyMs = 0;      ///< request sent → reply received (frames are not decoded)
    bool ok = false;           ///< a Frame came back (not an error, a timeout or 'superseded')
    bool still = false;
    bool counted = false;      ///< inside the statistics window
    double queueMs = 0, renderMs = 0, encodeMs = 0, serverMs = 0;  ///< the reply's times
};

struct ReplayRun {
    int clients = 0;
    std::vector<RenderSample> renders;
    double windowStartS = 0, windowEndS = 0;  ///< all clients active … the first one finished
    bool truncated = false;                    ///< ended by maxRunS
    std::size_t requests = 0, errors = 0, timeouts = 0;
    std::size_t lateSends = 0;                 ///< requests sent > 1 ms after their time (a late reply)
    double maxLateMs = 0;
    std::map<std::string, std::size_t> errorCodes;  ///< "ERROR_…" → count
    std::string firstError;
    std::vector<std::string> targets;          ///< the series played, per client
    nlohmann::json statsAtStart, statsAtEnd;   ///< the server's Stats at the window's ends
};

/// Plays `sessions` (client i plays sessions[i mod size]) with `options.clients` clients. Throws
/// std::invalid_argument for bad options or a target series missing from the catalog, and the
/// client library's errors when the server cannot be reached.
ReplayRun replaySessions(const std::vector<RecordedSession>& sessions, const ReplayOptions& options);

/// The JSON of one run: clients, renders, latency_ms {p50, p90, p99, max, mean}, gold, silver, the
/// reply times that say what limits it (queue, render, encode, server, transport medians), errors,
/// the window, and the server's per-device figures over the window.
nlohmann::json summarizeRun(const ReplayRun& run);

}  // namespace vx::net
