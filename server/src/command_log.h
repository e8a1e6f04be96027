#pragma once
// The frontend's command log (`voxcast serve --log-commands DIR`, TR §6.3): one file per client
// connection under DIR, every request appended as it arrived (vx/net/command_log.h has the format,
// docs/REPLAY.md describes it). Runs on the frontend thread only; a failing disk costs the log,
// never a request.
#include <chrono>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <string>

#include "vx/net/command_log.h"

namespace vx::server {

class CommandLogger {
public:
    /// Creates DIR if needed. Throws std::invalid_argument when it cannot be used.
    CommandLogger(std::filesystem::path dir, std::function<void(const std::string&)> log);

    /// Appends the body of a request from connection `routingId` (`status`: the decoder's
    /// voxcast.v1.ErrorCode, 0 for a well-formed request). Opens the connection's file on its first
    /// request.
    void request(const std::string& routingId, std::chrono::steady_clock::time_point arrived,
                 std::uint64_t session, std::uint8_t status, const std::uint8_t* body, std::size_t bytes,
                 const std::string& peer);
    /// Records a catalog series' summary (a serialized voxcast.v1.SeriesSummary) once per file,
    /// before the OpenVolume that names it.
    void series(const std::string& routingId, std::chrono::steady_clock::time_point arrived,
                std::uint64_t session, const std::string& seriesId, const std::string& summary);
    /// The connection's session ended: its file is complete (a later request opens a new one).
    void close(const std::string& routingId);
    /// Closes files silent longer than `idle` (connections that never started a session).
    void closeIdle(std::chrono::steady_clock::duration idle);

private:
    struct Open {
        std::unique_ptr<net::CommandLogWriter> writer;  // null: the file failed; skip this connection
        std::set<std::string> seriesNoted;
        std::chrono::steady_clock::time_point lastWrite;
    };
    Open* fileFor(const std::string& routingId, std::chrono::steady_clock::time_point at, const std::string& peer);
    void append(Open& f, net::LogRecordKind kind, std::uint8_t status,
                std::chrono::steady_clock::time_point at, std::uint64_t session, const std::uint8_t* p,
                std::size_t n);

    std::filesystem::path mDir;
    std::function<void(const std::string&)> mLog;
    std::map<std::string, Open> mFiles;  // by routing id
    std::uint64_t mNextConnection = 1;
    std::string mRunStamp;  // the server's start, in every file name
};

}  // namespace vx::server
