#pragma once
/// @file protocol.h
/// The constants of the Voxcast wire protocol (DESIGN.md §6, docs/SERVER.md), in one place for the
/// server, the client library and the fuzz target (STYLE.md G13). The schema itself is
/// common/proto/voxcast.proto (package voxcast.v1). Host only; no ZeroMQ or protobuf here.

#include <cstddef>
#include <cstdint>

namespace vx::net {

/// Frame 0 of every message: the magic, then the major and minor version, one byte each.
inline constexpr char kMagic[4] = {'V', 'X', 'C', 'P'};
inline constexpr std::uint8_t kProtocolMajor = 1;
/// 1.1: VolumeInfo.histogram, LoadProgress; 1.2: segments, JPEG strips; 1.3: Navigate.
inline constexpr std::uint8_t kProtocolMinor = 3;
inline constexpr std::size_t kHeaderBytes = 6;

/// Frames of a message as the peer's socket sees them (a DEALER: no routing identity).
inline constexpr int kRequestFrames = 2;  ///< header, body
inline constexpr int kReplyFrames = 2;    ///< header, body (+1 image frame after a Frame body)

/// Largest request body the server parses, bytes (a 4096-point TF is ~170 kB).
inline constexpr std::size_t kMaxRequestBodyBytes = 1u << 20;
/// Largest whole message the server's socket accepts, bytes (ZMQ_MAXMSGSIZE: a peer that sends more
/// is disconnected, as such a message cannot be a Voxcast request).
inline constexpr std::int64_t kMaxMessageBytes = std::int64_t(4) << 20;

/// Limits per request and session.
inline constexpr int kMaxTfPoints = 4096;
inline constexpr int kMaxTfsPerSession = 64;
inline constexpr int kMaxOpenSeriesPerSession = 16;
inline constexpr int kMaxSessions = 1024;
/// Entries of Render.hidden_labels and of Render.segment_tfs, each: one per label, the background
/// included (a label map holds at most 255 labels besides it).
inline constexpr int kMaxSegmentEntries = 256;
/// The first minor version whose servers understand Render's segment fields (1.2).
inline constexpr std::uint8_t kSegmentsMinor = 2;
/// The first minor version whose servers answer Navigate (1.3); an older one answers
/// ERROR_BAD_MESSAGE.
inline constexpr std::uint8_t kNavigateMinor = 3;
inline constexpr std::size_t kMaxIdBytes = 256;  ///< series ids (a DICOM UID is ≤ 64)

/// Default image side limit of `voxcast serve` (--max-image-side), pixels.
inline constexpr int kDefaultMaxImageSide = 4096;
/// Default idle time after which the server frees a silent session (--session-timeout), seconds.
inline constexpr int kDefaultSessionTimeoutS = 60;

/// Whether `header` (kHeaderBytes long) is a Voxcast header; `major` receives its major version.
inline bool parseHeader(const void* data, std::size_t size, int& major, int& minor) {
    if (size != kHeaderBytes) return false;
    const auto* p = static_cast<const unsigned char*>(data);
    for (int i = 0; i < 4; ++i)
        if (p[i] != static_cast<unsigned char>(kMagic[i])) return false;
    major = p[4];
    minor = p[5];
    return true;
}

}  // namespace vx::net
