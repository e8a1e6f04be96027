#pragma once
/// @file command_log.h
/// The command log of `voxcast serve --log-commands DIR` (DESIGN.md §5, TR §6.3), written by the
/// server's frontend and read by `voxcast replay`: one file per client connection holding every
/// request it sent, as received (the serialized voxcast.v1.Request body), with its arrival time and
/// the server's session number. The byte layout is documented in docs/REPLAY.md; version 1:
///
///   file    := header record*
///   header  := "VXCMDLOG" (8 bytes) · u32 version (1) · u32 meta_bytes · meta (UTF-8 JSON object)
///   record  := u32 payload_bytes · u8 kind · u8 status · u16 0 · u64 time_us · u64 session ·
///              payload · u32 check
///
/// little-endian; `check` is FNV-1a (32 bit) over kind … payload. Host only; no ZeroMQ here.

#include <chrono>
#include <cstdint>
#include <filesystem>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace vx::net {

inline constexpr char kCommandLogMagic[8] = {'V', 'X', 'C', 'M', 'D', 'L', 'O', 'G'};
inline constexpr std::uint32_t kCommandLogVersion = 1;
/// Bytes before the first record's payload: magic, version, meta length. A record's fixed part.
inline constexpr std::size_t kCommandLogHeaderBytes = 16;
inline constexpr std::size_t kCommandLogRecordBytes = 28;  ///< 4 + 1 + 1 + 2 + 8 + 8 + 4 (check)
/// Limits a reader enforces, so a corrupt length cannot make it allocate gigabytes.
inline constexpr std::uint32_t kMaxCommandLogMetaBytes = 1u << 16;
inline constexpr std::uint32_t kMaxCommandLogPayloadBytes = 4u << 20;  ///< a whole message's limit

enum class LogRecordKind : std::uint8_t {
    /// The body frame of a request as received. `status` is the voxcast.v1.ErrorCode the frontend's
    /// decoder gave it (0: a well-formed request; the frontend may still have refused its content).
    Request = 1,
    /// A serialized voxcast.v1.SeriesSummary of a catalog series the connection opened, written just
    /// before that OpenVolume: the geometry a replay needs to fit recorded cameras to another series.
    Series = 2,
};

struct LogRecord {
    LogRecordKind kind = LogRecordKind::Request;
    std::uint8_t status = 0;
    std::uint64_t timeUs = 0;   ///< arrival, µs after the log's start (its `startedUnixUs`)
    std::uint64_t session = 0;  ///< the server's session number after the request (0: none)
    std::vector<std::uint8_t> payload;
};

/// A log that cannot be written or read: the message names the file, the byte offset and why.
class CommandLogError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// Appends records to a new log file. Each record goes out in one write(2) on an O_APPEND file with
/// no user-space buffer, so a crash of the process loses at most the record being written.
class CommandLogWriter {
public:
    /// Creates `file` (which must not exist) and writes the header with `meta`, a JSON object to
    /// which the writer adds `format`, `startedUnixUs` and `started`. Throws CommandLogError.
    CommandLogWriter(const std::filesystem::path& file, nlohmann::json meta);
    ~CommandLogWriter();
    CommandLogWriter(const CommandLogWriter&) = delete;
    CommandLogWriter& operator=(const CommandLogWriter&) = delete;

    /// Appends one record stamped `at` (on the steady clock; earlier than the start counts as 0).
    /// Throws CommandLogError on a write failure (disk full).
    void append(LogRecordKind kind, std::uint8_t status, std::chrono::steady_clock::time_point at,
                std::uint64_t session, const std::uint8_t* payload, std::size_t bytes);

    const std::filesystem::path& file() const { return mFile; }

private:
    std::filesystem::path mFile;
    int mFd = -1;
    std::chrono::steady_clock::time_point mStart;
    std::vector<std::uint8_t> mBuffer;  // one record being assembled
};

struct CommandLog {
    std::filesystem::path file;
    nlohmann::json meta;
    std::vector<LogRecord> records;
};

/// Reads and checks a whole log: magic, version, lengths, checksums. Throws CommandLogError saying
/// where and why it is unreadable (a truncated file or a corrupt record included); never crashes.
CommandLog readCommandLog(const std::filesystem::path& file);

}  // namespace vx::net
