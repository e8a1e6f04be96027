#pragma once
// The messages the server's threads exchange over inproc sockets (STYLE.md G12). Each is a C++
// object handed over whole: packObject wraps it in a zero-copy ZeroMQ message whose free function
// deletes it, so an object still in flight when the context shuts down is freed, never leaked; the
// receiver moves the contents out. One socket carries one message type.
#include <chrono>
#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include <zmq.hpp>

#include "catalog.h"
#include "voxcast.pb.h"
#include "vx/geometry/navigate.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/tf/transfer_function.h"

namespace vx::server {

using Clock = std::chrono::steady_clock;

inline double msBetween(Clock::time_point a, Clock::time_point b) {
    return std::chrono::duration<double, std::milli>(b - a).count();
}

/// Who a reply goes to.
struct ReplyTo {
    std::string routingId;  ///< the ROUTER identity of the client's connection
    std::uint64_t requestId = 0;
    std::uint64_t session = 0;
    Clock::time_point arrived{};
};

/// A frame to render (validated).
struct RenderJob {
    ReplyTo to;
    std::string seriesId;
    RenderOptions options;
    std::shared_ptr<const TransferFunction> tf;
    /// The labels with a TF of their own (options.hiddenLabels holds the hidden ones), sorted by
    /// label: the session's stored objects, one per content (Frontend::sharedTf), so that batching
    /// compares them by identity. The device copies them into options.segmentTfs just before it
    /// renders, so a queued frame holds pointers, not copies.
    std::vector<std::pair<int, std::shared_ptr<const TransferFunction>>> segmentTfs;
    bool labelled = false;  ///< the series has a label map (its frames share one TF per launch)
    bool interactive = true;
    bool hardwareSampler = false;
    voxcast::v1::Codec codec = voxcast::v1::CODEC_JPEG;
    int quality = 0;
    int jpegStrips = 1;  ///< JPEG frames: the most strips the client decodes (Render.jpeg_strips)
};

/// Load a series (after dropping `evict`), then answer the OpenVolume requests waiting for it.
struct LoadJob {
    const CatalogEntry* entry = nullptr;
    std::vector<std::string> evict;
    bool wantSegments = false;  ///< compute the label map's statistics (the frontend has none yet)
};

/// One-click navigation to a segment (Navigate, validated): computed on the device that holds the
/// series, with its label map and its CT (vx::navigateToSegment), and answered from there.
struct NavigateJob {
    ReplyTo to;
    std::string seriesId;
    SegmentStats target;  ///< the frontend's statistics of the label (mSegments)
    NavigationOptions options;
};

/// Renders of one series that share a launch (batching.h).
using RenderBatch = std::vector<RenderJob>;

/// Frontend → device: the next work, one load, one navigation or the batches of one or more
/// series (at most one batch per series; a GPU renders them side by side).
struct DeviceWork {
    std::variant<LoadJob, NavigateJob, std::vector<RenderBatch>> work;
};

/// Device → encoder: a rendered frame.
struct EncodeJob {
    RenderJob job;
    int device = 0;
    std::string deviceName;
    std::vector<float> rgba;          ///< float frames (CPU; GPU raw-float)
    std::vector<std::uint8_t> rgba8;  ///< 8-bit frames (GPU batches)
    double queueMs = 0, renderMs = 0;
    std::uint64_t samples = 0;
};

/// Anything → frontend.
/// Where the render time of a device's work went (DeviceStats' launches … exact_frames).
struct RenderTimes {
    std::uint64_t launches = 0, exactFrames = 0;
    double renderMs = 0, kernelMs = 0, prepareMs = 0;
    void add(const RenderTimes& o) {
        launches += o.launches;
        exactFrames += o.exactFrames;
        renderMs += o.renderMs;
        kernelMs += o.kernelMs;
        prepareMs += o.prepareMs;
    }
};
struct Ready {  ///< a device is idle and takes the next work
    int device = 0;
    RenderTimes done;  ///< the render work just finished (none after a load)
    /// Series whose footprint on the device grew in that work, with their bytes now: a GPU
    /// renderer's per-launch buffers (the rays' intervals and runs, the frames' output) are sized
    /// by its largest launch yet, which the estimate at load cannot know.
    std::vector<std::pair<std::string, std::uint64_t>> grown;
};
struct LoadDone {
    int device = 0;
    std::string seriesId;
    bool ok = false;
    std::uint64_t bytes = 0;
    std::string error;
    std::vector<std::string> evicted;
    /// The statistics of the series' label map, when the load was asked for them (wantSegments).
    std::shared_ptr<const std::vector<SegmentStats>> segments;
};
struct LoadProgressed {  ///< a load in progress (throttled by the device: ProgressThrottle)
    int device = 0;
    std::string seriesId;
    double fraction = 0;  ///< of the whole load, 0 … 1
    std::string stage;
};
struct Outgoing {  ///< a reply to send (serialized by the frontend)
    ReplyTo to;
    voxcast::v1::Reply reply;
    std::vector<std::uint8_t> image;
    int renderedOn = -1;  ///< device index when this is a rendered frame
};
struct Event {
    std::variant<Ready, LoadDone, LoadProgressed, Outgoing> body;
};

template <class T> zmq::message_t packObject(T&& obj) {
    auto* p = new std::decay_t<T>(std::forward<T>(obj));
    return zmq::message_t(p, sizeof(*p), [](void*, void* hint) { delete static_cast<std::decay_t<T>*>(hint); }, p);
}

template <class T> T unpackObject(zmq::message_t& m) {
    return std::move(*static_cast<T*>(m.data()));
}

template <class T> void sendObject(zmq::socket_t& s, T&& obj) {
    zmq::message_t m = packObject(std::forward<T>(obj));
    (void)s.send(m, zmq::send_flags::none);
}

}  // namespace vx::server
