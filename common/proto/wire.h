#pragma once
// The framing of the Voxcast protocol (docs/SERVER.md): header frame, protobuf body, optional image
// frame. Byte-level, with no socket in sight, so the server, the client library and the fuzz target
// share one decoder. Host only.
#include <cstdint>
#include <span>
#include <string>
#include <vector>

#include "voxcast.pb.h"

namespace vx::wire {

using Bytes = std::span<const std::uint8_t>;

/// The 6-byte header frame of this build's protocol version.
std::vector<std::uint8_t> headerBytes();

/// A request read off the wire, or why it could not be.
struct DecodedRequest {
    bool ok = false;
    voxcast::v1::ErrorCode code = voxcast::v1::ERROR_UNSPECIFIED;
    std::string message;            ///< one sentence, for the Error reply
    voxcast::v1::Request request;   ///< valid when ok; request_id may be set even when not ok
};

/// Decodes the frames of a request as the client sent them (routing identity removed): checks the
/// header (magic, major version), the frame count, the body size, then parses the body and
/// requires one of the request kinds. Never throws.
DecodedRequest decodeRequest(std::span<const Bytes> frames);

/// A reply read off the wire by a client.
struct DecodedReply {
    bool ok = false;
    std::string message;
    voxcast::v1::Reply reply;
    Bytes image;  ///< frame 2 of a Frame reply
};

/// Decodes a reply's frames (header, body[, image]). Never throws.
DecodedReply decodeReply(std::span<const Bytes> frames);

/// An Error reply body.
voxcast::v1::Reply errorReply(std::uint64_t requestId, voxcast::v1::ErrorCode code,
                              const std::string& message);

/// The name of an error code ("ERROR_UNKNOWN_SERIES").
std::string errorName(voxcast::v1::ErrorCode code);

}  // namespace vx::wire
