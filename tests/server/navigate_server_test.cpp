// One-click navigation as a server request (issue 8, protocol 1.3): a Navigate of a served series
// answers exactly what vx::navigateToSegment computes locally on the same files (the label map and
// the CT), every bad Navigate gets a clear Error and the server serves on, the command log records
// it and a replay of that log plays it without an error, and the client sends none to a 1.2 server.
#include <algorithm>
#include <cmath>
#include <tuple>

#include "old_server.h"
#include "server_test_util.h"
#include "voxcast.pb.h"
#include "vx/geometry/navigate.h"
#include "vx/net/command_log.h"
#include "vx/net/protocol.h"
#include "vx/net/replay.h"
#include "vx/volume/segment_stats.h"
#include "wire.h"

namespace vx::test {
namespace {

namespace v1 = voxcast::v1;

constexpr std::array<int, 3> kBallDims{48, 40, 32};

/// The labelled ball (writeBallLabels: labels 3 and 7, the two halves of a ball) as the local
/// navigation takes it: the CT, its label map and the map's statistics.
struct LocalBall {
    Volume ct, labels;
    std::vector<SegmentStats> stats;
    explicit LocalBall(const fs::path& dir)
        : ct(loadVolume(dir / "ball.nrrd")), labels(loadLabelMap(dir / "ball_labels.nrrd", ct)),
          stats(segmentStatistics(labels)) {}
    const SegmentStats& stat(int label) const {
        for (const SegmentStats& s : stats)
            if (s.label == label) return s;
        throw std::invalid_argument("no label " + std::to_string(label));
    }
};

/// The server's answer equals the local navigation to 1e-9: P, the planes, the camera, the angles
/// and the occlusion.
void expectSameNavigation(const net::NavigationResult& got, const Navigation& want) {
    constexpr double kTol = 1e-9;
    EXPECT_EQ(got.label, want.label);
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c)
            EXPECT_NEAR(got.projection.m[r][c], want.projection.m[r][c],
                        kTol * std::max(1.0, std::abs(want.projection.m[r][c])))
                << "P[" << r << "][" << c << "]";
    ASSERT_EQ(got.clipPlanes.size(), want.clipPlanes.size());
    for (std::size_t i = 0; i < want.clipPlanes.size(); ++i)
        for (int k = 0; k < 4; ++k)
            EXPECT_NEAR(got.clipPlanes[i][k], want.clipPlanes[i][k], kTol) << "plane " << i << "[" << k << "]";
    for (int k = 0; k < 3; ++k) {
        EXPECT_NEAR(got.camera.position[k], want.camera.position[k], kTol);
        EXPECT_NEAR(got.camera.focalPoint[k], want.camera.focalPoint[k], kTol);
        EXPECT_NEAR(got.camera.viewUp[k], want.camera.viewUp[k], kTol);
    }
    EXPECT_NEAR(got.camera.viewAngleDeg, want.camera.viewAngleDeg, kTol);
    EXPECT_NEAR(got.camera.clippingNear, want.camera.clippingNear, kTol);
    EXPECT_NEAR(got.camera.clippingFar, want.camera.clippingFar, kTol);
    EXPECT_FALSE(got.camera.parallelProjection);
    EXPECT_NEAR(got.azimuthDeg, want.azimuthDeg, kTol);
    EXPECT_NEAR(got.elevationDeg, want.elevationDeg, kTol);
    EXPECT_NEAR(got.occlusionMm, want.chosen.occlusion, kTol);
}

/// `f` throws a ServerError with `code` whose sentence contains `words`.
template <class F>
void expectServerError(F&& f, const std::string& code, const std::string& words) {
    try {
        f();
        ADD_FAILURE() << "expected " << code;
    } catch (const net::ServerError& e) {
        EXPECT_EQ(e.codeName(), code) << e.what();
        EXPECT_NE(std::string(e.what()).find(words), std::string::npos) << e.what();
    }
}

TEST(ServerNavigate, AnswersWhatTheLocalNavigationComputesOnTheSameFiles) {
    ServedFolder f("srv-nav-exact");
    TestServer& ts = f.withLabelledBall("ball", kBallDims, 0).serve();
    net::Client c(ts.clientOptions("navigate"));
    EXPECT_EQ(c.hello().minor, int(net::kProtocolMinor));
    EXPECT_GE(c.serverMinor(), int(net::kNavigateMinor));
    const std::string id = c.listSeries().at(0).id;
    const net::VolumeMeta meta = c.openVolume(id);
    ASSERT_EQ(meta.segments.size(), 2u);

    const LocalBall local(f.dir.path / "ball");
    for (const auto& [label, w, h] : {std::tuple{3, 64, 48}, std::tuple{7, 40, 72}}) {
        SCOPED_TRACE("label " + std::to_string(label));
        NavigationOptions o;
        o.width = w;
        o.height = h;
        const Navigation want = navigateToSegment(local.labels, local.stat(label), o, &local.ct);
        const net::NavigationResult got = c.navigate(id, label, w, h);
        expectSameNavigation(got, want);
        ASSERT_FALSE(got.clipPlanes.empty());
        // The answer drives a Render as it stands: P and the plane of volume space.
        net::RenderRequest q;
        q.seriesId = id;
        q.projection = got.projection;
        q.width = w;
        q.height = h;
        q.clipPlanes = got.clipPlanes;
        const net::RenderResult r = c.render(q);
        EXPECT_EQ(r.width, w);
    }
    // The cache counts the label map kept for navigation beside the renderer's segment indices.
    const auto st = c.stats();
    EXPECT_GE(st["devices"][0]["usedBytes"].get<std::uint64_t>(),
              local.ct.sizeBytes() + local.labels.voxelCount() + local.labels.sizeBytes());
}

TEST(ServerNavigate, OnTheAbdomenTheOrgansViewsAreTheLocalOnes) {
    VX_REQUIRE_ABDOMEN();
    ServedFolder f("srv-nav-abdomen");
    TestServer& ts = f.withAbdomen().serve();
    net::Client c(ts.clientOptions("navigate-abdomen"));
    const std::string id = c.listSeries().at(0).id;
    c.openVolume(id);
    const Volume ct = loadVolume(abdomenDicomDir());
    const Volume labels = loadLabelMap(abdomenLabels(), ct);
    const std::vector<SegmentStats> stats = segmentStatistics(labels);
    for (const int label : {1, 5}) {  // the spleen, the liver
        SCOPED_TRACE("label " + std::to_string(label));
        const auto target = std::find_if(stats.begin(), stats.end(), [&](const SegmentStats& s) { return s.label == label; });
        ASSERT_NE(target, stats.end());
        NavigationOptions o;
        o.width = 160;
        o.height = 128;
        expectSameNavigation(c.navigate(id, label, 160, 128), navigateToSegment(labels, *target, o, &ct));
    }
}

TEST(ServerNavigate, EveryBadNavigateIsAClearErrorAndTheServerServesOn) {
    ServedFolder f("srv-nav-bad");
    TestServer& ts = f.withLabelledBall("ball", kBallDims, 0).withBalls(1, {16, 16, 16}).serve();
    net::Client c(ts.clientOptions("navigate-bad"));
    std::string labelled, plain;
    for (const auto& s : c.listSeries()) (s.dims[0] == kBallDims[0] ? labelled : plain) = s.id;
    ASSERT_FALSE(labelled.empty());
    ASSERT_FALSE(plain.empty());

    expectServerError([&] { c.navigate(labelled, 3, 64, 64); }, "ERROR_NOT_OPEN", "has not opened");
    c.openVolume(labelled);
    c.openVolume(plain);
    expectServerError([&] { c.navigate(labelled, 9, 64, 64); }, "ERROR_INVALID_ARGUMENT",
                      "label 9 is not in the series' label map (it holds 3, 7)");
    expectServerError([&] { c.navigate(labelled, 0, 64, 64); }, "ERROR_INVALID_ARGUMENT", "background");
    expectServerError([&] { c.navigate(plain, 3, 64, 64); }, "ERROR_INVALID_ARGUMENT", "has no label map");
    expectServerError([&] { c.navigate(labelled, 3, 0, 64); }, "ERROR_INVALID_ARGUMENT", "image size 0x64");
    expectServerError([&] { c.navigate(labelled, 3, 64, 5000); }, "ERROR_INVALID_ARGUMENT", "image size 64x5000");
    expectServerError([&] { c.navigate("no-such-series", 3, 64, 64); }, "ERROR_NOT_OPEN", "has not opened");
    // A request before any Hello on a raw connection: no session.
    {
        net::Client raw(ts.clientOptions("raw"));
        v1::Request req;
        req.set_request_id(5);
        req.mutable_navigate()->set_series_id(labelled);
        req.mutable_navigate()->set_label(3);
        req.mutable_navigate()->set_width(8);
        req.mutable_navigate()->set_height(8);
        const std::string body = req.SerializeAsString();
        const auto header = wire::headerBytes();
        const auto reply = raw.exchangeRaw({header, std::vector<std::uint8_t>(body.begin(), body.end())}, 20000);
        ASSERT_EQ(reply.size(), 2u);
        v1::Reply r;
        ASSERT_TRUE(r.ParseFromArray(reply[1].data(), int(reply[1].size())));
        EXPECT_EQ(r.error().code(), v1::ERROR_NO_SESSION);
    }
    // Still serving, this session and another.
    c.ping();
    EXPECT_EQ(c.navigate(labelled, 7, 32, 32).label, 7);
    net::Client other(ts.clientOptions("navigate-other"));
    other.openVolume(labelled);
    EXPECT_EQ(other.navigate(labelled, 3, 32, 32).label, 3);
    const auto st = c.stats();
    EXPECT_GE(st["errors"].get<std::uint64_t>(), 8u);
}

TEST(ServerNavigate, NavigatesAgainAfterItsSeriesWasEvicted) {
    ServedFolder f("srv-nav-evict");
    f.withLabelledBall("ball", kBallDims, 0).withBalls(1, {64, 64, 64});
    // Room for one series only: opening the big ball evicts the labelled one.
    f.cfg.devices[0].budgetBytes = std::uint64_t(4) << 20;
    TestServer& ts = f.serve();
    net::Client c(ts.clientOptions("navigate-evict"));
    std::string labelled, big;
    for (const auto& s : c.listSeries()) (s.dims[0] == kBallDims[0] ? labelled : big) = s.id;
    c.openVolume(labelled);
    const net::NavigationResult first = c.navigate(labelled, 3, 48, 48);
    c.openVolume(big);
    EXPECT_TRUE(ts.log.contains("evicting " + labelled)) << ts.log.dump();
    const net::NavigationResult again = c.navigate(labelled, 3, 48, 48);  // reloaded first
    for (int i = 0; i < 16; ++i) EXPECT_EQ(again.projection.m[i / 4][i % 4], first.projection.m[i / 4][i % 4]);
}

/// The one log file of `dir` that holds a Navigate.
fs::path logWithNavigate(const fs::path& dir) {
    for (const auto& e : fs::directory_iterator(dir))
        for (const auto& r : net::readCommandLog(e.path()).records) {
            v1::Request q;
            if (r.kind == net::LogRecordKind::Request && q.ParseFromArray(r.payload.data(), int(r.payload.size())) &&
                q.has_navigate())
                return e.path();
        }
    return {};
}

TEST(ServerNavigate, TheCommandLogRecordsNavigateAndItsReplayPlaysItWithoutAnError) {
    TempDir tmp("srv-nav-log");
    const fs::path data = tmp.path / "data";
    fs::create_directories(data / "ball");
    writeBallVolume(data / "ball" / "ball.nrrd", kBallDims, 0);
    writeBallLabels(data / "ball" / "ball_labels.nrrd", kBallDims);
    server::ServerConfig cfg;
    cfg.dataDir = data;
    cfg.devices = {server::DeviceSpec{}};
    cfg.commandLogDir = tmp.path / "logs";
    {
        TestServer a(cfg);
        net::Client c(a.clientOptions("recorder"));
        const auto meta = c.openVolume(c.listSeries().at(0).id);
        const net::NavigationResult n = c.navigate(meta.series.id, 3, 48, 40);
        net::RenderRequest q;
        q.seriesId = meta.series.id;
        q.projection = n.projection;
        q.width = 48;
        q.height = 40;
        q.clipPlanes = n.clipPlanes;
        c.render(q);
        c.close("");
        a.server->stop();
    }
    const fs::path log = logWithNavigate(tmp.path / "logs");
    ASSERT_FALSE(log.empty()) << "no log holds the Navigate";
    const net::RecordedSession session = net::loadRecordedSession(log);
    EXPECT_EQ(session.skipped, 0u);
    ASSERT_EQ(std::count_if(session.requests.begin(), session.requests.end(),
                            [](const net::RecordedRequest& r) { return r.navigate; }),
              1);
    EXPECT_EQ(std::count_if(session.requests.begin(), session.requests.end(),
                            [](const net::RecordedRequest& r) { return r.render; }),
              1);

    cfg.commandLogDir = tmp.path / "logs-b";
    TestServer b(cfg);
    net::ReplayOptions o;
    o.connection = b.clientOptions("replay");
    o.clients = 1;
    const net::ReplayRun run = net::replaySessions({session}, o);
    EXPECT_EQ(run.errors, 0u) << run.firstError;
    EXPECT_EQ(run.timeouts, 0u);
    EXPECT_EQ(run.requests, session.requests.size());
    EXPECT_EQ(run.renders.size(), 1u) << "a Navigate is no render sample";
    b.server->stop();
    EXPECT_FALSE(logWithNavigate(tmp.path / "logs-b").empty()) << "the replay sent the Navigate";

    // Retargeted like a Render: the series id is replaced.
    v1::Request nav;
    nav.mutable_navigate()->set_series_id("recorded");
    nav.mutable_navigate()->set_label(3);
    const std::string body = nav.SerializeAsString();
    const auto out = net::retargetRequest(std::vector<std::uint8_t>(body.begin(), body.end()),
                                          {{"recorded", net::SeriesTarget{"target", {0, 0, 0}}}}, {});
    v1::Request back;
    ASSERT_TRUE(back.ParseFromArray(out.data(), int(out.size())));
    EXPECT_EQ(back.navigate().series_id(), "target");
    EXPECT_EQ(back.navigate().label(), 3u);
}

TEST(ServerNavigate, TheClientSendsNoNavigateToAServerWithoutIt) {
    OldServer old(2);
    net::ClientOptions o;
    o.address = old.endpoint;
    o.timeoutMs = 20000;
    net::Client c(o);
    EXPECT_EQ(c.serverMinor(), 2);
    try {
        c.navigate("s", 5, 64, 64);
        ADD_FAILURE() << "a 1.2 server got a Navigate";
    } catch (const std::invalid_argument& e) {
        EXPECT_NE(std::string(e.what()).find("which has no Navigate (1.3)"), std::string::npos) << e.what();
    }
    EXPECT_EQ(old.requests.load(), 0) << "nothing but the Hello reached the old server";
}

}  // namespace
}  // namespace vx::test
