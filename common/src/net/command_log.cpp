#include "vx/net/command_log.h"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <ctime>
#include <fstream>
#include <iterator>

#include "vx/core/utc_time.h"

namespace vx::net {

namespace {

std::uint32_t fnv1a32(const std::uint8_t* p, std::size_t n) {
    std::uint32_t h = 2166136261u;  // FNV-1a 32 offset basis
    for (std::size_t i = 0; i < n; ++i) {
        h ^= p[i];
        h *= 16777619u;
    }
    return h;
}

void putLe(std::vector<std::uint8_t>& out, std::uint64_t v, int bytes) {
    for (int i = 0; i < bytes; ++i) out.push_back(static_cast<std::uint8_t>(v >> (8 * i)));
}

std::uint64_t getLe(const std::uint8_t* p, int bytes) {
    std::uint64_t v = 0;
    for (int i = 0; i < bytes; ++i) v |= std::uint64_t(p[i]) << (8 * i);
    return v;
}

/// write(2) until everything is out (a signal may interrupt it part-way).
bool writeAll(int fd, const std::uint8_t* p, std::size_t n) {
    while (n > 0) {
        const ssize_t w = ::write(fd, p, n);
        if (w < 0) {
            if (errno == EINTR) continue;
            return false;
        }
        p += w;
        n -= std::size_t(w);
    }
    return true;
}


}  // namespace

CommandLogWriter::CommandLogWriter(const std::filesystem::path& file, nlohmann::json meta)
    : mFile(file), mStart(std::chrono::steady_clock::now()) {
    const auto wall = std::chrono::system_clock::now();
    const auto unixUs = std::chrono::duration_cast<std::chrono::microseconds>(wall.time_since_epoch()).count();
    meta["format"] = "voxcast.cmdlog/1";
    meta["startedUnixUs"] = unixUs;
    meta["started"] = utcTimestamp(std::chrono::system_clock::to_time_t(wall));
    const std::string text = meta.dump();
    if (text.size() > kMaxCommandLogMetaBytes) throw CommandLogError(file.string() + ": log metadata too large");
    mFd = ::open(file.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_APPEND | O_CLOEXEC, 0644);
    if (mFd < 0) throw CommandLogError("cannot create command log " + file.string() + ": " + std::strerror(errno));
    std::vector<std::uint8_t> h(kCommandLogMagic, kCommandLogMagic + 8);
    putLe(h, kCommandLogVersion, 4);
    putLe(h, text.size(), 4);
    h.insert(h.end(), text.begin(), text.end());
    if (!writeAll(mFd, h.data(), h.size())) {
        const std::string why = std::strerror(errno);
        ::close(mFd);
        mFd = -1;
        throw CommandLogError("cannot write command log " + file.string() + ": " + why);
    }
}

CommandLogWriter::~CommandLogWriter() {
    if (mFd >= 0) ::close(mFd);
}

void CommandLogWriter::append(LogRecordKind kind, std::uint8_t status, std::chrono::steady_clock::time_point at,
                              std::uint64_t session, const std::uint8_t* payload, std::size_t bytes) {
    if (bytes > kMaxCommandLogPayloadBytes) throw CommandLogError(mFile.string() + ": record too large to log");
    const auto us = std::chrono::duration_cast<std::chrono::microseconds>(at - mStart).count();
    mBuffer.clear();
    putLe(mBuffer, bytes, 4);
    mBuffer.push_back(static_cast<std::uint8_t>(kind));
    mBuffer.push_back(status);
    putLe(mBuffer, 0, 2);
    putLe(mBuffer, std::uint64_t(us < 0 ? 0 : us), 8);
    putLe(mBuffer, session, 8);
    mBuffer.insert(mBuffer.end(), payload, payload + bytes);
    putLe(mBuffer, fnv1a32(mBuffer.data() + 4, mBuffer.size() - 4), 4);
    if (!writeAll(mFd, mBuffer.data(), mBuffer.size()))
        throw CommandLogError("cannot append to command log " + mFile.string() + ": " + std::strerror(errno));
}

CommandLog readCommandLog(const std::filesystem::path& file) {
    std::ifstream in(file, std::ios::binary);
    if (!in) throw CommandLogError(file.string() + ": cannot open the command log");
    const std::vector<std::uint8_t> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string name = file.string();
    auto fail = [&](std::size_t at, const std::string& why) -> CommandLogError {
        return CommandLogError(name + ": " + why + " (at byte " + std::to_string(at) + " of " +
                               std::to_string(bytes.size()) + ")");
    };
    if (bytes.size() < kCommandLogHeaderBytes || std::memcmp(bytes.data(), kCommandLogMagic, 8) != 0)
        throw CommandLogError(name + ": not a Voxcast command log (no VXCMDLOG header)");
    const auto version = std::uint32_t(getLe(bytes.data() + 8, 4));
    if (version != kCommandLogVersion)
        throw CommandLogError(name + ": command-log format version " + std::to_string(version) +
                              "; this build reads version " + std::to_string(kCommandLogVersion));
    const auto metaBytes = std::uint32_t(getLe(bytes.data() + 12, 4));
    if (metaBytes > kMaxCommandLogMetaBytes || kCommandLogHeaderBytes + metaBytes > bytes.size())
        throw fail(12, "truncated or corrupt header (metadata of " + std::to_string(metaBytes) + " bytes)");
    CommandLog log;
    log.file = file;
    log.meta = nlohmann::json::parse(bytes.begin() + kCommandLogHeaderBytes,
                                     bytes.begin() + std::ptrdiff_t(kCommandLogHeaderBytes + metaBytes), nullptr,
                                     false);
    if (!log.meta.is_object()) throw fail(kCommandLogHeaderBytes, "the header's metadata is not a JSON object");
    std::size_t at = kCommandLogHeaderBytes + metaBytes;
    while (at < bytes.size()) {
        const std::size_t index = log.records.size();
        const std::string which = "record " + std::to_string(index);
        if (bytes.size() - at < kCommandLogRecordBytes)
            throw fail(at, "truncated: " + which + " is cut short in its fixed fields");
        const auto payloadBytes = std::uint32_t(getLe(&bytes[at], 4));
        if (payloadBytes > kMaxCommandLogPayloadBytes)
            throw fail(at, "corrupt: " + which + " claims a payload of " + std::to_string(payloadBytes) + " bytes");
        if (bytes.size() - at < kCommandLogRecordBytes + payloadBytes)
            throw fail(at, "truncated: " + which + " needs " + std::to_string(kCommandLogRecordBytes + payloadBytes) +
                               " bytes, " + std::to_string(bytes.size() - at) + " are left");
        const std::uint8_t* r = &bytes[at];
        const std::size_t checked = 20 + std::size_t(payloadBytes);
        if (fnv1a32(r + 4, checked) != std::uint32_t(getLe(r + 4 + checked, 4)))
            throw fail(at, "corrupt: " + which + " fails its checksum");
        LogRecord rec;
        if (r[4] != std::uint8_t(LogRecordKind::Request) && r[4] != std::uint8_t(LogRecordKind::Series))
            throw fail(at, "corrupt: " + which + " has unknown kind " + std::to_string(int(r[4])));
        rec.kind = static_cast<LogRecordKind>(r[4]);
        rec.status = r[5];
        rec.timeUs = getLe(r + 8, 8);
        rec.session = getLe(r + 16, 8);
        rec.payload.assign(r + 24, r + 24 + payloadBytes);
        if (!log.records.empty() && rec.timeUs < log.records.back().timeUs)
            throw fail(at, "corrupt: " + which + " goes back in time");
        log.records.push_back(std::move(rec));
        at += kCommandLogRecordBytes + payloadBytes;
    }
    return log;
}

}  // namespace vx::net
