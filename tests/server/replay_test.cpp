// The command log and `voxcast replay` (issue 9, TR §6.3): the log format and its reader's bad-input
// handling, a log → replay → log round trip (same request bytes, same order, same timing), a replay
// of several clients whose GOLD/SILVER figures agree with the replies' own times, the series mapping
// and its errors, the server's per-device Stats, and the command line.
#include <sys/wait.h>

#include <fstream>
#include <thread>

#include "server_test_util.h"
#include "voxcast.pb.h"
#include "vx/net/command_log.h"
#include "vx/net/replay.h"
#include "wire.h"

namespace vx::test {
namespace {

using Clock = std::chrono::steady_clock;
using server::DeviceSpec;
using server::ServerConfig;
namespace v1 = voxcast::v1;

std::vector<std::uint8_t> slurpBytes(const fs::path& p) {
    std::ifstream in(p, std::ios::binary);
    return std::vector<std::uint8_t>(std::istreambuf_iterator<char>(in), {});
}

void writeBytes(const fs::path& p, const std::vector<std::uint8_t>& bytes) {
    std::ofstream out(p, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
}

/// The one log file a folder holds (a server that served one connection).
fs::path onlyLog(const fs::path& dir) {
    std::vector<fs::path> logs;
    for (const auto& e : fs::directory_iterator(dir))
        if (e.path().extension() == ".vxlog") logs.push_back(e.path());
    EXPECT_EQ(logs.size(), 1u) << dir;
    return logs.empty() ? fs::path() : logs.front();
}

ServerConfig loggingServer(const fs::path& data, const fs::path& logs) {
    ServerConfig cfg;
    cfg.dataDir = data;
    cfg.devices = {DeviceSpec{}};
    cfg.commandLogDir = logs;
    return cfg;
}

/// A short scripted session at 64²: load, a TF, renders 60 ms apart, a clip plane, a still, close.
void scriptedSession(const net::ClientOptions& options) {
    net::Client c(options);
    c.hello();
    const auto meta = c.openVolume(c.listSeries().at(0).id);
    c.setTransferFunction(1, TransferFunction({{-1000, 0, 0, 0, 0}, {500, 0.2, 0.2, 0.1, 0.05}, {1100, 0.8, 0.8, 0.8, 0.8}}));
    const auto t0 = Clock::now();
    for (int i = 0; i < 12; ++i) {
        std::this_thread::sleep_until(t0 + std::chrono::milliseconds(60 * (i + 1)));
        net::RenderRequest q = viewRequest(meta, 64, 64);
        q.projection = projectionForNamedView(NamedView{10.0 * i, 20, 1}, meta.series.dims, meta.indexToPatient, 64, 64);
        q.tfId = 1;
        if (i >= 8) q.clipPlanes = {Vec4d(0, 0, 1, -double(i))};
        c.render(q);
    }
    std::this_thread::sleep_until(t0 + std::chrono::milliseconds(60 * 14));
    net::RenderRequest still = viewRequest(meta, 64, 64);
    still.interactive = false;
    still.codec = net::Codec::Png;
    c.render(still);
    c.close("");
}

/// The well-formed requests of a log, with their times relative to the first.
std::vector<std::pair<double, std::vector<std::uint8_t>>> requestsOf(const net::CommandLog& log) {
    std::vector<std::pair<double, std::vector<std::uint8_t>>> out;
    for (const auto& r : log.records)
        if (r.kind == net::LogRecordKind::Request && r.status == 0) out.emplace_back(double(r.timeUs) * 1e-6, r.payload);
    for (auto it = out.rbegin(); it != out.rend(); ++it) it->first -= out.front().first;
    return out;
}

// ---- the log format ----------------------------------------------------------------------------

TEST(CommandLog, WritesAndReadsRecordsExactly) {
    TempDir tmp("cmdlog-rw");
    const fs::path file = tmp.path / "a.vxlog";
    const auto t0 = Clock::now();
    {
        net::CommandLogWriter w(file, {{"connection", 7}});
        const std::vector<std::uint8_t> a{1, 2, 3}, b(5000, 0xab);
        w.append(net::LogRecordKind::Request, 0, t0 + std::chrono::milliseconds(5), 3, a.data(), a.size());
        w.append(net::LogRecordKind::Series, 0, t0 + std::chrono::milliseconds(6), 3, b.data(), b.size());
        w.append(net::LogRecordKind::Request, 5, t0 + std::chrono::milliseconds(900), 0, nullptr, 0);
        // Flushed with every record: a reader sees them while the writer is still open.
        EXPECT_EQ(net::readCommandLog(file).records.size(), 3u);
    }
    EXPECT_THROW(net::CommandLogWriter(file, {}), net::CommandLogError);  // never overwrites a log
    const net::CommandLog log = net::readCommandLog(file);
    EXPECT_EQ(log.meta["format"], "voxcast.cmdlog/1");
    EXPECT_EQ(log.meta["connection"], 7);
    EXPECT_TRUE(log.meta.contains("startedUnixUs"));
    ASSERT_EQ(log.records.size(), 3u);
    EXPECT_EQ(log.records[0].payload, (std::vector<std::uint8_t>{1, 2, 3}));
    EXPECT_EQ(log.records[0].session, 3u);
    EXPECT_EQ(log.records[1].kind, net::LogRecordKind::Series);
    EXPECT_EQ(log.records[1].payload.size(), 5000u);
    EXPECT_EQ(log.records[2].status, 5);
    EXPECT_TRUE(log.records[2].payload.empty());
    // Stamps are µs after the writer's start, which came just before t0 + 5 ms.
    EXPECT_NEAR(double(log.records[2].timeUs - log.records[0].timeUs), 895000.0, 1.0);
}

TEST(CommandLog, TruncatedOrCorruptLogsAreClearErrorsNeverCrashes) {
    TempDir tmp("cmdlog-bad");
    const fs::path good = tmp.path / "good.vxlog";
    std::vector<std::size_t> boundaries;
    {
        net::CommandLogWriter w(good, {});
        boundaries.push_back(fs::file_size(good));
        for (int i = 0; i < 4; ++i) {
            const std::vector<std::uint8_t> p(std::size_t(10 + i * 7), std::uint8_t(i));
            w.append(net::LogRecordKind::Request, 0, Clock::now(), 1, p.data(), p.size());
            boundaries.push_back(fs::file_size(good));
        }
    }
    const auto bytes = slurpBytes(good);
    const fs::path bad = tmp.path / "bad.vxlog";
    // Every truncation: a cut at a record boundary is a shorter log, any other cut an error naming it.
    for (std::size_t cut = 0; cut < bytes.size(); ++cut) {
        writeBytes(bad, std::vector<std::uint8_t>(bytes.begin(), bytes.begin() + std::ptrdiff_t(cut)));
        const auto b = std::find(boundaries.begin(), boundaries.end(), cut);
        if (b != boundaries.end()) {
            EXPECT_EQ(net::readCommandLog(bad).records.size(), std::size_t(b - boundaries.begin())) << cut;
            continue;
        }
        try {
            net::readCommandLog(bad);
            ADD_FAILURE() << "a log cut at byte " << cut << " was read";
        } catch (const net::CommandLogError& e) {
            const std::string m = e.what();
            EXPECT_NE(m.find(bad.string()), std::string::npos) << m;
            EXPECT_TRUE(m.find("truncated") != std::string::npos || m.find("not a Voxcast command log") != std::string::npos)
                << "cut " << cut << ": " << m;
        }
    }
    // A flipped payload byte fails the checksum.
    auto flipped = bytes;
    flipped[boundaries[2] + 24] ^= 0x40;
    writeBytes(bad, flipped);
    try {
        net::readCommandLog(bad);
        ADD_FAILURE() << "a corrupt record was read";
    } catch (const net::CommandLogError& e) {
        EXPECT_NE(std::string(e.what()).find("record 2"), std::string::npos) << e.what();
        EXPECT_NE(std::string(e.what()).find("checksum"), std::string::npos) << e.what();
    }
    // A huge length is refused before anything is allocated.
    auto huge = bytes;
    huge[boundaries[1] + 3] = 0x7f;
    writeBytes(bad, huge);
    EXPECT_THROW(net::readCommandLog(bad), net::CommandLogError);
    // Another version, another file type, a missing file.
    auto v2 = bytes;
    v2[8] = 2;
    writeBytes(bad, v2);
    try {
        net::readCommandLog(bad);
        ADD_FAILURE();
    } catch (const net::CommandLogError& e) {
        EXPECT_NE(std::string(e.what()).find("version 2"), std::string::npos) << e.what();
    }
    writeBytes(bad, std::vector<std::uint8_t>{'{', '}', '\n'});
    EXPECT_THROW(net::readCommandLog(bad), net::CommandLogError);
    EXPECT_THROW(net::readCommandLog(tmp.path / "absent.vxlog"), net::CommandLogError);
    // A log with only malformed requests has nothing to replay.
    {
        net::CommandLogWriter w(tmp.path / "junk.vxlog", {});
        const std::vector<std::uint8_t> junk{0xff, 0xff};
        w.append(net::LogRecordKind::Request, 5, Clock::now(), 0, junk.data(), junk.size());
    }
    EXPECT_THROW(net::loadRecordedSession(tmp.path / "junk.vxlog"), net::CommandLogError);
}

// ---- the server's log, replayed ------------------------------------------------------------------

struct RecordedFixture {
    TempDir tmp{"replay"};
    fs::path data = tmp.path / "data", logsA = tmp.path / "logs-a";
    fs::path session;
    RecordedFixture() {
        fs::create_directories(data);
        writeBallVolume(data / "ball.nrrd", {24, 24, 20}, 2);
        TestServer a(loggingServer(data, logsA));
        scriptedSession(a.clientOptions("recorder"));
        a.server->stop();
        session = onlyLog(logsA);
    }
};

TEST(Replay, TheServerLogsEveryRequestOfASessionWithItsSeries) {
    RecordedFixture f;
    const net::CommandLog log = net::readCommandLog(f.session);
    // Hello, ListSeries, OpenVolume (after its Series record), SetTransferFunction, 13 renders, Close.
    std::vector<v1::Request::BodyCase> kinds;
    int seriesRecords = 0;
    for (const auto& r : log.records) {
        if (r.kind == net::LogRecordKind::Series) {
            ++seriesRecords;
            v1::SeriesSummary s;
            ASSERT_TRUE(s.ParseFromArray(r.payload.data(), int(r.payload.size())));
            EXPECT_EQ(s.dims(2), 20);
            EXPECT_TRUE(kinds.back() == v1::Request::kListSeries);  // right before its OpenVolume
            continue;
        }
        v1::Request q;
        ASSERT_TRUE(q.ParseFromArray(r.payload.data(), int(r.payload.size())));
        EXPECT_EQ(r.status, 0);
        kinds.push_back(q.body_case());
        EXPECT_NE(r.session, 0u);
    }
    EXPECT_EQ(seriesRecords, 1);
    ASSERT_EQ(kinds.size(), 18u);
    EXPECT_EQ(kinds.front(), v1::Request::kHello);
    EXPECT_EQ(kinds[2], v1::Request::kOpenVolume);
    EXPECT_EQ(std::count(kinds.begin(), kinds.end(), v1::Request::kRender), 13);
    EXPECT_EQ(kinds.back(), v1::Request::kClose);
}

TEST(Replay, MalformedRequestsAreLoggedWithTheirErrorAndSkippedByTheReplay) {
    TempDir tmp("replay-bad");
    writeBallVolume(tmp.path / "ball.nrrd", {16, 16, 16}, 1);
    TestServer ts(loggingServer(tmp.path, tmp.path / "logs"));
    net::Client c(ts.clientOptions("bad"));
    const auto header = wire::headerBytes();
    // Before any Hello: a body that does not parse, then a wrong header; then a real session.
    EXPECT_FALSE(c.exchangeRaw({header, {0xff, 0xff, 0xff}}, 5000).empty());
    EXPECT_FALSE(c.exchangeRaw({{'X', 'X', 'X', 'X', 1, 0}, {0x08, 0x01}}, 5000).empty());
    c.hello();
    c.ping();
    c.close("");
    ts.server->stop();
    const net::CommandLog log = net::readCommandLog(onlyLog(tmp.path / "logs"));
    ASSERT_EQ(log.records.size(), 5u);
    EXPECT_EQ(log.records[0].status, std::uint8_t(v1::ERROR_BAD_MESSAGE));
    EXPECT_EQ(log.records[0].payload, (std::vector<std::uint8_t>{0xff, 0xff, 0xff}));  // as received
    EXPECT_EQ(log.records[0].session, 0u);
    EXPECT_EQ(log.records[1].status, std::uint8_t(v1::ERROR_BAD_HEADER));
    EXPECT_EQ(log.records[2].status, 0);
    EXPECT_NE(log.records[2].session, 0u);
    const net::RecordedSession s = net::loadRecordedSession(onlyLog(tmp.path / "logs"));
    EXPECT_EQ(s.skipped, 2u);
    ASSERT_EQ(s.requests.size(), 3u);  // Hello, Ping, Close
    EXPECT_TRUE(s.requests.front().hello);
    EXPECT_DOUBLE_EQ(s.requests.front().timeS, 0.0);
    EXPECT_TRUE(s.requests.back().endsSession);
}

TEST(Replay, AConnectionKeepsItsFileAcrossAHelloAndANewSessionAfterCloseStartsAnother) {
    TempDir tmp("replay-files");
    writeBallVolume(tmp.path / "ball.nrrd", {16, 16, 16}, 1);
    TestServer ts(loggingServer(tmp.path, tmp.path / "logs"));
    {
        net::Client c(ts.clientOptions("files"));
        c.hello();
        c.hello();  // restarts the session on the same connection: same file
        c.ping();
        c.close("");  // ends the session: the file is complete
        c.ping();     // the client says Hello again on the same connection: a new file
        c.close("");  // answered before the server stops (the destructor's Close is not waited for)
    }
    ts.server->stop();
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(tmp.path / "logs")) files.push_back(e.path());
    std::sort(files.begin(), files.end());
    ASSERT_EQ(files.size(), 2u);
    auto kinds = [](const fs::path& f) {
        std::vector<v1::Request::BodyCase> out;
        for (const auto& r : net::readCommandLog(f).records) {
            v1::Request q;
            EXPECT_TRUE(q.ParseFromArray(r.payload.data(), int(r.payload.size())));
            out.push_back(q.body_case());
        }
        return out;
    };
    using B = v1::Request::BodyCase;
    EXPECT_EQ(kinds(files[0]), (std::vector<B>{B::kHello, B::kHello, B::kPing, B::kClose}));
    EXPECT_EQ(kinds(files[1]), (std::vector<B>{B::kHello, B::kPing, B::kClose}));
    EXPECT_EQ(net::readCommandLog(files[0]).meta["connection"], 1);
    EXPECT_EQ(net::readCommandLog(files[1]).meta["connection"], 2);
}

TEST(Replay, ALogReplayedIsTheSameRequestsInTheSameOrderAtTheSameTimes) {
    RecordedFixture f;
    const net::RecordedSession session = net::loadRecordedSession(f.session);
    EXPECT_EQ(session.requests.size(), 18u);
    EXPECT_NEAR(session.durationS, 0.84, 0.3);
    // Replayed against a second server that logs too: its log must hold the same requests.
    const fs::path logsB = f.tmp.path / "logs-b";
    TestServer b(loggingServer(f.data, logsB));
    net::ReplayOptions o;
    o.connection = b.clientOptions("replay");
    o.clients = 1;
    const net::ReplayRun run = net::replaySessions({session}, o);
    EXPECT_EQ(run.errors, 0u) << run.firstError;
    EXPECT_EQ(run.timeouts, 0u);
    EXPECT_EQ(run.requests, 18u);
    b.server->stop();
    // The replay's own control connection (catalog, Stats) has a log of its own; the client's is the
    // one that starts with the recorded Hello.
    const auto recorded = requestsOf(net::readCommandLog(f.session));
    std::vector<std::pair<double, std::vector<std::uint8_t>>> replayed;
    for (const auto& e : fs::directory_iterator(logsB)) {
        auto reqs = requestsOf(net::readCommandLog(e.path()));
        if (!reqs.empty() && reqs.front().second == recorded.front().second) replayed = std::move(reqs);
    }
    ASSERT_EQ(replayed.size(), recorded.size());
    // Tolerance: the replay sends within ≈1 ms of each time (poll granularity) once the previous reply
    // is in; 64² renders of a small volume answer in milliseconds, far inside the 60 ms gaps, so 40 ms
    // covers a loaded 2-core machine's scheduling without hiding a time compression or a drift (each
    // time is compared on its own, from the session's start).
    constexpr double kToleranceS = 0.040;
    for (std::size_t i = 0; i < recorded.size(); ++i) {
        EXPECT_EQ(replayed[i].second, recorded[i].second) << "request " << i << " differs";
        EXPECT_NEAR(replayed[i].first, recorded[i].first, kToleranceS) << "request " << i;
    }
    EXPECT_GT(recorded.back().first, 0.7);  // the session did take its time: no compression to test against
}

TEST(Replay, SeveralClientsCompleteAndGoldSilverAgreeWithTheRepliesTimes) {
    RecordedFixture f;
    const net::RecordedSession session = net::loadRecordedSession(f.session);
    // A second series, so that the clients spread over the catalog (and the cameras are refitted).
    writeBallVolume(f.data / "ball2.nrrd", {30, 28, 26}, 5);
    TestServer b(loggingServer(f.data, f.tmp.path / "logs-b"));
    net::ReplayOptions o;
    o.connection = b.clientOptions("replay");
    o.clients = 4;
    o.staggerS = 0.2;
    std::vector<std::string> lines;
    o.progress = [&](const std::string& l) { lines.push_back(l); };
    const net::ReplayRun run = net::replaySessions({session}, o);
    EXPECT_EQ(run.errors, 0u) << run.firstError;
    EXPECT_EQ(run.timeouts, 0u);
    EXPECT_EQ(std::set<std::string>(run.targets.begin(), run.targets.end()).size(), 2u);
    ASSERT_FALSE(run.renders.empty());
    EXPECT_LT(run.windowStartS, run.windowEndS);
    EXPECT_GE(run.windowStartS, 0.2 * 3 / 4 - 0.01);  // the last client starts at 3/4 of the stagger
    std::size_t counted = 0, gold = 0, silver = 0;
    std::vector<double> latencies;
    for (const auto& s : run.renders) {
        EXPECT_TRUE(s.ok);
        // A reply's own times fit inside the latency the client saw.
        EXPECT_GE(s.latencyMs + 1e-6, s.serverMs) << "client " << s.client << " sent at " << s.sentS << " rep " << s.repetition;
        EXPECT_GE(s.serverMs + 1e-6, s.queueMs + s.renderMs);
        if (!s.counted) continue;
        EXPECT_GE(s.sentS, run.windowStartS);
        EXPECT_LT(s.sentS, run.windowEndS);
        ++counted;
        gold += s.latencyMs < net::kGoldMs;
        silver += s.latencyMs < net::kSilverMs;
        latencies.push_back(s.latencyMs);
    }
    ASSERT_GT(counted, 4u);
    const nlohmann::json j = net::summarizeRun(run);
    EXPECT_EQ(j["clients"], 4);
    EXPECT_EQ(j["renders"], counted);
    EXPECT_DOUBLE_EQ(j["gold"].get<double>(), double(gold) / double(counted));
    EXPECT_DOUBLE_EQ(j["silver"].get<double>(), double(silver) / double(counted));
    EXPECT_DOUBLE_EQ(j["latency_ms"]["max"].get<double>(), *std::max_element(latencies.begin(), latencies.end()));
    EXPECT_LE(j["latency_ms"]["p50"].get<double>(), j["latency_ms"]["p99"].get<double>());
    EXPECT_GE(j["silver"].get<double>(), j["gold"].get<double>());
    for (const char* k : {"queue", "render", "encode", "server", "transport"}) EXPECT_TRUE(j["limits_ms_p50"].contains(k)) << k;
    // The server's figures over the window: it rendered at least what the replay counted.
    ASSERT_EQ(j["server_devices"].size(), 1u);
    const auto& dev = j["server_devices"][0];
    EXPECT_GT(dev["renders_per_second"].get<double>(), 0.0);
    EXPECT_GE(dev["busy_fraction"].get<double>(), 0.0);
    EXPECT_LE(dev["busy_fraction"].get<double>(), 1.0 + 1e-6);
    EXPECT_GT(dev["render_share"].get<double>(), 0.0);
    EXPECT_LE(dev["render_share"].get<double>(), 1.0 + 1e-6);
    EXPECT_EQ(dev["kernel_share"].get<double>(), 0.0);  // a CPU device
    EXPECT_GT(dev["launches_per_second"].get<double>(), 0.0);
    EXPECT_GT(dev["used_bytes"].get<double>(), 0.0);
    (void)lines;
}

TEST(Replay, TheTrSchemeCountsTheMiddleRepetitionOnly) {
    RecordedFixture f;
    const net::RecordedSession session = net::loadRecordedSession(f.session);
    TestServer b(loggingServer(f.data, f.tmp.path / "logs-b"));
    net::ReplayOptions o;
    o.connection = b.clientOptions("replay");
    o.clients = 2;
    o.repeat = 3;
    const net::ReplayRun run = net::replaySessions({session}, o);
    EXPECT_EQ(run.errors, 0u) << run.firstError;
    std::size_t counted = 0;
    for (const auto& s : run.renders) {
        if (s.counted) {
            EXPECT_EQ(s.repetition, 1);
        }
        counted += s.counted;
    }
    EXPECT_GE(counted, 13u);  // both clients' middle repetitions lie inside the window
    EXPECT_NEAR(run.windowStartS, session.durationS / 2, 0.1);  // client 1 starts at D/N
}

TEST(Replay, ASeriesMissingFromTheCatalogIsAClearError) {
    RecordedFixture f;
    const net::RecordedSession session = net::loadRecordedSession(f.session);
    TestServer b(loggingServer(f.data, f.tmp.path / "logs-b"));
    net::ReplayOptions o;
    o.connection = b.clientOptions("replay");
    o.series = {"nrrd:00000000deadbeef"};
    try {
        net::replaySessions({session}, o);
        ADD_FAILURE() << "a missing series was replayed";
    } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("'nrrd:00000000deadbeef' is not in the server's catalog"), std::string::npos)
            << e.what();
    }
    o.series = {};
    o.clients = 0;
    EXPECT_THROW(net::replaySessions({session}, o), std::invalid_argument);
}

TEST(Replay, RetargetingRefitsTheCameraAndPlanesToTheTargetsDims) {
    v1::Request q;
    q.set_request_id(9);
    v1::Render& r = *q.mutable_render();
    r.set_series_id("rec");
    const Mat4d p = projectionForNamedView(NamedView{30, 20, 1}, {100, 80, 60}, Mat4d::identity(), 64, 64);
    for (int i = 0; i < 16; ++i) r.add_projection(p.m[i / 4][i % 4]);
    v1::Plane* pl = r.add_clip_planes();
    pl->set_a(0), pl->set_b(0), pl->set_c(1), pl->set_d(-30);
    const std::string bytes = q.SerializeAsString();
    const std::vector<std::uint8_t> body(bytes.begin(), bytes.end());
    const std::map<std::string, std::array<int, 3>> dims{{"rec", {100, 80, 60}}};
    // Same series, same dims: the bytes as recorded.
    EXPECT_EQ(net::retargetRequest(body, {{"rec", {"rec", {100, 80, 60}}}}, dims), body);
    // Another series of other dims: the target's corner (w−1, h−1, d−1) lands where the recorded one did,
    // and the plane cuts at the same fraction of z.
    const auto out = net::retargetRequest(body, {{"rec", {"tgt", {50, 40, 30}}}}, dims);
    v1::Request t;
    ASSERT_TRUE(t.ParseFromArray(out.data(), int(out.size())));
    EXPECT_EQ(t.render().series_id(), "tgt");
    EXPECT_EQ(t.request_id(), 9u);
    auto project = [](const google::protobuf::RepeatedField<double>& m, Vec4d v) {
        double o[4];
        for (int row = 0; row < 4; ++row)
            o[row] = m[row * 4] * v.x + m[row * 4 + 1] * v.y + m[row * 4 + 2] * v.z + m[row * 4 + 3] * v.w;
        return Vec3d(o[0] / o[3], o[1] / o[3], o[2] / o[3]);
    };
    const Vec3d a = project(r.projection(), Vec4d(99, 79, 59, 1)), b = project(t.render().projection(), Vec4d(49, 39, 29, 1));
    EXPECT_NEAR(a.x, b.x, 1e-9);
    EXPECT_NEAR(a.y, b.y, 1e-9);
    EXPECT_NEAR(a.z, b.z, 1e-12);
    const auto& plane = t.render().clip_planes(0);
    EXPECT_NEAR(plane.c() * 29.0 * 30.0 / 59.0 + plane.d(), 0.0, 1e-9);  // z = 30/59 of the way, as recorded
}

// ---- Stats -----------------------------------------------------------------------------------------

TEST(ServerStats, PerDeviceRateBusyTimeAndQueuePeak) {
    ServedFolder f("stats");
    writeBallVolume(f.dir.path / "ball.nrrd", {24, 24, 20}, 2);
    f.cfg.testRenderDelayMs = 30;  // renders queue up behind each other
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions());
    const auto meta = c.openVolume(c.listSeries().at(0).id);
    net::RenderRequest q = viewRequest(meta, 32, 32);
    q.interactive = false;  // stills queue, never superseded
    for (int i = 0; i < 5; ++i) c.sendRender(q);
    for (int i = 0; i < 5; ++i) c.receiveRender(60000);
    const auto s = c.stats();
    const auto& d = s["devices"][0];
    EXPECT_GE(d["queuedPeak"].get<int>(), 3);
    EXPECT_GT(d["busyMs"].get<double>(), 5 * 30.0 - 1);
    EXPECT_GT(d["rendersPerSecond"].get<double>(), 0.0);
    EXPECT_LE(d["busyMs"].get<double>(), s["uptimeMs"].get<double>());
    EXPECT_GT(d["usedBytes"].get<double>(), 0.0);
    EXPECT_EQ(d["evictions"], 0);
    // The CPU renders one frame a call; the test delay is outside the renderer's time. (The last
    // Ready may reach the frontend after the Stats request.)
    EXPECT_GE(d["launches"].get<int>(), 4);
    EXPECT_LE(d["launches"].get<int>(), 5);
    EXPECT_GT(d["renderMs"].get<double>(), 0.0);
    EXPECT_LT(d["renderMs"].get<double>(), d["busyMs"].get<double>() - 4 * 30.0);
    EXPECT_EQ(d["kernelMs"].get<double>(), 0.0);
    EXPECT_EQ(d["prepareMs"].get<double>(), 0.0);
    EXPECT_EQ(d["exactFrames"], 0);
}

// ---- the command line ------------------------------------------------------------------------------

TEST(ReplayCli, RunsAListOfClientCountsWritesJsonAndRefusesACorruptLog) {
    RecordedFixture f;
    TestServer b(loggingServer(f.data, f.tmp.path / "logs-b"));
    const fs::path json = f.tmp.path / "replay.json", plot = f.tmp.path / "replay.png";
    const std::string cmd = std::string(VX_VOXCAST_BINARY) + " replay --server " + b.endpoint +
                            " --clients 1,2 --stagger 0.2 --pause 0.2 --json " + json.string() + " --plot " +
                            plot.string() + " " + f.session.string() + " 2>" + (f.tmp.path / "err").string();
    const int status = std::system(cmd.c_str());
    ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << cmd;
    const auto j = nlohmann::json::parse(std::ifstream(json));
    ASSERT_EQ(j["runs"].size(), 2u);
    EXPECT_EQ(j["scheme"]["name"], "phase-offset");
    for (const auto& run : j["runs"]) {
        for (const char* k : {"clients", "renders", "latency_ms", "gold", "silver", "limits_ms_p50", "window"})
            EXPECT_TRUE(run.contains(k)) << k;
        for (const char* k : {"p50", "p90", "p99", "max"}) EXPECT_TRUE(run["latency_ms"].contains(k)) << k;
    }
    EXPECT_EQ(j["runs"][1]["clients"], 2);
    // python3-matplotlib is part of the stack (scripts/setup.sh).
    const auto log = slurpBytes(f.tmp.path / "err");
    EXPECT_TRUE(fs::exists(plot) && fs::file_size(plot) > 1000) << std::string(log.begin(), log.end());

    auto bytes = slurpBytes(f.session);
    bytes.resize(bytes.size() - 3);
    writeBytes(f.tmp.path / "cut.vxlog", bytes);
    const std::string bad = std::string(VX_VOXCAST_BINARY) + " replay --server " + b.endpoint + " " +
                            (f.tmp.path / "cut.vxlog").string() + " 2>" + (f.tmp.path / "err2").string();
    const int badStatus = std::system(bad.c_str());
    EXPECT_TRUE(WIFEXITED(badStatus) && WEXITSTATUS(badStatus) == 2);
    std::ifstream err(f.tmp.path / "err2");
    const std::string message((std::istreambuf_iterator<char>(err)), {});
    EXPECT_NE(message.find("truncated"), std::string::npos) << message;

    // serve --log-commands with a folder it cannot make refuses to start, saying why.
    const std::string serve = std::string(VX_VOXCAST_BINARY) + " serve --listen tcp://127.0.0.1:0 --data " +
                              f.data.string() + " --devices cpu --log-commands /proc/voxcast-logs 2>" +
                              (f.tmp.path / "err3").string();
    const int serveStatus = std::system(serve.c_str());
    EXPECT_TRUE(WIFEXITED(serveStatus) && WEXITSTATUS(serveStatus) == 2);
    const auto serveErr = slurpBytes(f.tmp.path / "err3");
    EXPECT_NE(std::string(serveErr.begin(), serveErr.end()).find("--log-commands: cannot use /proc/voxcast-logs"),
              std::string::npos)
        << std::string(serveErr.begin(), serveErr.end());
}

}  // namespace
}  // namespace vx::test
