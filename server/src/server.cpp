#include "vx/server/server.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <ctime>
#include <deque>
#include <future>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "batching.h"
#include "catalog.h"
#include "command_log.h"
#include "device_worker.h"
#include "encoder.h"
#include "messages.h"
#include "placement.h"
#include "validate.h"
#include "vx/core/utc_time.h"
#include "vx/io/presets.h"
#include "vx/kernels/gpu_devices.h"
#include "vx/net/image_codec.h"
#include "vx/net/protocol.h"
#include "wire.h"

namespace vx::server {

namespace v1 = voxcast::v1;

// ---- configuration -----------------------------------------------------------------------------

std::vector<DeviceSpec> parseDeviceList(const std::string& text) {
    std::vector<DeviceSpec> out;
    std::size_t pos = 0;
    while (pos <= text.size()) {
        const std::size_t comma = text.find(',', pos);
        const std::string item = text.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
        DeviceSpec s;
        if (item == "cpu") {
            s.kind = DeviceKind::Cpu;
        } else if (item.rfind("cuda:", 0) == 0 && item.size() > 5 && item.size() <= 8 &&
                   item.find_first_not_of("0123456789", 5) == std::string::npos) {
            s.kind = DeviceKind::Cuda;
            s.index = std::stoi(item.substr(5));
        } else {
            throw std::invalid_argument("--devices takes a comma-separated list of cpu and cuda:N (got '" +
                                        item + "')");
        }
        out.push_back(s);
        if (comma == std::string::npos) break;
        pos = comma + 1;
    }
    return out;
}

GpuSkip parseGpuSkip(const std::string& name) {
    if (name == "fused") return GpuSkip::Fused;
    if (name == "breadth-first") return GpuSkip::BreadthFirst;
    if (name == "runs") return GpuSkip::Runs;
    throw std::invalid_argument("--gpu-skip must be fused, breadth-first or runs (got '" + name + "')");
}

namespace {


/// tcp://HOST:0 → tcp://HOST:* (ZeroMQ's spelling of "any free port").
std::string bindSpelling(const std::string& ep) {
    if (ep.rfind("tcp://", 0) == 0 && ep.size() > 2 && ep.compare(ep.size() - 2, 2, ":0") == 0)
        return ep.substr(0, ep.size() - 1) + "*";
    return ep;
}

bool isLocalEndpoint(const std::string& ep) {
    if (ep.rfind("ipc://", 0) == 0 || ep.rfind("inproc://", 0) == 0) return true;
    if (ep.rfind("tcp://", 0) != 0) return false;
    std::string host = ep.substr(6, ep.rfind(':') == std::string::npos ? std::string::npos : ep.rfind(':') - 6);
    return host == "localhost" || host.rfind("127.", 0) == 0 || host == "[::1]" || host == "::1";
}

// ---- the frontend ------------------------------------------------------------------------------

struct Session {
    std::uint64_t number = 0;
    std::string name, peer;
    Clock::time_point lastSeen;
    std::set<std::string> opened;
    std::map<std::uint32_t, std::shared_ptr<const TransferFunction>> tfs;
};

using QueuedJob = std::variant<LoadJob, NavigateJob, RenderJob>;

/// Whom a queued render or navigation answers; null for a load (its OpenVolume waiters are kept
/// apart, in Frontend::mOpenWaiters).
const ReplyTo* replyToOf(const QueuedJob& q) {
    if (const auto* r = std::get_if<RenderJob>(&q)) return &r->to;
    if (const auto* n = std::get_if<NavigateJob>(&q)) return &n->to;
    return nullptr;
}

/// The series of a queued render or navigation; null for a load.
const std::string* seriesOf(const QueuedJob& q) {
    if (const auto* r = std::get_if<RenderJob>(&q)) return &r->seriesId;
    if (const auto* n = std::get_if<NavigateJob>(&q)) return &n->seriesId;
    return nullptr;
}

struct DeviceState {
    DeviceSpec spec;
    std::string name;
    bool idle = false;
    std::deque<QueuedJob> queue;
    std::uint64_t renders = 0, loads = 0, evictions = 0, batches = 0, batchedFrames = 0, sideBySide = 0;
    // For Stats: the longest the queue has been, the time spent working (dispatch → Ready), and
    // the completion times of the last kRateWindow's renders.
    std::size_t queuedPeak = 0;
    bool working = false;
    Clock::time_point workingSince{};
    double busyMs = 0;
    RenderTimes renderTimes;  ///< summed over the device's renders (Ready::done)
    std::deque<Clock::time_point> recentRenders;
};

/// Stats' renders_per_second counts the renders finished this long before the request, seconds.
inline constexpr double kRateWindowS = 10.0;

class Frontend {
public:
    Frontend(zmq::context_t& ctx, const ServerConfig& cfg, const Catalog& catalog,
             std::vector<DeviceState> devices, std::function<void(const std::string&)> log)
        : mCtx(ctx), mCfg(cfg), mCatalog(catalog), mDevices(std::move(devices)), mLog(std::move(log)),
          mPlacement(budgets(mDevices)) {}

    /// Binds everything; returns the bound client endpoints. Runs on the frontend thread.
    std::vector<std::string> bind() {
        mRouter.emplace(mCtx, zmq::socket_type::router);
        mEvents.emplace(mCtx, zmq::socket_type::pull);
        mControl.emplace(mCtx, zmq::socket_type::pull);
        mRouter->set(zmq::sockopt::linger, 0);
        mRouter->set(zmq::sockopt::maxmsgsize, net::kMaxMessageBytes);
        mRouter->set(zmq::sockopt::sndhwm, 10000);
        mRouter->set(zmq::sockopt::rcvhwm, 10000);
        if (!mCfg.curveSecretKey.empty()) {
            mRouter->set(zmq::sockopt::curve_server, true);
            mRouter->set(zmq::sockopt::curve_secretkey, mCfg.curveSecretKey);
            mRouter->set(zmq::sockopt::zap_domain, "voxcast");
        }
        if (!mCfg.commandLogDir.empty()) mCommandLog.emplace(mCfg.commandLogDir, mLog);
        mEvents->bind("inproc://vx-events");
        mControl->bind("inproc://vx-control");
        for (std::size_t d = 0; d < mDevices.size(); ++d) {
            mWork.emplace_back(mCtx, zmq::socket_type::push);
            mWork.back().set(zmq::sockopt::linger, 0);
            mWork.back().bind("inproc://vx-dev-" + std::to_string(d));
        }
        std::vector<std::string> bound;
        for (const auto& ep : mCfg.listen) {
            try {
                mRouter->bind(bindSpelling(ep));
            } catch (const zmq::error_t& e) {
                throw std::runtime_error("cannot listen on " + ep + ": " + e.what());
            }
            bound.push_back(mRouter->get(zmq::sockopt::last_endpoint));
        }
        return bound;
    }

    void run() {
        zmq::pollitem_t items[] = {{mRouter->handle(), 0, ZMQ_POLLIN, 0},
                                   {mEvents->handle(), 0, ZMQ_POLLIN, 0},
                                   {mControl->handle(), 0, ZMQ_POLLIN, 0}};
        auto lastSweep = Clock::now();
        while (true) {
            zmq::poll(items, 3, std::chrono::milliseconds(200));
            if (items[2].revents & ZMQ_POLLIN) break;
            // Events first: they free devices and carry finished frames.
            for (int i = 0; i < 256 && (items[1].revents & ZMQ_POLLIN); ++i) {
                zmq::message_t m;
                if (!mEvents->recv(m, zmq::recv_flags::dontwait)) break;
                handleEvent(unpackObject<Event>(m));
            }
            for (int i = 0; i < 256 && (items[0].revents & ZMQ_POLLIN); ++i)
                if (!receiveClientMessage()) break;
            if (Clock::now() - lastSweep > std::chrono::milliseconds(250)) {
                sweepSessions();
                if (mCommandLog)
                    mCommandLog->closeIdle(std::chrono::duration_cast<Clock::duration>(
                        std::chrono::duration<double>(mCfg.sessionTimeoutS)));
                closeEndedLogs();
                lastSweep = Clock::now();
            }
        }
        for (auto& [rid, s] : mSessions) mLog("session " + std::to_string(s.number) + " ended (server stopping)");
        mRouter.reset();
        mEvents.reset();
        mControl.reset();
        mWork.clear();
    }

private:
    zmq::context_t& mCtx;
    const ServerConfig& mCfg;
    const Catalog& mCatalog;
    std::vector<DeviceState> mDevices;
    std::function<void(const std::string&)> mLog;
    Placement mPlacement;
    std::optional<zmq::socket_t> mRouter, mEvents, mControl;
    std::vector<zmq::socket_t> mWork;
    std::map<std::string, Session> mSessions;  // by routing id
    std::uint64_t mNextSession = 1;
    /// An OpenVolume waiting for its series to load.
    struct OpenWaiter {
        ReplyTo to;
        bool wantProgress = false;
    };
    std::map<std::string, std::vector<OpenWaiter>> mOpenWaiters;  // by series
    /// The latest progress of each load being waited for: what a waiter that joins it hears first,
    /// and the floor that keeps every waiter's fractions from going back.
    std::map<std::string, LoadProgressed> mLoadProgress;
    std::map<std::string, std::shared_ptr<const TransferFunction>> mDefaultTfs;
    /// The segments of each series with a label map, computed by its device at the first load and
    /// shared by every session's VolumeInfo and validation. Kept past an eviction (they describe
    /// the catalog's file, which does not change; a few kB a series), so a reload computes nothing.
    std::map<std::string, std::shared_ptr<const std::vector<SegmentStats>>> mSegments;
    /// Every stored TF by content (points and unit distance, not the name): sessions that store
    /// the same TF share one object, so batching counts a launch's TFs by identity (batching.h)
    /// and a device keeps one set of tables per TF, not one per copy.
    std::map<std::string, std::weak_ptr<const TransferFunction>> mSharedTfs;
    std::size_t mSharedTfsPruned = 0;  ///< live entries at the last pruning
    std::uint64_t mRequests = 0, mErrors = 0, mSuperseded = 0;
    const Clock::time_point mStarted = Clock::now();
    std::optional<CommandLogger> mCommandLog;      // --log-commands
    std::vector<std::string> mEndedConnections;    // whose log files close once their last request is in

    void closeEndedLogs() {
        if (mCommandLog)
            for (const auto& ended : mEndedConnections) mCommandLog->close(ended);
        mEndedConnections.clear();
    }

    static std::vector<std::uint64_t> budgets(const std::vector<DeviceState>& ds) {
        std::vector<std::uint64_t> b;
        for (const auto& d : ds) b.push_back(d.spec.budgetBytes);
        return b;
    }

    // ---- sending ----

    void send(const ReplyTo& to, v1::Reply& reply, std::vector<std::uint8_t>* image = nullptr) {
        if (reply.has_error()) ++mErrors;
        if (reply.has_frame()) reply.mutable_frame()->set_server_ms(msBetween(to.arrived, Clock::now()));
        const auto header = wire::headerBytes();
        const std::string body = reply.SerializeAsString();
        try {
            mRouter->send(zmq::buffer(to.routingId), zmq::send_flags::sndmore);
            mRouter->send(zmq::buffer(header), zmq::send_flags::sndmore);
            if (image) {
                mRouter->send(zmq::buffer(body), zmq::send_flags::sndmore);
                auto* owned = new std::vector<std::uint8_t>(std::move(*image));
                zmq::message_t m(owned->data(), owned->size(),
                                 [](void*, void* hint) { delete static_cast<std::vector<std::uint8_t>*>(hint); },
                                 owned);
                mRouter->send(m, zmq::send_flags::none);
            } else {
                mRouter->send(zmq::buffer(body), zmq::send_flags::none);
            }
        } catch (const zmq::error_t& e) {
            mLog(std::string("send failed: ") + e.what());
        }
    }

    void sendError(const ReplyTo& to, v1::ErrorCode code, const std::string& message) {
        v1::Reply r = wire::errorReply(to.requestId, code, message);
        send(to, r);
    }

    std::string sessionName(const ReplyTo& to) const { return "session " + std::to_string(to.session); }

    // ---- client messages ----

    bool receiveClientMessage() {
        std::vector<zmq::message_t> frames;
        zmq::message_t m;
        if (!mRouter->recv(m, zmq::recv_flags::dontwait)) return false;
        frames.push_back(std::move(m));
        std::size_t count = 1;
        bool more = frames.back().more();
        while (more) {
            zmq::message_t part;
            if (!mRouter->recv(part, zmq::recv_flags::none)) break;
            ++count;
            more = part.more();
            // Keep the first frames only: a message of thousands of frames is answered, not stored.
            if (frames.size() < 8) frames.push_back(std::move(part));
        }
        ++mRequests;
        ReplyTo to;
        to.arrived = Clock::now();
        to.routingId.assign(static_cast<const char*>(frames[0].data()), frames[0].size());
        std::vector<wire::Bytes> spans;
        for (std::size_t i = 1; i < frames.size(); ++i)
            spans.emplace_back(static_cast<const std::uint8_t*>(frames[i].data()), frames[i].size());
        if (count > frames.size()) spans.emplace_back();  // too many frames: the count is what matters
        wire::DecodedRequest d = wire::decodeRequest(spans);
        if (count - 1 != spans.size()) {
            d.ok = false;
            d.code = v1::ERROR_FRAMES;
            d.message = "A request has exactly 2 frames (header, body); this one has " + std::to_string(count - 1) + ".";
        }
        to.requestId = d.request.request_id();
        const std::string peer = frames.size() > 1 ? peerAddress(frames[1]) : std::string();
        handleRequest(to, d, peer);
        if (mCommandLog) {
            // After the request is answered or queued: the log costs the client nothing.
            const wire::Bytes body = spans.size() > 1 ? spans[1] : wire::Bytes();
            const auto after = mSessions.find(to.routingId);
            const std::uint64_t session = after != mSessions.end() ? after->second.number : to.session;
            if (d.ok && d.request.body_case() == v1::Request::kOpenVolume)
                if (const CatalogEntry* e = plausibleId(d.request.open_volume().series_id())
                                                ? mCatalog.find(d.request.open_volume().series_id())
                                                : nullptr) {
                    v1::SeriesSummary summary;
                    fillSummary(summary, *e);
                    mCommandLog->series(to.routingId, to.arrived, session, e->id, summary.SerializeAsString());
                }
            mCommandLog->request(to.routingId, to.arrived, session, d.ok ? 0 : std::uint8_t(d.code), body.data(),
                                 body.size(), peer);
        }
        closeEndedLogs();
        return true;
    }

    void handleRequest(ReplyTo& to, const wire::DecodedRequest& d, const std::string& peer) {
        auto it = mSessions.find(to.routingId);
        if (it != mSessions.end()) {
            it->second.lastSeen = to.arrived;
            to.session = it->second.number;
        }
        if (!d.ok) {
            sendError(to, d.code, d.message);
            return;
        }
        const v1::Request& req = d.request;
        if (req.body_case() == v1::Request::kHello) {
            hello(to, req.hello(), peer);
            return;
        }
        if (it == mSessions.end()) {
            sendError(to, v1::ERROR_NO_SESSION,
                      "No session: send Hello first (a session silent for " +
                          std::to_string(int(mCfg.sessionTimeoutS)) + " s is freed).");
            return;
        }
        Session& s = it->second;
        try {
            switch (req.body_case()) {
                case v1::Request::kListSeries: listSeries(to); break;
                case v1::Request::kOpenVolume: openVolume(to, s, req.open_volume()); break;
                case v1::Request::kSetTransferFunction: setTf(to, s, req.set_transfer_function()); break;
                case v1::Request::kRender: render(to, s, req.render()); break;
                case v1::Request::kNavigate: navigate(to, s, req.navigate()); break;
                case v1::Request::kClose: close(to, s, req.close()); break;
                case v1::Request::kStats: stats(to); break;
                case v1::Request::kPing: {
                    v1::Reply r;
                    r.set_request_id(to.requestId);
                    r.mutable_pong();
                    send(to, r);
                    break;
                }
                default: sendError(to, v1::ERROR_BAD_MESSAGE, "Unknown request."); break;
            }
        } catch (const std::exception& e) {
            // A bug, never input: the server keeps serving.
            sendError(to, v1::ERROR_INTERNAL, std::string("Internal error: ") + e.what());
            mLog(sessionName(to) + ": internal error: " + e.what());
        }
    }

    static std::string peerAddress(zmq::message_t& m) {
        const char* p = zmq_msg_gets(m.handle(), "Peer-Address");
        return p ? p : "";
    }

    void hello(ReplyTo& to, const v1::Hello& h, const std::string& peer) {
        auto it = mSessions.find(to.routingId);
        // The connection goes on (its command log too): only the session restarts.
        if (it != mSessions.end()) endSession(it, "restarted by a new Hello", false);
        if (mSessions.size() >= std::size_t(net::kMaxSessions)) {
            sendError(to, v1::ERROR_LIMIT, "The server has its maximum of " +
                                               std::to_string(net::kMaxSessions) + " sessions.");
            return;
        }
        Session s;
        s.number = mNextSession++;
        s.name = h.client_name().substr(0, 128);
        for (char& c : s.name)
            if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7e) c = '?';
        s.peer = peer;
        s.lastSeen = to.arrived;
        to.session = s.number;
        mLog("session " + std::to_string(s.number) + " started by '" + s.name + "'" +
             (peer.empty() ? std::string() : " from " + peer));
        mSessions.emplace(to.routingId, std::move(s));
        v1::Reply r;
        r.set_request_id(to.requestId);
        v1::HelloReply& hr = *r.mutable_hello();
        hr.set_major(net::kProtocolMajor);
        hr.set_minor(net::kProtocolMinor);
        hr.set_server("voxcast 0.1.0");
        for (const auto& d : mDevices) hr.add_devices(d.name);
        hr.set_max_image_side(std::uint32_t(std::min(mCfg.maxImageSide, kMaxImageSide)));
        hr.set_max_clip_planes(std::uint32_t(kMaxClipPlanes));
        hr.add_codecs(v1::CODEC_JPEG);
        hr.add_codecs(v1::CODEC_PNG);
        hr.add_codecs(v1::CODEC_RAW_FLOAT);
        hr.set_session_timeout_s(std::uint32_t(mCfg.sessionTimeoutS));
        send(to, r);
    }

    static void fillSummary(v1::SeriesSummary& s, const CatalogEntry& e) {
        s.set_id(e.id);
        s.set_series_instance_uid(e.seriesInstanceUid);
        s.set_modality(e.modality);
        s.set_description(e.description);
        for (int d : e.dims) s.add_dims(d);
        s.add_spacing(e.spacing.x);
        s.add_spacing(e.spacing.y);
        s.add_spacing(e.spacing.z);
        s.set_scalar_type(toString(e.scalarType));
    }

    void listSeries(const ReplyTo& to) {
        v1::Reply r;
        r.set_request_id(to.requestId);
        auto& list = *r.mutable_series_list();
        for (const auto& e : mCatalog.entries()) fillSummary(*list.add_series(), e);
        send(to, r);
    }

    static void fillSegment(v1::Segment& s, const SegmentStats& st) {
        s.set_label(std::uint32_t(st.label));
        s.set_name(st.name);
        s.set_r(st.colour.x);
        s.set_g(st.colour.y);
        s.set_b(st.colour.z);
        s.set_voxel_count(st.voxels);
        for (int k = 0; k < 3; ++k) {
            s.add_box_min(st.boxMin[std::size_t(k)]);
            s.add_box_max(st.boxMax[std::size_t(k)]);
            s.add_centroid(st.centroid[k]);
            s.add_centroid_patient(st.centroidPatient[k]);
        }
    }

    void replyVolumeInfo(const ReplyTo& to, const CatalogEntry& e) {
        v1::Reply r;
        r.set_request_id(to.requestId);
        v1::VolumeInfo& v = *r.mutable_volume_info();
        fillSummary(*v.mutable_series(), e);
        for (int i = 0; i < 16; ++i) v.add_index_to_patient(e.indexToPatient.m[i / 4][i % 4]);
        v.set_value_min(e.valueRange[0]);
        v.set_value_max(e.valueRange[1]);
        v.set_histogram_min(e.valueRange[0]);
        v.set_histogram_max(e.valueRange[1]);
        for (const std::uint64_t count : e.histogram) v.add_histogram(count);
        if (const auto known = mSegments.find(e.id); known != mSegments.end())
            for (const SegmentStats& st : *known->second) fillSegment(*v.add_segments(), st);
        const int d = mPlacement.deviceOf(e.id);
        if (d >= 0) v.set_device(mDevices[std::size_t(d)].name);
        send(to, r);
    }

    std::vector<std::uint64_t> bytesOnDevices(const CatalogEntry& e) const {
        std::vector<std::uint64_t> b;
        for (const auto& d : mDevices)
            b.push_back(estimateDeviceBytes(d.spec, e.scalarType, e.voxelBytes, e.labelVoxels, e.labelBytes));
        return b;
    }

    /// Makes sure `e` is resident or queued for loading; returns its device, or −1 (does not fit).
    int ensurePlaced(const CatalogEntry& e, bool& loading) {
        loading = false;
        const auto dec = mPlacement.place(e.id, bytesOnDevices(e));
        if (!dec) return -1;
        if (!dec->resident) {
            DeviceState& dev = mDevices[std::size_t(dec->device)];
            for (const auto& v : dec->evict) {
                mLog(dev.name + ": evicting " + v + " (least recently used) to make room for " + e.id);
                // Queued renders of an evicted series stay before the load that evicts it; later
                // ones find it gone and place it again.
            }
            dev.queue.emplace_back(LoadJob{&e, dec->evict, !e.labelFile.empty() && !mSegments.count(e.id)});
            loading = true;
            dispatch(dec->device);
        } else {
            loading = mOpenWaiters.count(e.id) != 0;
        }
        return dec->device;
    }

    void sendLoadProgress(const ReplyTo& to, const LoadProgressed& p) {
        v1::Reply r;
        r.set_request_id(to.requestId);
        r.mutable_load_progress()->set_fraction(p.fraction);
        r.mutable_load_progress()->set_stage(p.stage);
        send(to, r);
    }

    void openVolume(const ReplyTo& to, Session& s, const v1::OpenVolume& o) {
        auto order = toOpenOrder(o);
        if (auto* bad = std::get_if<Invalid>(&order)) {
            sendError(to, bad->code, bad->message);
            return;
        }
        const bool wantProgress = std::get<OpenOrder>(order).wantProgress;
        const CatalogEntry* e = mCatalog.find(o.series_id());
        if (!e) {
            const Invalid unknown = unknownSeries(o.series_id());
            sendError(to, unknown.code, unknown.message);
            return;
        }
        const bool fresh = !s.opened.count(e->id);
        if (fresh && s.opened.size() >= std::size_t(net::kMaxOpenSeriesPerSession)) {
            sendError(to, v1::ERROR_LIMIT, "A session opens at most " +
                                               std::to_string(net::kMaxOpenSeriesPerSession) + " series.");
            return;
        }
        bool loading = false;
        const int d = ensurePlaced(*e, loading);
        if (d < 0) {
            sendError(to, v1::ERROR_NO_MEMORY, "The series (" + std::to_string(e->voxelBytes >> 20) +
                                                   " MiB) does not fit any device's cache budget.");
            return;
        }
        if (fresh) {
            s.opened.insert(e->id);
            mPlacement.addSessions(e->id, 1);
            mLog(sessionName(to) + " opened " + e->id + " on " + mDevices[std::size_t(d)].name + " (" +
                 std::to_string(mPlacement.sessionsOf(e->id)) + " session(s) share it)");
        }
        if (!loading) {
            replyVolumeInfo(to, *e);
            return;
        }
        mOpenWaiters[e->id].push_back(OpenWaiter{to, wantProgress});
        if (wantProgress) {
            // At once, so the client sees the load begin even behind a long queue.
            auto [it, first] = mLoadProgress.try_emplace(e->id);
            if (first) it->second = LoadProgressed{d, e->id, 0.0, "waiting for " + mDevices[std::size_t(d)].name};
            sendLoadProgress(to, it->second);
        }
    }

    /// The one object of the TF with these points and unit distance (mSharedTfs).
    std::shared_ptr<const TransferFunction> sharedTf(TransferFunction tf) {
        std::string key(reinterpret_cast<const char*>(tf.points().data()), tf.points().size() * sizeof(TfPoint));
        const double unit = tf.unitDistance();
        key.append(reinterpret_cast<const char*>(&unit), sizeof unit);
        auto& slot = mSharedTfs[key];
        if (auto live = slot.lock()) return live;
        auto made = std::make_shared<const TransferFunction>(std::move(tf));
        slot = made;
        // Forget TFs no session holds any more, now and then (the map only grows here).
        if (mSharedTfs.size() > 2 * mSharedTfsPruned + 256) {
            std::erase_if(mSharedTfs, [](const auto& kv) { return kv.second.expired(); });
            mSharedTfsPruned = mSharedTfs.size();
        }
        return made;
    }

    void setTf(const ReplyTo& to, Session& s, const v1::SetTransferFunction& t) {
        auto tf = toTransferFunction(t);
        if (auto* bad = std::get_if<Invalid>(&tf)) {
            sendError(to, bad->code, bad->message);
            return;
        }
        if (!s.tfs.count(t.tf_id()) && s.tfs.size() >= std::size_t(net::kMaxTfsPerSession)) {
            sendError(to, v1::ERROR_LIMIT, "A session stores at most " +
                                               std::to_string(net::kMaxTfsPerSession) + " transfer functions.");
            return;
        }
        s.tfs[t.tf_id()] = sharedTf(std::move(std::get<TransferFunction>(tf)));
        v1::Reply r;
        r.set_request_id(to.requestId);
        r.mutable_tf_stored()->set_tf_id(t.tf_id());
        send(to, r);
    }

    /// What `voxcast render` uses without --tf: a clinical preset by modality for composite, a grey
    /// ramp over the value range for the scalar modes.
    std::shared_ptr<const TransferFunction> defaultTf(const CatalogEntry& e, IntegrationMode mode) {
        const std::string key = e.id + (mode == IntegrationMode::Composite ? "#c" : "#s");
        auto& tf = mDefaultTfs[key];
        if (!tf) {
            if (mode != IntegrationMode::Composite) {
                const double hi = e.valueRange[1] > e.valueRange[0] ? e.valueRange[1] : e.valueRange[0] + 1;
                tf = std::make_shared<const TransferFunction>(
                    std::vector<TfPoint>{{e.valueRange[0], 1, 0, 0, 0}, {hi, 1, 1, 1, 1}}, 1.0, "grey ramp");
            } else {
                tf = std::make_shared<const TransferFunction>(
                    TransferFunction::load(findPreset(e.modality == "CT" ? "ct-soft-tissue" : "mr-default")));
            }
        }
        return tf;
    }

    void render(const ReplyTo& to, Session& s, const v1::Render& r) {
        auto opts = toRenderOptions(r, RenderLimits{mCfg.maxImageSide});
        if (auto* bad = std::get_if<Invalid>(&opts)) {
            sendError(to, bad->code, bad->message);
            return;
        }
        if (!s.opened.count(r.series_id())) {
            sendError(to, v1::ERROR_NOT_OPEN, "This session has not opened series '" +
                                                  r.series_id().substr(0, 80) + "' (OpenVolume first).");
            return;
        }
        const CatalogEntry& e = *mCatalog.find(r.series_id());
        RenderJob job;
        job.options = std::move(std::get<RenderOptions>(opts));
        job.labelled = e.labelVoxels > 0;
        const auto tfIt = s.tfs.find(r.tf_id());
        if (tfIt != s.tfs.end()) {
            job.tf = tfIt->second;
        } else if (r.tf_id() == 0) {
            job.tf = defaultTf(e, job.options.mode);
        } else {
            sendError(to, v1::ERROR_UNKNOWN_TF, "No transfer function with id " + std::to_string(r.tf_id()) +
                                                    " in this session (SetTransferFunction first).");
            return;
        }
        if (!takeSegments(to, s, r, e, job)) return;
        bool loading = false;
        const int d = ensurePlaced(e, loading);
        if (d < 0) {
            sendError(to, v1::ERROR_NO_MEMORY, "The series does not fit any device's cache budget.");
            return;
        }
        mPlacement.touch(e.id);
        job.to = to;
        job.seriesId = e.id;
        job.interactive = r.interactive();
        job.hardwareSampler = r.hardware_sampler();
        job.codec = r.codec();
        job.quality = int(r.quality());
        job.jpegStrips = int(std::min<std::uint32_t>(r.jpeg_strips(), net::kMaxJpegStrips));
        enqueueRender(d, std::move(job));
    }

    /// One-click navigation (since 1.3): validated here, computed by the device holding the series
    /// (its label map and CT), in queue order behind what the device has to do before it.
    void navigate(const ReplyTo& to, Session& s, const v1::Navigate& n) {
        auto order = toNavigateOrder(n, RenderLimits{mCfg.maxImageSide});
        if (auto* bad = std::get_if<Invalid>(&order)) {
            sendError(to, bad->code, bad->message);
            return;
        }
        if (!s.opened.count(n.series_id())) {
            sendError(to, v1::ERROR_NOT_OPEN, "This session has not opened series '" +
                                                  n.series_id().substr(0, 80) + "' (OpenVolume first).");
            return;
        }
        const CatalogEntry& e = *mCatalog.find(n.series_id());
        const auto known = mSegments.find(e.id);
        if (known == mSegments.end() && !e.labelFile.empty()) {
            // Opened, but its first load (which brings the segments) is still under way.
            sendError(to, v1::ERROR_INVALID_ARGUMENT, "Series '" + e.id.substr(0, 80) +
                                                          "' is still loading: navigate once its VolumeInfo is in.");
            return;
        }
        auto target = navigationTarget(std::get<NavigateOrder>(order),
                                       known != mSegments.end() ? known->second.get() : nullptr);
        if (auto* bad = std::get_if<Invalid>(&target)) {
            sendError(to, bad->code, bad->message);
            return;
        }
        bool loading = false;
        const int d = ensurePlaced(e, loading);  // an evicted series is loaded again first
        if (d < 0) {
            sendError(to, v1::ERROR_NO_MEMORY, "The series does not fit any device's cache budget.");
            return;
        }
        mPlacement.touch(e.id);
        NavigateJob job;
        job.to = to;
        job.seriesId = e.id;
        job.target = std::move(std::get<SegmentStats>(target));
        job.options.width = std::get<NavigateOrder>(order).width;
        job.options.height = std::get<NavigateOrder>(order).height;
        DeviceState& dev = mDevices[std::size_t(d)];
        dev.queue.emplace_back(std::move(job));
        dev.queuedPeak = std::max(dev.queuedPeak, dev.queue.size());
        dispatch(d);
    }

    /// Puts the Render's hidden labels and segment TFs into `job`, validated (toSegmentOrder, the
    /// session's tf ids, checkSegmentTfUnits against the frame's TF); false when an Error went out.
    bool takeSegments(const ReplyTo& to, const Session& s, const v1::Render& r, const CatalogEntry& e, RenderJob& job) {
        // A session renders only series it opened, and an open is answered after the load that
        // brought the segments: a series with a label map has them here.
        const auto known = mSegments.find(e.id);
        auto order = toSegmentOrder(r, known != mSegments.end() ? known->second.get() : nullptr);
        if (auto* bad = std::get_if<Invalid>(&order)) {
            sendError(to, bad->code, bad->message);
            return false;
        }
        SegmentOrder& o = std::get<SegmentOrder>(order);
        for (const auto& [label, tfId] : o.tfIds) {
            const auto tf = s.tfs.find(tfId);
            if (tf == s.tfs.end()) {
                sendError(to, v1::ERROR_UNKNOWN_TF, "segment_tfs: no transfer function with id " + std::to_string(tfId) +
                                                        " (for label " + std::to_string(label) +
                                                        ") in this session (SetTransferFunction first).");
                return false;
            }
            job.segmentTfs.emplace_back(label, tf->second);
        }
        if (const auto bad = checkSegmentTfUnits(*job.tf, job.segmentTfs)) {
            sendError(to, bad->code, bad->message);
            return false;
        }
        job.options.hiddenLabels = std::move(o.hiddenLabels);
        return true;
    }

    void enqueueRender(int d, RenderJob job) {
        DeviceState& dev = mDevices[std::size_t(d)];
        if (job.interactive) {
            // The latest camera wins: a newer interactive frame of this session and series takes the
            // place of the one still waiting (TR §5.4); that one is answered 'superseded'.
            for (auto& q : dev.queue) {
                auto* old = std::get_if<RenderJob>(&q);
                if (!old || !old->interactive || old->to.session != job.to.session ||
                    old->to.routingId != job.to.routingId || old->seriesId != job.seriesId)
                    continue;
                v1::Reply r;
                r.set_request_id(old->to.requestId);
                r.mutable_superseded()->set_by_request_id(job.to.requestId);
                send(old->to, r);
                ++mSuperseded;
                *old = std::move(job);
                return;
            }
        }
        dev.queue.emplace_back(std::move(job));
        dev.queuedPeak = std::max(dev.queuedPeak, dev.queue.size());
        dispatch(d);
    }

    void dispatch(int d) {
        DeviceState& dev = mDevices[std::size_t(d)];
        if (!dev.idle || dev.queue.empty()) return;
        DeviceWork w;
        if (auto* load = std::get_if<LoadJob>(&dev.queue.front())) {
            w.work = std::move(*load);
            dev.queue.pop_front();
        } else if (auto* nav = std::get_if<NavigateJob>(&dev.queue.front())) {
            w.work = std::move(*nav);
            dev.queue.pop_front();
        } else {
            std::vector<RenderBatch> batches(1);
            batches[0].push_back(std::move(std::get<RenderJob>(dev.queue.front())));
            dev.queue.pop_front();
            // The frames further back that can share a launch (batchable: same series, TF, kernel
            // configuration, size and segments), up to the next load or navigation: each joins its
            // series' batch (up to maxBatch frames), or starts the batch of a series not yet in this
            // work (up to maxSeries series). A session's frames keep their order (none is taken
            // past one of its own left waiting), and what stays keeps its place.
            const int maxBatch = deviceMaxBatch(dev.spec, mCfg.gpuMaxBatch);
            const int maxSeries = deviceMaxSeries(dev.spec, mCfg.gpuConcurrentSeries);
            std::set<std::pair<std::uint64_t, std::string>> passedOver;  // (session, routing id)
            for (auto it = dev.queue.begin(); it != dev.queue.end();) {
                auto* next = std::get_if<RenderJob>(&*it);
                if (!next) break;
                const auto who = std::make_pair(next->to.session, next->to.routingId);
                const auto same = std::find_if(batches.begin(), batches.end(), [&](const RenderBatch& b) {
                    return b.front().seriesId == next->seriesId;
                });
                RenderBatch* into = nullptr;
                if (!passedOver.count(who)) {
                    if (same == batches.end()) {
                        if (int(batches.size()) < maxSeries) into = &batches.emplace_back();
                    } else if (joins(*same, *next, maxBatch, std::size_t(mCfg.gpuTfsPerLaunch))) {
                        into = &*same;
                    }
                }
                if (into) {
                    into->push_back(std::move(*next));
                    it = dev.queue.erase(it);
                } else {
                    passedOver.insert(who);
                    ++it;
                }
            }
            for (const RenderBatch& b : batches)
                if (b.size() > 1) {
                    ++dev.batches;
                    dev.batchedFrames += b.size();
                }
            if (batches.size() > 1) ++dev.sideBySide;
            w.work = std::move(batches);
        }
        dev.idle = false;
        dev.working = true;
        dev.workingSince = Clock::now();
        sendObject(mWork[std::size_t(d)], std::move(w));
    }

    void close(const ReplyTo& to, Session& s, const v1::Close& c) {
        if (c.series_id().empty()) {
            v1::Reply r;
            r.set_request_id(to.requestId);
            r.mutable_closed();
            send(to, r);
            endSession(mSessions.find(to.routingId), "closed by the client");
            return;
        }
        if (!s.opened.erase(c.series_id())) {
            sendError(to, v1::ERROR_NOT_OPEN, "This session has not opened series '" +
                                                  c.series_id().substr(0, 80) + "'.");
            return;
        }
        mPlacement.addSessions(c.series_id(), -1);
        mLog(sessionName(to) + " closed " + c.series_id());
        v1::Reply r;
        r.set_request_id(to.requestId);
        r.mutable_closed();
        send(to, r);
    }

    void stats(const ReplyTo& to) {
        v1::Reply r;
        r.set_request_id(to.requestId);
        v1::StatsReply& s = *r.mutable_stats();
        const auto now = Clock::now();
        const double uptimeS = std::max(1e-3, msBetween(mStarted, now) / 1000);
        for (std::size_t d = 0; d < mDevices.size(); ++d) {
            DeviceState& dev = mDevices[d];
            v1::DeviceStats& ds = *s.add_devices();
            ds.set_name(dev.name);
            ds.set_budget_bytes(mPlacement.budget(int(d)));
            ds.set_used_bytes(mPlacement.used(int(d)));
            for (const auto& id : mPlacement.residents(int(d))) {
                ds.add_resident(id);
                (*s.mutable_series_sessions())[id] = std::uint32_t(mPlacement.sessionsOf(id));
            }
            ds.set_queued(std::uint32_t(dev.queue.size()));
            ds.set_renders(dev.renders);
            ds.set_loads(dev.loads);
            ds.set_evictions(dev.evictions);
            ds.set_batches(dev.batches);
            ds.set_batched_frames(dev.batchedFrames);
            ds.set_queued_peak(std::uint32_t(dev.queuedPeak));
            ds.set_busy_ms(dev.busyMs + (dev.working ? msBetween(dev.workingSince, now) : 0.0));
            ds.set_launches(dev.renderTimes.launches);
            ds.set_render_ms(dev.renderTimes.renderMs);
            ds.set_kernel_ms(dev.renderTimes.kernelMs);
            ds.set_prepare_ms(dev.renderTimes.prepareMs);
            ds.set_exact_frames(dev.renderTimes.exactFrames);
            ds.set_side_by_side(dev.sideBySide);
            while (!dev.recentRenders.empty() && msBetween(dev.recentRenders.front(), now) > kRateWindowS * 1000)
                dev.recentRenders.pop_front();
            ds.set_renders_per_second(double(dev.recentRenders.size()) / std::min(kRateWindowS, uptimeS));
        }
        s.set_uptime_ms(uptimeS * 1000);
        s.set_sessions(std::uint32_t(mSessions.size()));
        s.set_requests(mRequests);
        s.set_errors(mErrors);
        s.set_superseded(mSuperseded);
        send(to, r);
    }

    void endSession(std::map<std::string, Session>::iterator it, const std::string& why, bool connectionDone = true) {
        if (it == mSessions.end()) return;
        if (connectionDone && mCommandLog) mEndedConnections.push_back(it->first);
        Session& s = it->second;
        for (const auto& id : s.opened) mPlacement.addSessions(id, -1);
        // Its queued frames would go to no one.
        for (auto& dev : mDevices)
            std::erase_if(dev.queue, [&](const QueuedJob& q) {
                const ReplyTo* to = replyToOf(q);
                return to && to->routingId == it->first;
            });
        mLog("session " + std::to_string(s.number) + " ended: " + why);
        mSessions.erase(it);
    }

    void sweepSessions() {
        const auto now = Clock::now();
        const auto limit = std::chrono::duration<double>(mCfg.sessionTimeoutS);
        for (auto it = mSessions.begin(); it != mSessions.end();) {
            auto next = std::next(it);
            if (now - it->second.lastSeen > limit)
                endSession(it, "timed out (silent for " + std::to_string(int(mCfg.sessionTimeoutS)) + " s)");
            it = next;
        }
    }

    // ---- events ----

    void handleEvent(Event ev) {
        if (auto* ready = std::get_if<Ready>(&ev.body)) {
            DeviceState& dev = mDevices[std::size_t(ready->device)];
            if (dev.working) dev.busyMs += msBetween(dev.workingSince, Clock::now());
            dev.working = false;
            dev.idle = true;
            dev.renderTimes.add(ready->done);
            for (const auto& [id, bytes] : ready->grown) mPlacement.grew(id, ready->device, bytes);
            dispatch(ready->device);
        } else if (auto* done = std::get_if<LoadDone>(&ev.body)) {
            DeviceState& dev = mDevices[std::size_t(done->device)];
            dev.evictions += done->evicted.size();
            for (const auto& v : done->evicted) mLog(dev.name + ": evicted " + v);
            const CatalogEntry* e = mCatalog.find(done->seriesId);
            auto waiters = std::move(mOpenWaiters[done->seriesId]);
            mOpenWaiters.erase(done->seriesId);
            mLoadProgress.erase(done->seriesId);
            if (done->ok) {
                ++dev.loads;
                if (done->segments) mSegments[done->seriesId] = std::move(done->segments);
                mPlacement.loaded(done->seriesId, done->bytes);
                for (const auto& w : waiters) replyVolumeInfo(w.to, *e);
            } else {
                mLog(dev.name + ": cannot load " + done->seriesId + ": " + done->error);
                mPlacement.forget(done->seriesId);
                for (const auto& w : waiters) {
                    sendError(w.to, v1::ERROR_LOAD, "The series could not be loaded: " + done->error);
                    auto it = mSessions.find(w.to.routingId);
                    if (it != mSessions.end() && it->second.opened.erase(done->seriesId))
                        mPlacement.addSessions(done->seriesId, -1);
                }
                // Frames and navigations queued for it cannot be done.
                std::erase_if(dev.queue, [&](const QueuedJob& q) {
                    const std::string* series = seriesOf(q);
                    if (!series || *series != done->seriesId) return false;
                    sendError(*replyToOf(q), v1::ERROR_LOAD, "The series could not be loaded: " + done->error);
                    return true;
                });
            }
        } else if (auto* progress = std::get_if<LoadProgressed>(&ev.body)) {
            const auto waiters = mOpenWaiters.find(progress->seriesId);
            if (waiters == mOpenWaiters.end()) return;  // a load for a Render: no one asked
            LoadProgressed& latest = mLoadProgress[progress->seriesId];
            latest.fraction = std::max(latest.fraction, progress->fraction);
            latest.stage = std::move(progress->stage);
            for (const auto& w : waiters->second)
                if (w.wantProgress) sendLoadProgress(w.to, latest);
        } else {
            Outgoing& o = std::get<Outgoing>(ev.body);
            if (o.renderedOn >= 0) {
                DeviceState& dev = mDevices[std::size_t(o.renderedOn)];
                ++dev.renders;
                dev.recentRenders.push_back(Clock::now());
                while (msBetween(dev.recentRenders.front(), dev.recentRenders.back()) > kRateWindowS * 1000)
                    dev.recentRenders.pop_front();
            }
            send(o.to, o.reply, o.reply.has_frame() ? &o.image : nullptr);
        }
    }
};

}  // namespace

// ---- the server ----------------------------------------------------------------------------------

struct Server::Impl {
    ServerConfig cfg;
    std::mutex logMutex;
    std::function<void(const std::string&)> log;
    Catalog catalog;
    zmq::context_t ctx{1};
    std::vector<std::thread> threads;
    std::thread frontendThread, zapThread;
    std::vector<std::string> endpoints;
    std::once_flag stopped;

    void runZap(std::promise<void>& bound) {
        std::optional<zmq::socket_t> repSocket;
        try {
            repSocket.emplace(ctx, zmq::socket_type::rep);
            repSocket->set(zmq::sockopt::linger, 0);
            repSocket->bind("inproc://zeromq.zap.01");
        } catch (...) {
            bound.set_exception(std::current_exception());
            return;
        }
        bound.set_value();
        zmq::socket_t& rep = *repSocket;
        std::set<std::string> allowed(cfg.curveAllowedClients.begin(), cfg.curveAllowedClients.end());
        try {
            while (true) {
                // ZAP (RFC 27): version, request id, domain, address, identity, mechanism, credentials.
                std::vector<zmq::message_t> f;
                do {
                    zmq::message_t m;
                    if (!rep.recv(m, zmq::recv_flags::none)) break;
                    f.push_back(std::move(m));
                } while (f.back().more());
                std::string status = "400", text = "not allowed";
                std::string keyZ85;
                if (f.size() >= 7 && f[5].to_string() == "CURVE" && f[6].size() == 32) {
                    char z85[41];
                    zmq_z85_encode(z85, static_cast<const std::uint8_t*>(f[6].data()), 32);
                    keyZ85.assign(z85, 40);
                    if (allowed.count(keyZ85)) status = "200", text = "OK";
                }
                const std::string address = f.size() > 3 ? f[3].to_string() : "";
                if (status != "200")
                    logLine("curve: refused client key " + (keyZ85.empty() ? "(none)" : keyZ85) +
                            (address.empty() ? "" : " from " + address) + " (not in the allow-list)");
                const std::string version = f.size() > 0 ? f[0].to_string() : "1.0";
                const std::string reqId = f.size() > 1 ? f[1].to_string() : "";
                rep.send(zmq::buffer(version), zmq::send_flags::sndmore);
                rep.send(zmq::buffer(reqId), zmq::send_flags::sndmore);
                rep.send(zmq::buffer(status), zmq::send_flags::sndmore);
                rep.send(zmq::buffer(text), zmq::send_flags::sndmore);
                rep.send(zmq::buffer(keyZ85), zmq::send_flags::sndmore);
                rep.send(zmq::str_buffer(""), zmq::send_flags::none);
            }
        } catch (const zmq::error_t&) {
        }
    }

    void logLine(const std::string& line) {
        std::lock_guard<std::mutex> lock(logMutex);
        if (cfg.log)
            cfg.log(line);
        else
            std::fprintf(stderr, "%s voxcast serve: %s\n", utcTimestamp().c_str(), line.c_str());
    }

    void stop() {
        std::call_once(stopped, [this] {
            if (frontendThread.joinable()) {
                try {
                    zmq::socket_t control(ctx, zmq::socket_type::push);
                    control.set(zmq::sockopt::linger, 0);
                    control.connect("inproc://vx-control");
                    control.send(zmq::str_buffer("stop"), zmq::send_flags::none);
                    frontendThread.join();
                } catch (const zmq::error_t&) {
                }
            }
            ctx.shutdown();  // every blocking recv of the other threads now fails with ETERM
            for (auto& t : threads)
                if (t.joinable()) t.join();
            if (zapThread.joinable()) zapThread.join();
            ctx.close();
        });
    }
};

Server::Server(ServerConfig config) : mImpl(std::make_unique<Impl>()) {
    Impl& s = *mImpl;
    s.cfg = std::move(config);
    ServerConfig& cfg = s.cfg;
    s.log = [&s](const std::string& l) { s.logLine(l); };
    if (cfg.listen.empty()) throw std::invalid_argument("serve: give at least one --listen endpoint");
    if (cfg.maxImageSide < 1 || cfg.maxImageSide > kMaxImageSide)
        throw std::invalid_argument("--max-image-side must lie in 1 … " + std::to_string(kMaxImageSide));
    if (!(cfg.sessionTimeoutS > 0)) throw std::invalid_argument("--session-timeout must be positive");
    if (cfg.encoderThreads < 1 || cfg.encoderThreads > 64)
        throw std::invalid_argument("the encoder pool takes 1 … 64 threads");
    if (!validRaySegments(cfg.gpuRaySegments))
        throw std::invalid_argument("--ray-segments takes 0, 1, 2, 4 or 8");
    if (cfg.gpuMaxBatch < 1 || cfg.gpuMaxBatch > 64)
        throw std::invalid_argument("--gpu-max-batch must lie in 1 … 64");
    if (cfg.gpuConcurrentSeries < 1 || cfg.gpuConcurrentSeries > 16)
        throw std::invalid_argument("--gpu-concurrent-series must lie in 1 … 16");
    if (cfg.gpuTfsPerLaunch < 1 || std::size_t(cfg.gpuTfsPerLaunch) > CudaRenderer::kMaxTfsPerBatch)
        throw std::invalid_argument("--gpu-tfs-per-launch must lie in 1 … " +
                                    std::to_string(CudaRenderer::kMaxTfsPerBatch));
    if (cfg.jpegStripThreads < 1 || cfg.jpegStripThreads > net::kMaxJpegStrips)
        throw std::invalid_argument("--jpeg-strip-threads must lie in 1 … " + std::to_string(net::kMaxJpegStrips));
    for (const auto& ep : cfg.listen)
        if (cfg.curveSecretKey.empty() && !isLocalEndpoint(ep) && !cfg.allowInsecureRemote)
            throw std::invalid_argument("refusing to listen on " + ep +
                                        " without CurveZMQ: give --curve-secret FILE (voxcast keygen), or "
                                        "--insecure on a trusted network");
    if (!cfg.curveSecretKey.empty() && zmq_has("curve") == 0)
        throw std::invalid_argument("--curve-secret: this libzmq was built without CurveZMQ");

    // Devices: the CPU plus every GPU, unless --devices says otherwise.
    const GpuInventory gpus = listGpuDevices();
    if (cfg.devices.empty()) {
        cfg.devices.push_back(DeviceSpec{});
        for (const auto& g : gpus.devices) {
            DeviceSpec d;
            d.kind = DeviceKind::Cuda;
            d.index = g.index;
            cfg.devices.push_back(d);
        }
    }
    // A processor named more than once (cpu,cpu or cuda:0,cuda:0: several device threads on one,
    // e.g. to exercise placement and the per-device queues with one GPU) is shared by its entries:
    // each gets its share of the default budget and of the CPU's cores, not the whole of each.
    // (An explicit budget, --cache-budget-mb or DeviceSpec::budgetBytes, is per entry as given.)
    const auto onSameProcessor = [](const DeviceSpec& a, const DeviceSpec& b) {
        return a.kind == b.kind && (a.kind == DeviceKind::Cpu || a.index == b.index);
    };
    std::vector<DeviceState> states;
    int cpuCount = 0;
    for (std::size_t d = 0; d < cfg.devices.size(); ++d) {
        DeviceSpec& spec = cfg.devices[d];
        int sharers = 0, before = 0;  // entries on this processor, and those listed before this one
        for (std::size_t e = 0; e < cfg.devices.size(); ++e) {
            if (!onSameProcessor(cfg.devices[e], spec)) continue;
            ++sharers;
            if (e < d) ++before;
        }
        DeviceState st;
        if (spec.kind == DeviceKind::Cuda) {
            const GpuDevice* g = nullptr;
            for (const auto& x : gpus.devices)
                if (x.index == spec.index) g = &x;
            if (!g)
                throw std::invalid_argument("--devices cuda:" + std::to_string(spec.index) + ": no such GPU (" +
                                            (gpus.note.empty() ? "not found" : gpus.note) + ")");
            if (spec.budgetBytes == 0)
                spec.budgetBytes = cfg.cacheBudgetBytes ? cfg.cacheBudgetBytes : g->freeBytes / 10 * 8 / std::uint64_t(sharers);
            // cuda0, then cuda0.1, cuda0.2 … for its further entries.
            if (spec.name.empty())
                spec.name = "cuda" + std::to_string(spec.index) + (before > 0 ? "." + std::to_string(before) : "");
        } else {
            if (spec.budgetBytes == 0) {
                const long pages = ::sysconf(_SC_PHYS_PAGES), page = ::sysconf(_SC_PAGE_SIZE);
                spec.budgetBytes = cfg.cacheBudgetBytes ? cfg.cacheBudgetBytes
                                                        : std::uint64_t(pages) * std::uint64_t(page) / 2 / std::uint64_t(sharers);
            }
            if (spec.threads == 0 && sharers > 1)
                spec.threads = std::max(1, int(std::thread::hardware_concurrency()) / sharers);
            if (spec.name.empty()) spec.name = "cpu" + std::to_string(cpuCount);
            ++cpuCount;
        }
        st.spec = spec;
        st.name = spec.name;
        states.push_back(std::move(st));
    }

    s.logLine("scanning " + cfg.dataDir.string());
    s.catalog = Catalog::scan(cfg.dataDir, s.log);

    if (!cfg.curveSecretKey.empty()) {
        std::promise<void> zapBound;
        auto f = zapBound.get_future();
        s.zapThread = std::thread([&s, &zapBound] { s.runZap(zapBound); });
        f.get();
    }
    // Encoders bind their inputs; devices connect to all of them (round-robin).
    std::vector<std::string> encoderEndpoints;
    for (int i = 0; i < cfg.encoderThreads; ++i) {
        encoderEndpoints.push_back("inproc://vx-encoder-" + std::to_string(i));
        s.threads.emplace_back([&s, ep = encoderEndpoints.back(), n = cfg.jpegStripThreads] {
            runEncoder(s.ctx, ep, "inproc://vx-events", n);
        });
    }
    std::vector<DeviceWorkerConfig> workers;
    for (std::size_t d = 0; d < states.size(); ++d) {
        DeviceWorkerConfig w;
        w.index = int(d);
        w.spec = states[d].spec;
        w.name = states[d].name;
        w.workEndpoint = "inproc://vx-dev-" + std::to_string(d);
        w.eventEndpoint = "inproc://vx-events";
        w.encoderEndpoints = encoderEndpoints;
        w.testRenderDelayMs = cfg.testRenderDelayMs;
        w.gpuSkip = cfg.gpuSkip;
        w.gpuRaySegments = cfg.gpuRaySegments;
        w.gpuMappedImages = cfg.gpuMappedImages;
        w.gpuHalfTables = cfg.gpuHalfTables;
        w.log = s.log;
        workers.push_back(std::move(w));
    }
    std::string deviceLine;
    for (const auto& st : states)
        deviceLine += (deviceLine.empty() ? "" : ", ") + st.name + " (budget " +
                      std::to_string(st.spec.budgetBytes >> 20) + " MiB)";

    std::promise<std::vector<std::string>> boundPromise;
    auto boundFuture = boundPromise.get_future();
    s.frontendThread = std::thread([&s, states = std::move(states), &boundPromise]() mutable {
        Frontend fe(s.ctx, s.cfg, s.catalog, std::move(states), s.log);
        try {
            boundPromise.set_value(fe.bind());
        } catch (...) {
            boundPromise.set_exception(std::current_exception());
            return;
        }
        fe.run();
    });
    try {
        s.endpoints = boundFuture.get();
    } catch (...) {
        s.frontendThread.join();
        s.stop();
        throw;
    }
    for (auto& w : workers) s.threads.emplace_back([&s, w = std::move(w)]() mutable { runDeviceWorker(s.ctx, std::move(w)); });
    std::string eps;
    for (const auto& e : s.endpoints) eps += (eps.empty() ? "" : " ") + e;
    s.logLine("listening on " + eps + " with " + deviceLine + (cfg.curveSecretKey.empty() ? "" : ", CurveZMQ on"));
}

Server::~Server() { stop(); }

void Server::stop() { mImpl->stop(); }

const std::vector<std::string>& Server::endpoints() const { return mImpl->endpoints; }

std::size_t Server::catalogSize() const { return mImpl->catalog.entries().size(); }

}  // namespace vx::server
