#include "vx/net/replay.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <set>

#include <sys/resource.h>

#include <zmq.hpp>

#include "vx/core/latency_summary.h"
#include "vx/net/command_log.h"
#include "wire.h"

namespace vx::net {

namespace v1 = voxcast::v1;
using Clock = std::chrono::steady_clock;

// ---- sessions ----------------------------------------------------------------------------------

RecordedSession loadRecordedSession(const std::filesystem::path& file) {
    const CommandLog log = readCommandLog(file);
    RecordedSession s;
    s.file = file;
    s.name = file.stem().string();
    std::optional<std::uint64_t> firstUs;
    std::map<std::string, std::array<int, 3>> dims;
    for (std::size_t i = 0; i < log.records.size(); ++i) {
        const LogRecord& r = log.records[i];
        if (r.kind == LogRecordKind::Series) {
            v1::SeriesSummary summary;
            if (!summary.ParseFromArray(r.payload.data(), int(r.payload.size())) || summary.dims_size() != 3)
                throw CommandLogError(file.string() + ": record " + std::to_string(i) +
                                      " is not a series summary (corrupt log)");
            dims[summary.id()] = {summary.dims(0), summary.dims(1), summary.dims(2)};
            continue;
        }
        v1::Request req;
        if (r.status != 0 || !req.ParseFromArray(r.payload.data(), int(r.payload.size())) ||
            req.body_case() == v1::Request::BODY_NOT_SET) {
            ++s.skipped;  // answered with an error when recorded; nothing a replay could reproduce
            continue;
        }
        if (!firstUs) firstUs = r.timeUs;
        RecordedRequest q;
        q.timeS = double(r.timeUs - *firstUs) * 1e-6;
        q.body = r.payload;
        q.requestId = req.request_id();
        q.render = req.has_render();
        q.hello = req.has_hello();
        q.close = req.has_close();
        q.navigate = req.has_navigate();
        q.endsSession = q.close && req.close().series_id().empty();
        std::string seriesId;
        if (req.has_open_volume()) seriesId = req.open_volume().series_id();
        if (req.has_render()) seriesId = req.render().series_id();
        const bool known = std::any_of(s.series.begin(), s.series.end(), [&](const auto& p) { return p.first == seriesId; });
        if (!seriesId.empty() && !known) s.series.emplace_back(seriesId, std::array<int, 3>{0, 0, 0});
        s.requests.push_back(std::move(q));
    }
    if (s.requests.empty()) throw CommandLogError(file.string() + ": the log holds no request to replay");
    for (auto& [id, d] : s.series)
        if (dims.count(id)) d = dims[id];
    s.durationS = s.requests.back().timeS;
    return s;
}

std::vector<std::uint8_t> retargetRequest(const std::vector<std::uint8_t>& body,
                                          const std::map<std::string, SeriesTarget>& targets,
                                          const std::map<std::string, std::array<int, 3>>& recordedDims) {
    v1::Request req;
    if (!req.ParseFromArray(body.data(), int(body.size()))) return body;
    std::string* id = req.has_open_volume()           ? req.mutable_open_volume()->mutable_series_id()
                      : req.has_render()              ? req.mutable_render()->mutable_series_id()
                      : req.has_navigate()            ? req.mutable_navigate()->mutable_series_id()
                      : req.has_close() && !req.close().series_id().empty() ? req.mutable_close()->mutable_series_id()
                                                                             : nullptr;
    if (!id) return body;
    const auto t = targets.find(*id);
    if (t == targets.end()) return body;
    const auto rec = recordedDims.find(*id);
    const bool rescale = req.has_render() && rec != recordedDims.end() && rec->second[0] > 0 &&
                         t->second.dims[0] > 0 && rec->second != t->second.dims;
    if (t->second.id == *id && !rescale) return body;
    *id = t->second.id;
    if (rescale) {
        // Target index p maps to recorded index S·p (S = diag((d_rec − 1)/(d_tgt − 1))): the recorded
        // P becomes P·S, a recorded plane π (π·(S·p, 1) > 0) becomes (πx·sx, πy·sy, πz·sz, πw).
        double sc[3];
        for (int a = 0; a < 3; ++a)
            sc[a] = double(std::max(1, rec->second[std::size_t(a)] - 1)) / double(std::max(1, t->second.dims[std::size_t(a)] - 1));
        v1::Render& r = *req.mutable_render();
        if (r.projection_size() == 16)
            for (int row = 0; row < 4; ++row)
                for (int col = 0; col < 3; ++col) r.set_projection(row * 4 + col, r.projection(row * 4 + col) * sc[col]);
        for (auto& p : *r.mutable_clip_planes()) {
            p.set_a(p.a() * sc[0]);
            p.set_b(p.b() * sc[1]);
            p.set_c(p.c() * sc[2]);
        }
    }
    const std::string out = req.SerializeAsString();
    return std::vector<std::uint8_t>(out.begin(), out.end());
}

// ---- the replay --------------------------------------------------------------------------------

namespace {

struct Item {
    double dueS;          // after the run's start
    std::uint32_t request;
    std::uint16_t repetition;
    bool timed;           // false: a state request of the prologue, sent as soon as the last reply is in
};

struct ReplayClient {
    std::optional<zmq::socket_t> socket;
    const RecordedSession* session = nullptr;
    const std::vector<std::vector<std::uint8_t>>* bodies = nullptr;  // retargeted, one per request
    std::vector<Item> schedule;
    std::size_t next = 0;
    double firstTimedS = -1;       // when its first timed request went out: from then on it is active
    bool waiting = false, finished = false;
    bool sessionOpen = false;      // a Hello went out since the last Close of the whole session
    std::uint64_t awaitedId = 0;
    Clock::time_point sentAt{};
    double sentS = 0;
    const Item* awaited = nullptr;
};

double secondsSince(Clock::time_point t0, Clock::time_point t) { return std::chrono::duration<double>(t - t0).count(); }

/// The schedule of client `i` of `n` (ReplayOptions::repeat says which scheme).
std::vector<Item> scheduleFor(const RecordedSession& s, int i, int n, const ReplayOptions& o) {
    constexpr double kGapS = 0.5;  // between the end of one play of a session and the next
    const double d = s.durationS;
    std::vector<Item> out;
    if (o.repeat >= 2) {
        const double start = d * i / n;
        for (int r = 0; r < o.repeat; ++r)
            for (std::uint32_t k = 0; k < s.requests.size(); ++k)
                out.push_back({start + r * (d + kGapS) + s.requests[k].timeS, k, std::uint16_t(r), true});
        return out;
    }
    const double start = o.staggerS * i / n, phase = d * i / n;
    std::uint32_t j = 0;
    while (j < s.requests.size() && s.requests[j].timeS < phase) ++j;
    // The prologue: the state the session had built by `phase` (its last Hello on), renders (and
    // navigations, which build no state) left out.
    std::uint32_t h = j;
    while (h > 0 && !s.requests[h - 1].hello) --h;
    if (h > 0) --h;
    if (j > 0 && s.requests[h].hello)
        for (std::uint32_t k = h; k < j; ++k)
            if (!s.requests[k].render && !s.requests[k].close && !s.requests[k].navigate)
                out.push_back({start, k, 0, false});
    for (std::uint32_t k = j; k < s.requests.size(); ++k)
        out.push_back({start + s.requests[k].timeS - phase, k, 0, true});
    for (std::uint32_t k = 0; k < j; ++k)
        out.push_back({start + d - phase + kGapS + s.requests[k].timeS, k, 0, true});
    return out;
}

void setCurve(zmq::socket_t& sock, const ClientOptions& o) {
    if (o.serverPublicKey.empty()) return;
    char pub[41], sec[41];
    if (o.clientSecretKey.empty()) {
        if (zmq_curve_keypair(pub, sec) != 0) throw std::invalid_argument("this libzmq has no CurveZMQ");
    } else {
        std::copy_n(o.clientSecretKey.c_str(), 41, sec);
        if (zmq_curve_public(pub, sec) != 0) throw std::invalid_argument("the client's secret key is not Z85");
    }
    sock.set(zmq::sockopt::curve_serverkey, o.serverPublicKey);
    sock.set(zmq::sockopt::curve_publickey, std::string(pub, 40));
    sock.set(zmq::sockopt::curve_secretkey, std::string(sec, 40));
}

std::string percent(double f) {
    char b[16];
    std::snprintf(b, sizeof b, "%.1f %%", 100 * f);
    return b;
}

}  // namespace

ReplayRun replaySessions(const std::vector<RecordedSession>& sessions, const ReplayOptions& o) {
    if (sessions.empty()) throw std::invalid_argument("replay: give at least one session");
    if (o.clients < 1 || o.clients > kMaxReplayClients)
        throw std::invalid_argument("replay: --clients takes 1 … " + std::to_string(kMaxReplayClients));
    if (o.repeat < 1 || o.repeat > 100) throw std::invalid_argument("replay: --repeat takes 1 … 100");
    if (!(o.staggerS >= 0)) throw std::invalid_argument("replay: --stagger must not be negative");

    // The catalog, and the series each client plays.
    Client control(o.connection);
    control.hello();
    const std::vector<SeriesSummary> catalog = control.listSeries();
    std::vector<SeriesTarget> pool;
    if (o.series.empty()) {
        for (const auto& c : catalog) pool.push_back({c.id, c.dims});
        if (pool.empty()) throw std::invalid_argument("replay: the server's catalog is empty");
    } else {
        for (const auto& id : o.series) {
            const auto it = std::find_if(catalog.begin(), catalog.end(), [&](const auto& c) { return c.id == id; });
            if (it == catalog.end()) {
                std::string known;
                for (const auto& c : catalog) known += (known.empty() ? "" : ", ") + c.id;
                throw std::invalid_argument("replay: series '" + id + "' is not in the server's catalog (it has: " +
                                            (known.empty() ? "nothing" : known) + ")");
            }
            pool.push_back({it->id, it->dims});
        }
    }

    // Loaded before the clock starts, so that the first run of a sweep does not time a cold load;
    // the sessions' own OpenVolume requests are replayed all the same (and find them resident).
    for (const auto& t : pool) control.openVolume(t.id);

    ReplayRun run;
    run.clients = o.clients;
    // Client i plays session i mod S; its k-th recorded series becomes pool[(i + k) mod T], so that
    // clients spread over the pool. Retargeted bodies are shared by the clients of one mapping.
    std::map<std::pair<std::size_t, std::size_t>, std::vector<std::vector<std::uint8_t>>> bodyCache;
    // Each client is a socket and a TCP connection (≈ 3 descriptors): lift the soft limit (often
    // 1024) to the hard one, and ZeroMQ's own socket limit (1023 by default) to what is needed.
    rlimit files{};
    if (::getrlimit(RLIMIT_NOFILE, &files) == 0 && files.rlim_cur < files.rlim_max) {
        files.rlim_cur = files.rlim_max;
        ::setrlimit(RLIMIT_NOFILE, &files);
    }
    zmq::context_t ctx(2);
    ctx.set(zmq::ctxopt::max_sockets, o.clients + 16);
    std::vector<ReplayClient> clients(std::size_t(o.clients));
    for (int i = 0; i < o.clients; ++i) {
        ReplayClient& c = clients[std::size_t(i)];
        const std::size_t si = std::size_t(i) % sessions.size();
        c.session = &sessions[si];
        const std::size_t shift = std::size_t(i) % pool.size();
        auto& bodies = bodyCache[{si, shift}];
        if (bodies.empty()) {
            std::map<std::string, SeriesTarget> targets;
            std::map<std::string, std::array<int, 3>> dims;
            for (std::size_t k = 0; k < c.session->series.size(); ++k) {
                targets[c.session->series[k].first] = pool[(shift + k) % pool.size()];
                dims[c.session->series[k].first] = c.session->series[k].second;
            }
            for (const auto& q : c.session->requests) bodies.push_back(retargetRequest(q.body, targets, dims));
        }
        c.bodies = &bodies;
        run.targets.push_back(pool[shift].id);
        c.schedule = scheduleFor(*c.session, i, o.clients, o);
        c.socket.emplace(ctx, zmq::socket_type::dealer);
        c.socket->set(zmq::sockopt::linger, 0);
        setCurve(*c.socket, o.connection);
        c.socket->connect(o.connection.address);
    }

    const auto header = wire::headerBytes();
    std::vector<zmq::pollitem_t> items;
    for (auto& c : clients) items.push_back({c.socket->handle(), 0, ZMQ_POLLIN, 0});
    const auto t0 = Clock::now();
    auto lastProgress = t0;
    std::optional<double> windowStart, windowEnd;
    std::size_t windowRenders = 0, windowGold = 0, progressSeen = 0;  // for the progress line
    const double timeoutS = o.connection.timeoutMs / 1000.0;

    auto complete = [&](ReplayClient& c, int index, const wire::DecodedReply* reply, Clock::time_point at) {
        const Item& item = *c.awaited;
        const RecordedRequest& q = c.session->requests[item.request];
        c.waiting = false;
        if (q.render) {
            RenderSample s;
            s.client = index;
            s.repetition = item.repetition;
            s.sentS = c.sentS;
            s.latencyMs = std::chrono::duration<double, std::milli>(at - c.sentAt).count();
            if (reply && reply->reply.has_frame()) {
                const v1::Frame& f = reply->reply.frame();
                s.ok = true;
                s.still = f.codec() != v1::CODEC_JPEG;
                s.queueMs = f.queue_ms();
                s.renderMs = f.render_ms();
                s.encodeMs = f.encode_ms();
                s.serverMs = f.server_ms();
            }
            run.renders.push_back(s);
        }
        if (!reply) {
            ++run.timeouts;
        } else if (reply->reply.has_error()) {
            ++run.errors;
            ++run.errorCodes[wire::errorName(reply->reply.error().code())];
            if (run.firstError.empty()) run.firstError = reply->reply.error().message();
        }
    };

    while (true) {
        const auto now = Clock::now();
        const double nowS = secondsSince(t0, now);
        if (o.maxRunS > 0 && nowS > o.maxRunS) {
            run.truncated = true;
            windowEnd = nowS;
            break;
        }
        double wake = std::numeric_limits<double>::infinity();
        bool active = true;
        for (std::size_t i = 0; i < clients.size(); ++i) {
            ReplayClient& c = clients[i];
            if (c.waiting && nowS - c.sentS > timeoutS) complete(c, int(i), nullptr, now);  // abandoned
            if (!c.waiting && !c.finished && c.next == c.schedule.size()) {
                c.finished = true;
                if (!windowEnd) windowEnd = nowS;
            }
            if (c.firstTimedS < 0) active = false;
            if (c.waiting || c.finished) continue;
            const Item& item = c.schedule[c.next];
            if (item.dueS > nowS) {
                wake = std::min(wake, item.dueS);
                continue;
            }
            // Due (or overdue: its previous reply came late, and then it goes at once).
            if (item.timed) {
                const double lateMs = (nowS - item.dueS) * 1000;
                if (lateMs > 1.0) ++run.lateSends;
                run.maxLateMs = std::max(run.maxLateMs, lateMs);
                if (c.firstTimedS < 0) c.firstTimedS = nowS;
            }
            const auto& body = (*c.bodies)[item.request];
            // Stamped before the send: on a busy machine the woken I/O thread (and the server, on
            // loopback) may run before this thread gets the CPU back.
            c.sentAt = Clock::now();
            c.sentS = secondsSince(t0, c.sentAt);
            try {
                c.socket->send(zmq::buffer(header), zmq::send_flags::sndmore);
                c.socket->send(zmq::buffer(body), zmq::send_flags::none);
            } catch (const zmq::error_t& e) {
                throw std::runtime_error(std::string("replay: cannot send to ") + o.connection.address + ": " + e.what());
            }
            ++run.requests;
            const RecordedRequest& sent = c.session->requests[item.request];
            if (sent.hello) c.sessionOpen = true;
            if (sent.endsSession) c.sessionOpen = false;
            c.waiting = true;
            c.awaited = &item;
            c.awaitedId = c.session->requests[item.request].requestId;
            ++c.next;
        }
        if (windowEnd) break;  // the first client has finished: the window is closed
        if (active && !windowStart) {
            windowStart = nowS;
            run.statsAtStart = control.stats();
        }
        const double waitMs = std::isinf(wake) ? 50.0 : std::clamp((wake - secondsSince(t0, Clock::now())) * 1000, 0.0, 50.0);
        zmq::poll(items.data(), items.size(), std::chrono::milliseconds(std::int64_t(std::ceil(waitMs))));
        for (std::size_t i = 0; i < clients.size(); ++i) {
            if (!(items[i].revents & ZMQ_POLLIN)) continue;
            ReplayClient& c = clients[i];
            while (true) {
                std::vector<zmq::message_t> frames;
                zmq::message_t m;
                if (!c.socket->recv(m, zmq::recv_flags::dontwait)) break;
                const auto at = Clock::now();
                frames.push_back(std::move(m));
                while (frames.back().more()) {
                    zmq::message_t part;
                    if (!c.socket->recv(part, zmq::recv_flags::none)) break;
                    frames.push_back(std::move(part));
                }
                std::vector<wire::Bytes> spans;
                for (auto& f : frames) spans.emplace_back(static_cast<const std::uint8_t*>(f.data()), f.size());
                const wire::DecodedReply d = wire::decodeReply(spans);
                if (!d.ok) throw std::runtime_error("replay: unreadable reply from " + o.connection.address + ": " + d.message);
                // A reply to an abandoned (timed-out) request is dropped; an open's progress
                // reports (LoadProgress, when the logged client asked) precede its answer.
                if (c.waiting && d.reply.request_id() == c.awaitedId && !d.reply.has_load_progress())
                    complete(c, int(i), &d, at);
            }
        }
        if (o.progress && Clock::now() - lastProgress > std::chrono::seconds(2)) {
            lastProgress = Clock::now();
            int started = 0;
            for (const auto& c : clients) started += c.firstTimedS >= 0;
            for (; progressSeen < run.renders.size(); ++progressSeen) {
                const RenderSample& s = run.renders[progressSeen];
                if (!windowStart || s.sentS < *windowStart) continue;
                ++windowRenders;
                windowGold += s.ok && s.latencyMs < kGoldMs;
            }
            double longest = 0;
            for (const auto& c : clients) longest = std::max(longest, c.schedule.empty() ? 0.0 : c.schedule.back().dueS);
            o.progress("replay, " + std::to_string(o.clients) + " clients: " + std::to_string(int(secondsSince(t0, lastProgress))) +
                       " s of ≈" + std::to_string(int(longest)) + ", " + std::to_string(started) + " active, " +
                       std::to_string(run.renders.size()) + " renders" +
                       (windowStart ? ", GOLD so far " + percent(windowRenders ? double(windowGold) / double(windowRenders) : 0)
                                    : std::string(", warming up")) +
                       (run.errors + run.timeouts ? ", " + std::to_string(run.errors) + " errors, " +
                                                        std::to_string(run.timeouts) + " timeouts"
                                                  : std::string()));
        }
    }
    run.windowStartS = windowStart.value_or(*windowEnd);
    run.windowEndS = *windowEnd;
    run.statsAtEnd = control.stats();
    if (run.statsAtStart.is_null()) run.statsAtStart = run.statsAtEnd;
    for (auto& s : run.renders) {
        const bool middle = o.repeat < 3 ? (o.repeat == 1 || s.repetition >= 1) : (s.repetition >= 1 && s.repetition <= o.repeat - 2);
        s.counted = middle && s.sentS >= run.windowStartS && s.sentS < run.windowEndS;
    }
    // End every session still open now rather than at the server's timeout; nothing waits for the
    // answers.
    v1::Request bye;
    bye.mutable_close();
    const std::string byeBody = bye.SerializeAsString();
    for (auto& c : clients) {
        try {
            c.socket->set(zmq::sockopt::linger, 200);
            if (!c.sessionOpen) {
                c.socket.reset();
                continue;
            }
            c.socket->send(zmq::buffer(header), zmq::send_flags::sndmore | zmq::send_flags::dontwait);
            c.socket->send(zmq::buffer(byeBody), zmq::send_flags::dontwait);
        } catch (const zmq::error_t&) {
        }
        c.socket.reset();
    }
    return run;
}

nlohmann::json summarizeRun(const ReplayRun& run) {
    std::vector<double> latency, queue, render, encode, server, transport;
    std::size_t renders = 0, gold = 0, silver = 0, stills = 0, failed = 0;
    for (const auto& s : run.renders) {
        if (!s.counted) continue;
        ++renders;
        latency.push_back(s.latencyMs);
        if (!s.ok) {
            ++failed;
            continue;
        }
        gold += s.latencyMs < kGoldMs;
        silver += s.latencyMs < kSilverMs;
        stills += s.still;
        queue.push_back(s.queueMs);
        render.push_back(s.renderMs);
        encode.push_back(s.encodeMs);
        server.push_back(s.serverMs);
        transport.push_back(std::max(0.0, s.latencyMs - s.serverMs));
    }
    const auto frac = [&](std::size_t k) { return renders ? double(k) / double(renders) : 0.0; };
    nlohmann::json lat = latencySummary(latency);
    nlohmann::json j{{"clients", run.clients},
                     {"renders", renders},
                     {"latency_ms", {{"p50", lat["p50"]}, {"p90", lat["p90"]}, {"p99", lat["p99"]},
                                     {"max", lat["max"]}, {"mean", lat["mean"]}}},
                     {"gold", frac(gold)},
                     {"silver", frac(silver)},
                     {"still_renders", stills},
                     {"failed_renders", failed},
                     {"renders_per_second", run.windowEndS > run.windowStartS
                                                ? double(renders) / (run.windowEndS - run.windowStartS) : 0.0},

                     {"window", {{"start_s", run.windowStartS}, {"end_s", run.windowEndS},
                                 {"seconds", run.windowEndS - run.windowStartS}, {"truncated", run.truncated}}},
                     {"requests", run.requests},
                     {"errors", run.errors},
                     {"error_codes", run.errorCodes},
                     {"timeouts", run.timeouts},
                     {"late_sends", run.lateSends},
                     {"max_late_ms", run.maxLateMs}};
    if (!run.firstError.empty()) j["first_error"] = run.firstError;
    // The replies' own times, split as the server measured them: what limits the latency.
    const std::pair<const char*, const std::vector<double>*> parts[] = {
        {"queue", &queue}, {"render", &render}, {"encode", &encode}, {"server", &server}, {"transport", &transport}};
    for (const auto& [name, values] : parts) {
        const nlohmann::json summary = latencySummary(*values);
        j["limits_ms_p50"][name] = summary["p50"];
        j["limits_ms_p99"][name] = summary["p99"];
    }
    std::set<std::string> series(run.targets.begin(), run.targets.end());
    j["series"] = series;
    // The server's own figures over the window, per device: what limits it.
    nlohmann::json devices = nlohmann::json::array();
    const auto& a = run.statsAtStart;
    const auto& b = run.statsAtEnd;
    if (b.contains("devices")) {
        const double span = std::max(1e-3, (b.value("uptimeMs", 0.0) - a.value("uptimeMs", 0.0)) / 1000);
        for (std::size_t d = 0; d < b["devices"].size(); ++d) {
            const auto& db = b["devices"][d];
            const nlohmann::json da = a.contains("devices") && d < a["devices"].size() ? a["devices"][d] : db;
            // A counter's growth over the window.
            const auto delta = [&](const char* key) {
                return db.value(key, 0.0) - da.value(key, 0.0);
            };
            const double rendered = delta("renders"), batches = delta("batches"),
                         batched = delta("batchedFrames"), launches = delta("launches"),
                         busyMs = delta("busyMs");
            // A share of the busy time (0 where the device was idle all the window).
            const auto share = [&](const char* key) { return busyMs > 0 ? delta(key) / busyMs : 0.0; };
            devices.push_back({{"name", db["name"]},
                               {"renders_per_second", rendered / span},
                               {"busy_fraction", busyMs / (span * 1000)},
                               {"queued_peak", db["queuedPeak"]},
                               {"used_bytes", db["usedBytes"]},
                               {"budget_bytes", db["budgetBytes"]},
                               {"loads", delta("loads")},
                               {"evictions", delta("evictions")},
                               {"batched_frames_share", rendered > 0 ? batched / rendered : 0.0},
                               // Frames per launch of those that shared one (1 where none did).
                               {"frames_per_batch", batches > 0 ? batched / batches : 1.0},
                               // Where the busy time went: renderer calls (request to images in
                               // host memory), their GPU kernels and their frame preparation.
                               {"launches_per_second", launches / span},
                               {"frames_per_launch", launches > 0 ? rendered / launches : 0.0},
                               {"render_share", share("renderMs")},
                               {"kernel_share", share("kernelMs")},
                               {"prepare_share", share("prepareMs")},
                               {"exact_sampler_share", rendered > 0 ? delta("exactFrames") / rendered : 0.0},
                               // Dispatches whose batches of several series ran side by side.
                               {"side_by_side_per_second", delta("sideBySide") / span}});
        }
    }
    j["server_devices"] = devices;
    return j;
}

}  // namespace vx::net
