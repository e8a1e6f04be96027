#include "command_log.h"

#include <ctime>
#include <stdexcept>
#include <system_error>

#include "vx/core/utc_time.h"

namespace vx::server {

CommandLogger::CommandLogger(std::filesystem::path dir, std::function<void(const std::string&)> log)
    : mDir(std::move(dir)), mLog(std::move(log)) {
    std::error_code ec;
    std::filesystem::create_directories(mDir, ec);
    if (ec || !std::filesystem::is_directory(mDir))
        throw std::invalid_argument("--log-commands: cannot use " + mDir.string() + " as a folder" +
                                    (ec ? ": " + ec.message() : std::string()));
    mRunStamp = utcTimestamp(std::time(nullptr), true);
}

CommandLogger::Open* CommandLogger::fileFor(const std::string& routingId, std::chrono::steady_clock::time_point at,
                                            const std::string& peer) {
    auto it = mFiles.find(routingId);
    if (it == mFiles.end()) {
        Open f;
        const std::uint64_t n = mNextConnection++;
        const auto file = mDir / ("voxcast-" + mRunStamp + "-c" + std::to_string(n) + ".vxlog");
        try {
            nlohmann::json meta{{"server", "voxcast 0.1.0"}, {"protocol", "1.0"}, {"connection", n}};
            if (!peer.empty()) meta["peer"] = peer;
            f.writer = std::make_unique<net::CommandLogWriter>(file, std::move(meta));
            mLog("command log: connection " + std::to_string(n) + " → " + file.string());
        } catch (const net::CommandLogError& e) {
            mLog(std::string("command log: ") + e.what() + "; this connection is not logged");
        }
        it = mFiles.emplace(routingId, std::move(f)).first;
    }
    it->second.lastWrite = at;
    return it->second.writer ? &it->second : nullptr;
}

void CommandLogger::append(Open& f, net::LogRecordKind kind, std::uint8_t status,
                           std::chrono::steady_clock::time_point at, std::uint64_t session,
                           const std::uint8_t* p, std::size_t n) {
    try {
        f.writer->append(kind, status, at, session, p, n);
    } catch (const net::CommandLogError& e) {
        mLog(std::string("command log: ") + e.what() + "; logging of this connection stops");
        f.writer.reset();
    }
}

void CommandLogger::request(const std::string& routingId, std::chrono::steady_clock::time_point arrived,
                            std::uint64_t session, std::uint8_t status, const std::uint8_t* body,
                            std::size_t bytes, const std::string& peer) {
    if (Open* f = fileFor(routingId, arrived, peer))
        append(*f, net::LogRecordKind::Request, status, arrived, session, body, bytes);
}

void CommandLogger::series(const std::string& routingId, std::chrono::steady_clock::time_point arrived,
                           std::uint64_t session, const std::string& seriesId, const std::string& summary) {
    Open* f = fileFor(routingId, arrived, std::string());
    if (!f || !f->seriesNoted.insert(seriesId).second) return;
    append(*f, net::LogRecordKind::Series, 0, arrived, session,
           reinterpret_cast<const std::uint8_t*>(summary.data()), summary.size());
}

void CommandLogger::close(const std::string& routingId) { mFiles.erase(routingId); }

void CommandLogger::closeIdle(std::chrono::steady_clock::duration idle) {
    const auto now = std::chrono::steady_clock::now();
    std::erase_if(mFiles, [&](const auto& kv) { return now - kv.second.lastWrite > idle; });
}

}  // namespace vx::server
