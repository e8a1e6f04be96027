#include "wire.h"

#include "vx/net/protocol.h"

namespace vx::wire {

namespace v1 = voxcast::v1;

std::vector<std::uint8_t> headerBytes() {
    std::vector<std::uint8_t> h(net::kHeaderBytes);
    for (int i = 0; i < 4; ++i) h[std::size_t(i)] = static_cast<std::uint8_t>(net::kMagic[i]);
    h[4] = net::kProtocolMajor;
    h[5] = net::kProtocolMinor;
    return h;
}

namespace {
DecodedRequest fail(v1::ErrorCode code, std::string message) {
    DecodedRequest d;
    d.code = code;
    d.message = std::move(message);
    return d;
}
}  // namespace

DecodedRequest decodeRequest(std::span<const Bytes> frames) {
    if (frames.empty()) return fail(v1::ERROR_FRAMES, "The message has no frames.");
    int major = 0, minor = 0;
    if (!net::parseHeader(frames[0].data(), frames[0].size(), major, minor))
        return fail(v1::ERROR_BAD_HEADER,
                    "Frame 0 is not a Voxcast header (\"VXCP\", major, minor: 6 bytes).");
    if (major != net::kProtocolMajor)
        return fail(v1::ERROR_VERSION, "The client speaks protocol " + std::to_string(major) + "." +
                                           std::to_string(minor) + "; this server speaks " +
                                           std::to_string(net::kProtocolMajor) + "." +
                                           std::to_string(net::kProtocolMinor) + ".");
    if (frames.size() != std::size_t(net::kRequestFrames))
        return fail(v1::ERROR_FRAMES, "A request has exactly 2 frames (header, body); this one has " +
                                          std::to_string(frames.size()) + ".");
    const Bytes body = frames[1];
    if (body.size() > net::kMaxRequestBodyBytes)
        return fail(v1::ERROR_TOO_LARGE, "The request body is " + std::to_string(body.size()) +
                                             " bytes; the limit is " +
                                             std::to_string(net::kMaxRequestBodyBytes) + ".");
    DecodedRequest d;
    if (!d.request.ParseFromArray(body.data(), static_cast<int>(body.size()))) {
        d.request.Clear();
        d.code = v1::ERROR_BAD_MESSAGE;
        d.message = "The body is not a voxcast.v1.Request.";
        return d;
    }
    if (d.request.body_case() == v1::Request::BODY_NOT_SET) {
        d.code = v1::ERROR_BAD_MESSAGE;
        d.message = "The request names no operation (the body's oneof is empty or unknown).";
        return d;
    }
    d.ok = true;
    return d;
}

DecodedReply decodeReply(std::span<const Bytes> frames) {
    DecodedReply d;
    int major = 0, minor = 0;
    if (frames.empty() || !net::parseHeader(frames[0].data(), frames[0].size(), major, minor)) {
        d.message = "the reply does not start with a Voxcast header";
        return d;
    }
    if (major != net::kProtocolMajor) {
        d.message = "the server speaks protocol " + std::to_string(major) + "." +
                    std::to_string(minor) + "; this client speaks " +
                    std::to_string(net::kProtocolMajor) + "." + std::to_string(net::kProtocolMinor);
        return d;
    }
    if (frames.size() < 2 || frames.size() > 3) {
        d.message = "a reply has 2 or 3 frames; this one has " + std::to_string(frames.size());
        return d;
    }
    if (!d.reply.ParseFromArray(frames[1].data(), static_cast<int>(frames[1].size()))) {
        d.message = "the reply body is not a voxcast.v1.Reply";
        return d;
    }
    const bool isFrame = d.reply.body_case() == v1::Reply::kFrame;
    if (isFrame != (frames.size() == 3)) {
        d.message = "a Frame reply carries its image in frame 2, and only a Frame reply does";
        return d;
    }
    if (isFrame) d.image = frames[2];
    d.ok = true;
    return d;
}

v1::Reply errorReply(std::uint64_t requestId, v1::ErrorCode code, const std::string& message) {
    v1::Reply r;
    r.set_request_id(requestId);
    r.mutable_error()->set_code(code);
    r.mutable_error()->set_message(message);
    return r;
}

std::string errorName(v1::ErrorCode code) { return v1::ErrorCode_Name(code); }

}  // namespace vx::wire
