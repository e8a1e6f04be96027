#pragma once
/// @file client.h
/// The client side of the Voxcast protocol (DESIGN.md §6, docs/SERVER.md): one DEALER socket to a
/// `voxcast serve`, request/reply with timeouts, and reconnection that restores the session (Hello,
/// the opened series, the stored transfer functions) before retrying. Used by the viewer's
/// RenderClient thread and by `voxcast info|render --server`. Host only; no ZeroMQ or protobuf in
/// this header. Not thread-safe: one thread drives one Client.

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "vx/core/math.h"
#include "vx/geometry/camera.h"
#include "vx/tf/transfer_function.h"
#include "vx/volume/segment_stats.h"

namespace vx::net {

/// The server answered with an Error (its code and sentence).
class ServerError : public std::runtime_error {
public:
    ServerError(int code, std::string codeName, const std::string& message)
        : std::runtime_error(message), mCode(code), mCodeName(std::move(codeName)) {}
    int code() const { return mCode; }                        ///< voxcast.v1.ErrorCode
    const std::string& codeName() const { return mCodeName; }  ///< "ERROR_UNKNOWN_SERIES"

private:
    int mCode;
    std::string mCodeName;
};

/// No reply within the timeout, after every reconnection attempt.
class TimeoutError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// The server's security refused the connection: a CurveZMQ key not on its allow-list, or a plain
/// client talking to a CurveZMQ server (or the other way round).
class RefusedError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

enum class Mode { Composite = 0, Maximum = 1, Minimum = 2, Average = 3 };
enum class Codec { Jpeg = 0, Png = 1, RawFloat = 2 };

struct ClientOptions {
    std::string address;         ///< tcp://HOST:PORT or ipc://PATH
    int timeoutMs = 30000;       ///< per request, ms; a load of a large series takes seconds
    int reconnectAttempts = 2;   ///< after a timeout: new socket, session restored, request resent
    std::string serverPublicKey; ///< Z85 (40 characters); empty: no CurveZMQ
    std::string clientSecretKey; ///< Z85; empty with a server key: an ephemeral key pair
    std::string clientName = "voxcast";
    /// Ask for interactive JPEG frames in up to this many strips, decoded on as many threads (the
    /// server encodes them in parallel too): −1 ms or so end to end at 512². 1: one JPEG, no threads.
    int jpegStrips = 1;
};

struct HelloInfo {
    int major = 0, minor = 0;
    std::string server;
    std::vector<std::string> devices;
    int maxImageSide = 0;
    int maxClipPlanes = 0;
    int sessionTimeoutS = 0;
};

struct SeriesSummary {
    std::string id;                 ///< what openVolume and render take
    std::string seriesInstanceUid;  ///< empty for NRRD/NIfTI
    std::string modality, description, scalarType;
    std::array<int, 3> dims{0, 0, 0};
    Vec3d spacing{1, 1, 1};
};

struct VolumeMeta {
    SeriesSummary series;
    Mat4d indexToPatient = Mat4d::identity();
    double valueMin = 0, valueMax = 0;
    /// The label map's segments (VolumeInfo.segments), ascending by label, label 0 (the background)
    /// not listed; empty for a series without one. The statistics are the server's
    /// segmentStatistics; a server older than 1.2 sends label and name only (voxels 0).
    std::vector<SegmentStats> segments;
    std::string device;
    /// The exact histogram of the voxel values (VolumeInfo.histogram in voxcast.proto): equal bins
    /// over [histogramMin, histogramMax], the last one closed. Empty from a server older than 1.1.
    std::vector<std::uint64_t> histogram;
    double histogramMin = 0, histogramMax = 0;
};

/// Progress of a load: the fraction done (0 … 1) and what the server is doing.
using LoadProgressFn = std::function<void(double fraction, const std::string& stage)>;

/// A label's own transfer function in a render request: a TF stored with setTransferFunction.
struct SegmentTfId {
    std::uint32_t label = 0;
    std::uint32_t tfId = 0;
};

/// One frame to render: the fields of the local renderer's options, plus where and how to send it.
struct RenderRequest {
    std::string seriesId;
    Mat4d projection = Mat4d::identity();
    int width = 0, height = 0;
    Mode mode = Mode::Composite;
    float step = 0.5f;
    float ertThreshold = 0.99f;
    bool skip = true, shade = false, preintegrate = false, jitter = false;
    bool float64 = false, hardwareSampler = false;
    std::vector<Vec4d> clipPlanes;
    std::uint32_t tfId = 0;
    /// Segments (composite only, a series with a label map; docs/SEGMENTS.md): labels drawn as empty
    /// space, and labels with a stored TF of their own (the others, 0 included, take tfId's). Needs
    /// a 1.2 server: render() refuses to send them to an older one, which would ignore them.
    std::vector<std::uint32_t> hiddenLabels;
    std::vector<SegmentTfId> segmentTfs;
    bool interactive = true;  ///< interactive frames may be superseded by newer ones
    Codec codec = Codec::Jpeg;
    int quality = 0;  ///< JPEG quality 1…100 or zstd level 1…19; 0: the server's default
};

struct FrameTimes {
    double queueMs = 0, renderMs = 0, encodeMs = 0;  ///< measured by the server
    double serverMs = 0;     ///< arrival to reply leaving the server
    double roundTripMs = 0;  ///< send to reply received, client clock
    double decodeMs = 0;     ///< client decode
};

struct RenderResult {
    std::uint64_t requestId = 0;
    bool superseded = false;          ///< replaced by a newer interactive request before it ran
    std::uint64_t supersededBy = 0;
    int width = 0, height = 0;
    Codec codec = Codec::Jpeg;
    std::vector<std::uint8_t> rgba8;  ///< JPEG (α = 255) or PNG (pre-multiplied) frames
    std::vector<float> rgba;          ///< RawFloat frames: pre-multiplied float RGBA
    std::size_t encodedBytes = 0;
    int jpegStrips = 1;               ///< JPEG frames: the strips it came in (ClientOptions::jpegStrips)
    FrameTimes times;
    std::string device;
    std::uint64_t samples = 0;
};

/// The server's one-click navigation to a segment (Navigate, protocol 1.3): what
/// vx::navigateToSegment computed there on the series' label map and CT.
struct NavigationResult {
    int label = 0;
    Mat4d projection = Mat4d::identity();  ///< P for the width × height asked for, volume → image
    std::vector<Vec4d> clipPlanes;         ///< volume index space; visible iff π·(p, 1) > 0
    CameraParams camera;                   ///< perspective, patient space (LPS, mm)
    double azimuthDeg = 0, elevationDeg = 0;  ///< of the view direction (the `--view` convention)
    double occlusionMm = 0;                ///< the chosen direction's mean weighted occluder length
};

class Client {
public:
    /// Connects (lazily: the first request sends Hello). Throws std::invalid_argument for a bad
    /// address or key.
    explicit Client(ClientOptions options);
    ~Client();
    Client(const Client&) = delete;
    Client& operator=(const Client&) = delete;

    HelloInfo hello();
    std::vector<SeriesSummary> listSeries();
    /// Opens a series (OpenVolume). With `progress`, the server reports the load (LoadProgress)
    /// and `progress` hears each report, on the calling thread, before this returns: fractions
    /// 0 … 1 that never decrease and a stage for a person. None when the series is resident.
    VolumeMeta openVolume(const std::string& seriesId, const LoadProgressFn& progress = {});
    void setTransferFunction(std::uint32_t tfId, const TransferFunction& tf);
    /// Sends one frame and waits for its image (or its 'superseded' answer). Throws ServerError
    /// for an Error reply, TimeoutError when the server stays silent, std::invalid_argument for
    /// segment fields to a server older than 1.2.
    RenderResult render(const RenderRequest& request);
    /// Sends without waiting; returns the request id. Pair with receiveRender().
    std::uint64_t sendRender(const RenderRequest& request);
    /// The next answer to a sendRender(), in arrival order. Throws ServerError (the error carries
    /// the request's code), TimeoutError after timeoutMs.
    RenderResult receiveRender(int timeoutMs);
    /// One-click navigation to segment `label` of an opened series, for a width × height view
    /// (Navigate). Throws ServerError for an Error reply (a label not in the map, label 0, a
    /// series without one, a bad size, a series not opened), TimeoutError, and
    /// std::invalid_argument for a server older than 1.3 (which has no such request).
    NavigationResult navigate(const std::string& seriesId, int label, int width, int height);
    /// HelloReply.minor of the server (says Hello first if no session is up yet).
    int serverMinor();
    void close(const std::string& seriesId);
    /// The server's Stats as JSON: {devices: [{name, budgetBytes, usedBytes, resident, queued,
    /// renders, loads, evictions, batches, batchedFrames, rendersPerSecond, queuedPeak, busyMs}],
    /// sessions, requests, errors, superseded, seriesSessions, uptimeMs}.
    nlohmann::json stats();
    void ping();

    /// Sends raw frames (tests and tools: malformed input) and returns the raw reply frames, or an
    /// empty vector on timeout.
    std::vector<std::vector<std::uint8_t>> exchangeRaw(
        const std::vector<std::vector<std::uint8_t>>& frames, int timeoutMs);

private:
    struct Impl;
    std::unique_ptr<Impl> mImpl;
};

}  // namespace vx::net
