// libFuzzer target: a request as the server's frontend reads it (framing, protobuf decoding) and
// every validation the frontend applies before anything is queued (server/src/validate.h). Any crash,
// sanitizer report or exception escaping here is a bug: the server must answer all input.
#include <cstdint>
#include <vector>

#include "fuzz_frames.h"
#include "validate.h"
#include "wire.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
    const auto frames = vx::fuzz::splitFrames(data, size);
    const vx::wire::DecodedRequest d = vx::wire::decodeRequest(frames);
    if (!d.ok) {
        if (d.message.empty()) __builtin_trap();  // every refusal names its reason
        return 0;
    }
    const auto& req = d.request;
    switch (req.body_case()) {
        case voxcast::v1::Request::kRender: {
            const auto v = vx::server::toRenderOptions(req.render(), vx::server::RenderLimits{4096});
            (void)v;
            (void)vx::server::plausibleId(req.render().series_id());
            // The segment fields, for a series without a label map and for one with labels 1 and 5.
            (void)vx::server::toSegmentOrder(req.render(), nullptr);
            static const std::vector<vx::SegmentStats> segments = [] {
                std::vector<vx::SegmentStats> s(2);
                s[0].label = 1;
                s[1].label = 5;
                return s;
            }();
            (void)vx::server::toSegmentOrder(req.render(), &segments);
            break;
        }
        case voxcast::v1::Request::kSetTransferFunction: {
            const auto v = vx::server::toTransferFunction(req.set_transfer_function());
            if (const auto* tf = std::get_if<vx::TransferFunction>(&v)) {
                // A stored TF is evaluated by the renderer's table builders: exercise them too.
                (void)tf->evaluate(0.5 * (tf->xMin() + tf->xMax()));
                (void)vx::buildLut1D(*tf, tf->xMin() - 1, tf->xMax() + 1, 64);
            }
            break;
        }
        case voxcast::v1::Request::kNavigate: {
            const auto v = vx::server::toNavigateOrder(req.navigate(), vx::server::RenderLimits{4096});
            if (const auto* order = std::get_if<vx::server::NavigateOrder>(&v)) {
                static const std::vector<vx::SegmentStats> segments = [] {
                    std::vector<vx::SegmentStats> s(2);
                    s[0].label = 1;
                    s[1].label = 5;
                    return s;
                }();
                (void)vx::server::navigationTarget(*order, nullptr);
                (void)vx::server::navigationTarget(*order, &segments);
            }
            break;
        }
        case voxcast::v1::Request::kOpenVolume: (void)vx::server::plausibleId(req.open_volume().series_id()); break;
        case voxcast::v1::Request::kClose: (void)vx::server::plausibleId(req.close().series_id()); break;
        default: break;
    }
    // The reply path: an error reply for this request must serialize.
    (void)vx::wire::errorReply(req.request_id(), voxcast::v1::ERROR_INVALID_ARGUMENT, "x").SerializeAsString();
    return 0;
}
