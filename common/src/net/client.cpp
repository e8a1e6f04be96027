#include "vx/net/client.h"

#include <algorithm>
#include <chrono>
#include <cstring>
#include <deque>
#include <map>
#include <optional>

#include <zmq.hpp>

#include "vx/core/thread_pool.h"
#include "vx/net/image_codec.h"
#include "vx/net/protocol.h"
#include "wire.h"

namespace vx::net {

namespace v1 = voxcast::v1;
using Clock = std::chrono::steady_clock;

namespace {

double msSince(Clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

[[noreturn]] void throwServerError(const v1::Error& e) {
    throw ServerError(static_cast<int>(e.code()), wire::errorName(e.code()), e.message());
}

SeriesSummary fromProto(const v1::SeriesSummary& s) {
    SeriesSummary o;
    o.id = s.id();
    o.seriesInstanceUid = s.series_instance_uid();
    o.modality = s.modality();
    o.description = s.description();
    o.scalarType = s.scalar_type();
    for (int i = 0; i < 3 && i < s.dims_size(); ++i) o.dims[std::size_t(i)] = s.dims(i);
    if (s.spacing_size() == 3) o.spacing = Vec3d(s.spacing(0), s.spacing(1), s.spacing(2));
    return o;
}

SegmentStats fromProto(const v1::Segment& s) {
    SegmentStats o;
    o.label = int(s.label());
    o.name = s.name();
    o.colour = Vec3d(s.r(), s.g(), s.b());
    o.voxels = s.voxel_count();
    for (int k = 0; k < 3; ++k) {
        if (s.box_min_size() == 3) o.boxMin[std::size_t(k)] = s.box_min(k);
        if (s.box_max_size() == 3) o.boxMax[std::size_t(k)] = s.box_max(k);
        if (s.centroid_size() == 3) o.centroid[k] = s.centroid(k);
        if (s.centroid_patient_size() == 3) o.centroidPatient[k] = s.centroid_patient(k);
    }
    return o;
}

v1::Codec toProto(Codec c) {
    switch (c) {
        case Codec::Png: return v1::CODEC_PNG;
        case Codec::RawFloat: return v1::CODEC_RAW_FLOAT;
        case Codec::Jpeg: break;
    }
    return v1::CODEC_JPEG;
}

}  // namespace

struct Client::Impl {
    ClientOptions opts;
    zmq::context_t ctx{1};
    std::optional<zmq::socket_t> sock;
    // Handshake failures of `sock` (a refused key): a ZeroMQ socket monitor, read by this thread.
    std::optional<zmq::socket_t> monitor;
    int monitorCount = 0;
    bool helloDone = false;
    std::uint64_t nextId = 1;
    // What a reconnection restores: the opened series and the stored TFs, in order.
    std::vector<std::string> opened;
    std::map<std::uint32_t, v1::SetTransferFunction> tfs;
    // Replies that arrived while a synchronous call waited for another id.
    std::deque<std::pair<wire::DecodedReply, std::vector<zmq::message_t>>> pendingRenders;
    std::map<std::uint64_t, Clock::time_point> renderSent;
    std::array<std::uint8_t, 32> pub{}, sec{};
    int serverMinor = -1;  ///< HelloReply.minor of the session's server (−1 before the first Hello)
    std::unique_ptr<ThreadPool> stripPool;  // decodes JPEG strips; made at the first striped frame

    explicit Impl(ClientOptions o) : opts(std::move(o)) {
        if (opts.address.rfind("tcp://", 0) != 0 && opts.address.rfind("ipc://", 0) != 0 &&
            opts.address.rfind("inproc://", 0) != 0)
            throw std::invalid_argument("a server address is tcp://HOST:PORT or ipc://PATH (got '" +
                                        opts.address + "')");
        if (!opts.serverPublicKey.empty()) {
            if (opts.serverPublicKey.size() != 40)
                throw std::invalid_argument("the server's public key must be 40 Z85 characters");
            char p[41], s[41];
            if (opts.clientSecretKey.empty()) {
                if (zmq_curve_keypair(p, s) != 0)
                    throw std::invalid_argument("this libzmq has no CurveZMQ (zmq_has(\"curve\"))");
                opts.clientSecretKey = s;
            }
            if (opts.clientSecretKey.size() != 40 ||
                zmq_curve_public(p, opts.clientSecretKey.c_str()) != 0)
                throw std::invalid_argument("the client's secret key must be 40 Z85 characters");
        }
        connect();
    }

    void connect() {
        monitor.reset();
        sock.emplace(ctx, zmq::socket_type::dealer);
        sock->set(zmq::sockopt::linger, 0);
        sock->set(zmq::sockopt::rcvhwm, 1000);
        if (!opts.serverPublicKey.empty()) {
            char p[41];
            zmq_curve_public(p, opts.clientSecretKey.c_str());
            sock->set(zmq::sockopt::curve_serverkey, opts.serverPublicKey);
            sock->set(zmq::sockopt::curve_publickey, std::string(p, 40));
            sock->set(zmq::sockopt::curve_secretkey, opts.clientSecretKey);
        }
        const std::string monitorEndpoint =
            "inproc://vx-client-monitor-" + std::to_string(reinterpret_cast<std::uintptr_t>(this)) + "-" +
            std::to_string(++monitorCount);
        if (zmq_socket_monitor(sock->handle(), monitorEndpoint.c_str(),
                               ZMQ_EVENT_HANDSHAKE_FAILED_AUTH | ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL) == 0) {
            monitor.emplace(ctx, zmq::socket_type::pair);
            monitor->set(zmq::sockopt::linger, 0);
            monitor->connect(monitorEndpoint);
        }
        try {
            sock->connect(opts.address);
        } catch (const zmq::error_t& e) {
            throw std::invalid_argument("cannot connect to '" + opts.address + "': " + e.what());
        }
        helloDone = false;
    }

    /// Throws RefusedError for a handshake failure the monitor reported.
    void checkMonitor() {
        zmq::message_t event, endpoint;
        if (!monitor || !monitor->recv(event, zmq::recv_flags::dontwait)) return;
        if (event.more()) (void)monitor->recv(endpoint, zmq::recv_flags::none);
        std::uint16_t id = 0;
        if (event.size() >= 2) std::memcpy(&id, event.data(), 2);
        if (id == ZMQ_EVENT_HANDSHAKE_FAILED_AUTH)
            throw RefusedError("the server at " + opts.address +
                               " refused this client's CurveZMQ key (not on its allow-list)");
        if (id == ZMQ_EVENT_HANDSHAKE_FAILED_PROTOCOL)
            throw RefusedError("the handshake with " + opts.address + " failed: " +
                               (opts.serverPublicKey.empty()
                                    ? "the server may require CurveZMQ (give its public key, --server-key)"
                                    : "the server may not use CurveZMQ, or its key is not the one given"));
    }

    std::uint64_t send(v1::Request& req) {
        req.set_request_id(nextId++);
        const auto header = wire::headerBytes();
        const std::string body = req.SerializeAsString();
        sock->send(zmq::buffer(header), zmq::send_flags::sndmore);
        sock->send(zmq::buffer(body), zmq::send_flags::none);
        return req.request_id();
    }

    /// Receives one reply within `timeoutMs`; nullopt on timeout. Unreadable replies are errors.
    std::optional<std::pair<wire::DecodedReply, std::vector<zmq::message_t>>> receive(int timeoutMs) {
        const auto deadline = Clock::now() + std::chrono::milliseconds(timeoutMs);
        while (true) {
            zmq::pollitem_t items[] = {{sock->handle(), 0, ZMQ_POLLIN, 0},
                                       {monitor ? monitor->handle() : nullptr, 0, ZMQ_POLLIN, 0}};
            const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
            if (zmq::poll(items, monitor ? 2 : 1, std::chrono::milliseconds(std::max<std::int64_t>(0, left.count()))) <= 0)
                return std::nullopt;
            if (items[0].revents & ZMQ_POLLIN) break;
            checkMonitor();
        }
        std::vector<zmq::message_t> frames;
        while (true) {
            zmq::message_t m;
            if (!sock->recv(m, zmq::recv_flags::none)) return std::nullopt;
            const bool more = m.more();
            frames.push_back(std::move(m));
            if (!more) break;
        }
        std::vector<wire::Bytes> spans;
        for (auto& f : frames) spans.emplace_back(static_cast<const std::uint8_t*>(f.data()), f.size());
        wire::DecodedReply d = wire::decodeReply(spans);
        if (!d.ok) throw std::runtime_error("unreadable reply from " + opts.address + ": " + d.message);
        return std::make_pair(std::move(d), std::move(frames));
    }

    bool isRenderReply(const v1::Reply& r) const {
        return renderSent.count(r.request_id()) != 0;
    }

    /// Sends `req` and waits for the reply with its id; replies to pending sendRender()s are kept.
    /// Interim LoadProgress replies of that id go to `progress` (when given) and restart the
    /// timeout: a long load that reports is alive. Reconnects and restores the session on a
    /// timeout or when the server forgot the session.
    std::pair<wire::DecodedReply, std::vector<zmq::message_t>> call(v1::Request req, bool needSession = true,
                                                                     const LoadProgressFn& progress = {}) {
        for (int attempt = 0;; ++attempt) {
            if (needSession && !helloDone) establish();
            const std::uint64_t id = send(req);
            auto deadline = Clock::now() + std::chrono::milliseconds(opts.timeoutMs);
            bool timedOut = false;
            while (true) {
                const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
                auto got = receive(int(std::max<std::int64_t>(0, left.count())));
                if (!got) { timedOut = true; break; }
                const v1::Reply& r = got->first.reply;
                if (r.request_id() == id && r.has_load_progress()) {
                    deadline = Clock::now() + std::chrono::milliseconds(opts.timeoutMs);
                    if (progress) progress(std::clamp(r.load_progress().fraction(), 0.0, 1.0), r.load_progress().stage());
                    continue;
                }
                if (r.request_id() == id) {
                    if (needSession && r.has_error() && r.error().code() == v1::ERROR_NO_SESSION &&
                        attempt < opts.reconnectAttempts) {
                        helloDone = false;  // the server freed the session (timeout); restore it
                        break;
                    }
                    return std::move(*got);
                }
                if (isRenderReply(r)) pendingRenders.push_back(std::move(*got));
                // Anything else answers a request abandoned after a timeout: drop it.
            }
            if (timedOut) {
                if (attempt >= opts.reconnectAttempts)
                    throw TimeoutError("no reply from " + opts.address + " within " +
                                       std::to_string(opts.timeoutMs) + " ms" +
                                       (opts.serverPublicKey.empty()
                                            ? std::string()
                                            : " (if the server refused this client's key, it never answers)"));
                connect();
                renderSent.clear();
                pendingRenders.clear();
            }
        }
    }

    /// Hello, then the opened series and stored TFs of the session being restored.
    v1::HelloReply establish() {
        try {
            return establishOnce();
        } catch (...) {
            helloDone = false;  // the next request tries again
            throw;
        }
    }

    v1::HelloReply establishOnce() {
        helloDone = true;  // before the calls below, which need a session
        v1::Request h;
        h.mutable_hello()->set_client_name(opts.clientName);
        auto hr = call(h, false);
        if (hr.first.reply.has_error()) {
            helloDone = false;
            throwServerError(hr.first.reply.error());
        }
        serverMinor = int(hr.first.reply.hello().minor());
        for (const auto& s : opened) {
            v1::Request o;
            o.mutable_open_volume()->set_series_id(s);
            auto r = call(o, false);
            if (r.first.reply.has_error()) throwServerError(r.first.reply.error());
        }
        for (const auto& [id, tf] : tfs) {
            v1::Request t;
            *t.mutable_set_transfer_function() = tf;
            auto r = call(t, false);
            if (r.first.reply.has_error()) throwServerError(r.first.reply.error());
        }
        return hr.first.reply.hello();
    }

    v1::Request renderRequest(const RenderRequest& q) const {
        // An older server would ignore the segment fields and draw what the user hid.
        if ((!q.hiddenLabels.empty() || !q.segmentTfs.empty()) && serverMinor < int(kSegmentsMinor))
            throw std::invalid_argument("the server at " + opts.address + " speaks protocol 1." +
                                        std::to_string(serverMinor) +
                                        ", which has no segments: hidden labels and segment TFs need 1." +
                                        std::to_string(int(kSegmentsMinor)));
        v1::Request req;
        v1::Render& r = *req.mutable_render();
        r.set_series_id(q.seriesId);
        for (int i = 0; i < 16; ++i) r.add_projection(q.projection.m[i / 4][i % 4]);
        r.set_width(static_cast<std::uint32_t>(std::max(0, q.width)));
        r.set_height(static_cast<std::uint32_t>(std::max(0, q.height)));
        r.set_mode(static_cast<v1::Mode>(static_cast<int>(q.mode)));
        r.set_step(q.step);
        r.set_ert_threshold(q.ertThreshold);
        r.set_no_skip(!q.skip);
        r.set_shade(q.shade);
        r.set_preintegrate(q.preintegrate);
        r.set_jitter(q.jitter);
        r.set_float64(q.float64);
        r.set_hardware_sampler(q.hardwareSampler);
        for (const Vec4d& p : q.clipPlanes) {
            v1::Plane* pl = r.add_clip_planes();
            pl->set_a(p.x);
            pl->set_b(p.y);
            pl->set_c(p.z);
            pl->set_d(p.w);
        }
        r.set_tf_id(q.tfId);
        for (const std::uint32_t label : q.hiddenLabels) r.add_hidden_labels(label);
        for (const SegmentTfId& s : q.segmentTfs) {
            v1::SegmentTf* t = r.add_segment_tfs();
            t->set_label(s.label);
            t->set_tf_id(s.tfId);
        }
        r.set_interactive(q.interactive);
        r.set_codec(toProto(q.codec));
        r.set_quality(static_cast<std::uint32_t>(std::max(0, q.quality)));
        if (q.codec == Codec::Jpeg && opts.jpegStrips > 1) r.set_jpeg_strips(std::uint32_t(opts.jpegStrips));
        return req;
    }

    RenderResult toResult(const wire::DecodedReply& d, Clock::time_point sent) {
        const v1::Reply& r = d.reply;
        RenderResult out;
        out.requestId = r.request_id();
        if (r.has_error()) throwServerError(r.error());
        if (r.has_superseded()) {
            out.superseded = true;
            out.supersededBy = r.superseded().by_request_id();
            out.times.roundTripMs = msSince(sent);
            return out;
        }
        if (!r.has_frame()) throw std::runtime_error("the server answered a Render with something else");
        const v1::Frame& f = r.frame();
        out.times.roundTripMs = msSince(sent);
        out.width = int(f.width());
        out.height = int(f.height());
        out.device = f.device();
        out.samples = f.samples();
        out.times.queueMs = f.queue_ms();
        out.times.renderMs = f.render_ms();
        out.times.encodeMs = f.encode_ms();
        out.times.serverMs = f.server_ms();
        out.encodedBytes = d.image.size();
        const auto t0 = Clock::now();
        if (out.width <= 0 || out.height <= 0 || out.width > 65535 || out.height > 65535)
            throw std::runtime_error("the server sent a frame of impossible size");
        switch (f.codec()) {
            case v1::CODEC_PNG:
                out.codec = Codec::Png;
                out.rgba8 = decodePngRgba(d.image, out.width, out.height);
                break;
            case v1::CODEC_RAW_FLOAT:
                out.codec = Codec::RawFloat;
                out.rgba = decodeRawFloat(d.image, std::size_t(out.width) * std::size_t(out.height) * 4);
                break;
            default:
                out.codec = Codec::Jpeg;
                if (f.strip_rows_size() > 0 || f.strip_bytes_size() > 0) {
                    if (!stripPool) stripPool = std::make_unique<ThreadPool>(std::clamp(opts.jpegStrips, 1, kMaxJpegStrips));
                    const std::span<const std::uint32_t> bytes(f.strip_bytes().data(), std::size_t(f.strip_bytes_size()));
                    const std::span<const std::uint32_t> rows(f.strip_rows().data(), std::size_t(f.strip_rows_size()));
                    out.rgba8 = decodeJpegStrips(d.image, bytes, rows, out.width, out.height, stripPool.get());
                    out.jpegStrips = int(rows.size());
                } else {
                    out.rgba8 = decodeJpeg(d.image, out.width, out.height);
                }
                break;
        }
        out.times.decodeMs = msSince(t0);
        return out;
    }
};

Client::Client(ClientOptions options) : mImpl(std::make_unique<Impl>(std::move(options))) {}
Client::~Client() {
    // End the session now rather than at the server's timeout; best effort, no waiting.
    if (!mImpl->helloDone || !mImpl->sock) return;
    try {
        v1::Request req;
        req.mutable_close();
        mImpl->sock->set(zmq::sockopt::linger, 200);
        mImpl->send(req);
    } catch (...) {
    }
}

HelloInfo Client::hello() {
    // A new Hello restarts the session on the server: restore what this client had open.
    const v1::HelloReply h = mImpl->establish();
    HelloInfo out;
    out.major = int(h.major());
    out.minor = int(h.minor());
    out.server = h.server();
    for (const auto& d : h.devices()) out.devices.push_back(d);
    out.maxImageSide = int(h.max_image_side());
    out.maxClipPlanes = int(h.max_clip_planes());
    out.sessionTimeoutS = int(h.session_timeout_s());
    return out;
}

std::vector<SeriesSummary> Client::listSeries() {
    v1::Request req;
    req.mutable_list_series();
    auto got = mImpl->call(req);
    const v1::Reply& r = got.first.reply;
    if (r.has_error()) throwServerError(r.error());
    std::vector<SeriesSummary> out;
    for (const auto& s : r.series_list().series()) out.push_back(fromProto(s));
    return out;
}

VolumeMeta Client::openVolume(const std::string& seriesId, const LoadProgressFn& progress) {
    v1::Request req;
    req.mutable_open_volume()->set_series_id(seriesId);
    req.mutable_open_volume()->set_want_progress(static_cast<bool>(progress));
    auto got = mImpl->call(req, true, progress);
    const v1::Reply& r = got.first.reply;
    if (r.has_error()) throwServerError(r.error());
    const v1::VolumeInfo& v = r.volume_info();
    VolumeMeta out;
    out.series = fromProto(v.series());
    if (v.index_to_patient_size() == 16)
        for (int i = 0; i < 16; ++i) out.indexToPatient.m[i / 4][i % 4] = v.index_to_patient(i);
    out.valueMin = v.value_min();
    out.valueMax = v.value_max();
    for (const auto& s : v.segments()) out.segments.push_back(fromProto(s));
    out.device = v.device();
    out.histogram.assign(v.histogram().begin(), v.histogram().end());
    out.histogramMin = v.histogram_min();
    out.histogramMax = v.histogram_max();
    auto& opened = mImpl->opened;
    if (std::find(opened.begin(), opened.end(), seriesId) == opened.end()) opened.push_back(seriesId);
    return out;
}

void Client::setTransferFunction(std::uint32_t tfId, const TransferFunction& tf) {
    v1::Request req;
    v1::SetTransferFunction& s = *req.mutable_set_transfer_function();
    s.set_tf_id(tfId);
    s.set_unit_distance(tf.unitDistance());
    s.set_name(tf.name());
    for (const TfPoint& p : tf.points()) {
        v1::TfPoint* q = s.add_points();
        q->set_x(p.x);
        q->set_a(p.a);
        q->set_r(p.r);
        q->set_g(p.g);
        q->set_b(p.b);
    }
    auto got = mImpl->call(req);
    if (got.first.reply.has_error()) throwServerError(got.first.reply.error());
    mImpl->tfs[tfId] = s;
}

RenderResult Client::render(const RenderRequest& request) {
    if (!mImpl->helloDone) mImpl->establish();  // renderRequest() needs the server's version
    const auto t0 = Clock::now();
    auto got = mImpl->call(mImpl->renderRequest(request));
    return mImpl->toResult(got.first, t0);
}

std::uint64_t Client::sendRender(const RenderRequest& request) {
    if (!mImpl->helloDone) mImpl->establish();
    v1::Request req = mImpl->renderRequest(request);
    const auto t0 = Clock::now();
    const std::uint64_t id = mImpl->send(req);
    mImpl->renderSent[id] = t0;
    return id;
}

RenderResult Client::receiveRender(int timeoutMs) {
    auto& impl = *mImpl;
    const auto deadline = Clock::now() + std::chrono::milliseconds(timeoutMs);
    while (impl.pendingRenders.empty()) {
        const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(deadline - Clock::now());
        auto got = impl.receive(int(std::max<std::int64_t>(0, left.count())));
        if (!got) throw TimeoutError("no render reply within " + std::to_string(timeoutMs) + " ms");
        if (impl.isRenderReply(got->first.reply)) impl.pendingRenders.push_back(std::move(*got));
    }
    auto got = std::move(impl.pendingRenders.front());
    impl.pendingRenders.pop_front();
    const auto it = impl.renderSent.find(got.first.reply.request_id());
    const auto sent = it->second;
    impl.renderSent.erase(it);
    return impl.toResult(got.first, sent);
}

NavigationResult Client::navigate(const std::string& seriesId, int label, int width, int height) {
    if (!mImpl->helloDone) mImpl->establish();  // the server's version decides
    if (mImpl->serverMinor < int(kNavigateMinor))
        throw std::invalid_argument("the server at " + mImpl->opts.address + " speaks protocol 1." +
                                    std::to_string(mImpl->serverMinor) + ", which has no Navigate (1." +
                                    std::to_string(int(kNavigateMinor)) + ")");
    v1::Request req;
    v1::Navigate& n = *req.mutable_navigate();
    n.set_series_id(seriesId);
    n.set_label(static_cast<std::uint32_t>(std::max(0, label)));
    n.set_width(static_cast<std::uint32_t>(std::max(0, width)));
    n.set_height(static_cast<std::uint32_t>(std::max(0, height)));
    auto got = mImpl->call(req);
    const v1::Reply& r = got.first.reply;
    if (r.has_error()) throwServerError(r.error());
    if (!r.has_navigation()) throw std::runtime_error("the server answered a Navigate with something else");
    const v1::Navigation& v = r.navigation();
    if (v.projection_size() != 16 || v.position_size() != 3 || v.focal_point_size() != 3 || v.view_up_size() != 3)
        throw std::runtime_error("the server's Navigation lacks its projection or camera");
    NavigationResult out;
    out.label = int(v.label());
    for (int i = 0; i < 16; ++i) out.projection.m[i / 4][i % 4] = v.projection(i);
    for (const auto& p : v.clip_planes()) out.clipPlanes.emplace_back(p.a(), p.b(), p.c(), p.d());
    out.camera.position = Vec3d(v.position(0), v.position(1), v.position(2));
    out.camera.focalPoint = Vec3d(v.focal_point(0), v.focal_point(1), v.focal_point(2));
    out.camera.viewUp = Vec3d(v.view_up(0), v.view_up(1), v.view_up(2));
    out.camera.viewAngleDeg = v.view_angle_deg();
    out.camera.clippingNear = v.clipping_near();
    out.camera.clippingFar = v.clipping_far();
    out.camera.parallelProjection = false;
    out.azimuthDeg = v.azimuth_deg();
    out.elevationDeg = v.elevation_deg();
    out.occlusionMm = v.occlusion_mm();
    return out;
}

int Client::serverMinor() {
    if (!mImpl->helloDone) mImpl->establish();
    return mImpl->serverMinor;
}

void Client::close(const std::string& seriesId) {
    v1::Request req;
    req.mutable_close()->set_series_id(seriesId);
    auto got = mImpl->call(req);
    if (got.first.reply.has_error()) throwServerError(got.first.reply.error());
    auto& opened = mImpl->opened;
    if (seriesId.empty()) {
        opened.clear();
        mImpl->tfs.clear();
        mImpl->helloDone = false;
    } else {
        opened.erase(std::remove(opened.begin(), opened.end(), seriesId), opened.end());
    }
}

nlohmann::json Client::stats() {
    v1::Request req;
    req.mutable_stats();
    auto got = mImpl->call(req);
    const v1::Reply& r = got.first.reply;
    if (r.has_error()) throwServerError(r.error());
    const v1::StatsReply& s = r.stats();
    nlohmann::json out;
    out["devices"] = nlohmann::json::array();
    for (const auto& d : s.devices()) {
        nlohmann::json j{{"name", d.name()},         {"budgetBytes", d.budget_bytes()},
                         {"usedBytes", d.used_bytes()}, {"queued", d.queued()},
                         {"renders", d.renders()},   {"loads", d.loads()},
                         {"evictions", d.evictions()}, {"batches", d.batches()},
                         {"batchedFrames", d.batched_frames()}, {"rendersPerSecond", d.renders_per_second()},
                         {"queuedPeak", d.queued_peak()},     {"busyMs", d.busy_ms()},
                         {"launches", d.launches()},           {"renderMs", d.render_ms()},
                         {"kernelMs", d.kernel_ms()},          {"prepareMs", d.prepare_ms()},
                         {"exactFrames", d.exact_frames()},    {"sideBySide", d.side_by_side()}};
        j["resident"] = nlohmann::json::array();
        for (const auto& id : d.resident()) j["resident"].push_back(id);
        out["devices"].push_back(j);
    }
    out["sessions"] = s.sessions();
    out["requests"] = s.requests();
    out["errors"] = s.errors();
    out["superseded"] = s.superseded();
    out["uptimeMs"] = s.uptime_ms();
    out["seriesSessions"] = nlohmann::json::object();
    for (const auto& [id, n] : s.series_sessions()) out["seriesSessions"][id] = n;
    return out;
}

void Client::ping() {
    v1::Request req;
    req.mutable_ping();
    auto got = mImpl->call(req);
    if (got.first.reply.has_error()) throwServerError(got.first.reply.error());
}

std::vector<std::vector<std::uint8_t>> Client::exchangeRaw(
    const std::vector<std::vector<std::uint8_t>>& frames, int timeoutMs) {
    auto& sock = *mImpl->sock;
    for (std::size_t i = 0; i < frames.size(); ++i)
        sock.send(zmq::buffer(frames[i]),
                  i + 1 < frames.size() ? zmq::send_flags::sndmore : zmq::send_flags::none);
    std::vector<std::vector<std::uint8_t>> out;
    zmq::pollitem_t item{sock.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, std::chrono::milliseconds(timeoutMs)) <= 0) return out;
    while (true) {
        zmq::message_t m;
        if (!sock.recv(m, zmq::recv_flags::none)) break;
        const auto* p = static_cast<const std::uint8_t*>(m.data());
        out.emplace_back(p, p + m.size());
        if (!m.more()) break;
    }
    return out;
}

}  // namespace vx::net
