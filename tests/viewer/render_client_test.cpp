// RenderClient against a real server in process on loopback (no display): the catalog, opening
// (with its load progress and the server's histogram), frames identical to the client library's own, stale orders replaced, stills kept, and the calling
// (UI) thread never blocked by a slow server; segment TFs stored before the frames that name them.
#include <algorithm>
#include <chrono>
#include <thread>
#include <tuple>

#include <QCoreApplication>
#include <QElapsedTimer>
#include <QTimer>
#include <gtest/gtest.h>

#include "logic/histogram.h"
#include "logic/render_client.h"
#include "server/server_test_util.h"
#include "state/view_state.h"

namespace vx::viewer {
namespace {

using namespace std::chrono_literals;

/// Runs the Qt event loop until `done()` or the timeout; true when done.
template <class Pred>
bool waitFor(Pred done, int timeoutMs = 120000) {
    QElapsedTimer t;
    t.start();
    while (!done()) {
        if (t.elapsed() > timeoutMs) return false;
        QCoreApplication::processEvents(QEventLoop::AllEvents, 5);
        std::this_thread::sleep_for(1ms);
    }
    return true;
}

/// What a RenderClient said, collected on the calling thread.
struct Recorder {
    std::vector<net::SeriesSummary> catalog;
    std::optional<net::VolumeMeta> meta;
    std::vector<std::shared_ptr<const Frame>> frames;
    std::vector<QString> errors;
    bool listed = false;
    explicit Recorder(RenderClient& c) {
        QObject::connect(&c, &RenderClient::catalogReady, [this](std::vector<net::SeriesSummary> s) {
            catalog = std::move(s);
            listed = true;
        });
        QObject::connect(&c, &RenderClient::volumeOpened, [this](net::VolumeMeta m) { meta = m; });
        QObject::connect(&c, &RenderClient::frameReady, [this](std::shared_ptr<const Frame> f) { frames.push_back(f); });
        QObject::connect(&c, &RenderClient::failed, [this](QString e) { errors.push_back(e); });
    }
};

struct BallServer {
    test::TempDir dir{"viewer-client"};
    std::unique_ptr<test::TestServer> server;
    explicit BallServer(int renderDelayMs = 0) {
        test::writeBallVolume(dir.path / "ball.nrrd", {40, 36, 32}, 0);
        server::ServerConfig cfg;
        cfg.dataDir = dir.path;
        cfg.devices = server::parseDeviceList("cpu");
        cfg.testRenderDelayMs = renderDelayMs;
        server = std::make_unique<test::TestServer>(cfg);
    }
};

/// Connects, lists and opens the only series; returns its state for frames of w × h.
ViewState openBall(RenderClient& client, Recorder& rec, int w, int h) {
    client.connectAndList();
    EXPECT_TRUE(waitFor([&] { return rec.listed || !rec.errors.empty(); }));
    EXPECT_EQ(rec.catalog.size(), 1u);
    if (rec.catalog.empty()) return {};
    client.openSeries(rec.catalog[0].id);
    EXPECT_TRUE(waitFor([&] { return rec.meta.has_value() || !rec.errors.empty(); }));
    ViewState s;
    if (!rec.meta) return s;
    s.volume = VolumeGeometry::fromMeta(*rec.meta);
    s.camera = namedViewCamera(NamedView{30, 20, 1}, s.volume, w, h);
    s.tf = TransferFunction({{-1000, 0, 0, 0, 0}, {0, 0, 0, 0, 0}, {1000, 0.6, 0.6, 0.4, 0.2}}, 1.0, "ball");
    s.tfVersion = 1;
    return s;
}

FrameOrder orderOf(const ViewState& s, std::uint64_t seq, bool interactive, int w, int h) {
    FrameOrder o;
    o.sequence = seq;
    o.request = toRenderRequest(s, {w, h, interactive, interactive ? 1.0f : 0.5f}, 0);
    o.tf = std::make_shared<const TransferFunction>(s.tf);
    o.tfVersion = s.tfVersion;
    return o;
}

TEST(RenderClient, ListsOpensAndRendersWhatTheClientLibraryRenders) {
    BallServer srv;
    RenderClient client(srv.server->clientOptions("viewer-test"));
    Recorder rec(client);
    const ViewState s = openBall(client, rec, 64, 48);
    ASSERT_TRUE(rec.meta) << (rec.errors.empty() ? "" : rec.errors[0].toStdString());
    EXPECT_EQ(rec.meta->series.dims, (std::array<int, 3>{40, 36, 32}));
    EXPECT_EQ(s.volume.valueMax, 1000);

    client.requestFrame(orderOf(s, 1, false, 64, 48));
    ASSERT_TRUE(waitFor([&] { return !rec.frames.empty() || !rec.errors.empty(); }));
    ASSERT_TRUE(rec.errors.empty()) << rec.errors[0].toStdString();
    const Frame& f = *rec.frames[0];
    EXPECT_EQ(f.sequence, 1u);
    EXPECT_FALSE(f.interactive);
    EXPECT_EQ(f.width, 64);
    EXPECT_EQ(f.height, 48);
    ASSERT_EQ(f.rgba8.size(), 64u * 48u * 4u);
    EXPECT_GT(f.latencyMs, 0);
    const auto lit = std::count_if(f.rgba8.begin(), f.rgba8.end(), [](std::uint8_t v) { return v > 10; });
    EXPECT_GT(lit, 64 * 48 / 10) << "the ball is visible";

    // The same request straight through the client library gives the same lossless pixels.
    net::Client direct(srv.server->clientOptions("direct"));
    direct.openVolume(s.volume.seriesId);
    direct.setTransferFunction(1, s.tf);
    net::RenderRequest q = orderOf(s, 1, false, 64, 48).request;
    q.tfId = 1;
    EXPECT_EQ(direct.render(q).rgba8, f.rgba8);
    EXPECT_EQ(client.framesOutstanding(), 0);
}

TEST(RenderClient, TfEditsAreStoredBeforeTheFrameThatNeedsThem) {
    BallServer srv;
    RenderClient client(srv.server->clientOptions());
    Recorder rec(client);
    ViewState s = openBall(client, rec, 32, 32);
    ASSERT_TRUE(rec.meta);
    client.requestFrame(orderOf(s, 1, false, 32, 32));
    s.tf = TransferFunction({{-1000, 0, 0, 0, 0}, {1000, 0, 0, 0, 0}});  // transparent
    ++s.tfVersion;
    ASSERT_TRUE(waitFor([&] { return rec.frames.size() == 1; }));
    client.requestFrame(orderOf(s, 2, false, 32, 32));
    ASSERT_TRUE(waitFor([&] { return rec.frames.size() == 2 || !rec.errors.empty(); }));
    const auto& before = rec.frames[0]->rgba8;
    const auto& after = rec.frames[1]->rgba8;
    EXPECT_GT(*std::max_element(before.begin(), before.end()), 0);
    EXPECT_TRUE(std::all_of(after.begin(), after.end(), [](std::uint8_t v) { return v == 0; }))
        << "the transparent TF was used";
}

TEST(RenderClient, NewerInteractiveOrdersReplaceUnsentOnes) {
    BallServer srv(200);  // each render waits 200 ms: orders pile up behind the one in flight
    RenderClient client(srv.server->clientOptions());
    Recorder rec(client);
    ViewState s = openBall(client, rec, 48, 48);
    ASSERT_TRUE(rec.meta);
    const int n = 20;
    for (int i = 1; i <= n; ++i) {
        s.camera = rotateCamera(s.camera, 3, 0);
        client.requestFrame(orderOf(s, std::uint64_t(i), true, 48, 48));
        std::this_thread::sleep_for(20ms);
    }
    ASSERT_TRUE(waitFor([&] { return client.framesOutstanding() == 0; }));
    ASSERT_TRUE(rec.errors.empty()) << rec.errors[0].toStdString();
    ASSERT_FALSE(rec.frames.empty());
    EXPECT_LT(rec.frames.size(), std::size_t(n) / 2) << "stale orders were replaced, not all rendered";
    EXPECT_EQ(rec.frames.back()->sequence, std::uint64_t(n)) << "the latest camera is always rendered";
    for (std::size_t i = 1; i < rec.frames.size(); ++i)
        EXPECT_GT(rec.frames[i]->sequence, rec.frames[i - 1]->sequence) << "frames arrive in order";
    for (const auto& f : rec.frames) {
        EXPECT_TRUE(f->interactive);
        EXPECT_EQ(f->width, 48);
    }
}

TEST(RenderClient, AStillIsNeverReplacedByALaterInteractiveOrder) {
    BallServer srv(300);
    RenderClient client(srv.server->clientOptions());
    Recorder rec(client);
    ViewState s = openBall(client, rec, 40, 40);
    ASSERT_TRUE(rec.meta);
    client.requestFrame(orderOf(s, 1, true, 40, 40));   // sent at once
    std::this_thread::sleep_for(50ms);
    client.requestFrame(orderOf(s, 2, false, 40, 40));  // waits behind it
    client.requestFrame(orderOf(s, 3, true, 40, 40));   // older than the still by then: dropped
    ASSERT_TRUE(waitFor([&] { return client.framesOutstanding() == 0; }));
    // Order 1 was sent unless the worker thread was slower than 50 ms to take it (a loaded
    // machine); then the still replaced it. Either way the still is answered and 3 is not.
    std::vector<std::uint64_t> seqs;
    for (const auto& f : rec.frames) seqs.push_back(f->sequence);
    EXPECT_TRUE(seqs == (std::vector<std::uint64_t>{1, 2}) || seqs == (std::vector<std::uint64_t>{2}));
    ASSERT_FALSE(rec.frames.empty());
    EXPECT_EQ(rec.frames.back()->sequence, 2u);
    EXPECT_FALSE(rec.frames.back()->interactive);
}

TEST(RenderClient, TheCallingThreadKeepsRunningWhileTheServerIsSlow) {
    BallServer srv(1500);  // every frame takes at least 1.5 s on the server
    RenderClient client(srv.server->clientOptions());
    Recorder rec(client);
    ViewState s = openBall(client, rec, 64, 64);
    ASSERT_TRUE(rec.meta);

    // A 10 ms timer on this (the UI) thread: its ticks must keep coming while frames are awaited.
    QElapsedTimer sinceTick;
    double maxGapMs = 0;
    int ticks = 0;
    QTimer timer;
    timer.setInterval(10);
    QObject::connect(&timer, &QTimer::timeout, [&] {
        maxGapMs = std::max(maxGapMs, double(sinceTick.nsecsElapsed()) / 1e6);
        sinceTick.restart();
        ++ticks;
    });
    sinceTick.start();
    timer.start();
    QElapsedTimer wall;
    wall.start();
    for (int i = 1; i <= 3; ++i) {
        s.camera = rotateCamera(s.camera, 10, 0);
        QElapsedTimer call;
        call.start();
        client.requestFrame(orderOf(s, std::uint64_t(i), i < 3, 64, 64));
        EXPECT_LT(call.elapsed(), 20) << "requestFrame returns at once";
    }
    ASSERT_TRUE(waitFor([&] { return client.framesOutstanding() == 0; }, 60000));
    const double waitedMs = double(wall.elapsed());
    timer.stop();
    ASSERT_TRUE(rec.errors.empty()) << rec.errors[0].toStdString();
    EXPECT_GE(waitedMs, 1500.0) << "the server really was slow";
    // Blocking on the server would stall it ≥ 1500 ms; 300 ms leaves room for a loaded CI machine.
    EXPECT_LT(maxGapMs, 300.0) << "the event loop stalled while frames were awaited";
    EXPECT_GT(ticks, int(waitedMs / 10 / 3)) << "timers kept firing";
}

TEST(RenderClient, TheHistogramComesFromTheServerExactly) {
    BallServer srv;  // values −1000 outside a ball of radius √0.5 · 16 voxels, 1000 inside
    RenderClient client(srv.server->clientOptions());
    Recorder rec(client);
    openBall(client, rec, 32, 32);
    ASSERT_TRUE(rec.meta);
    const ValueHistogram h = histogramOf(*rec.meta);
    ASSERT_EQ(h.counts.size(), 256u) << "the VolumeInfo carries the server's histogram";
    ASSERT_EQ(h.edges.size(), h.counts.size() + 1);
    EXPECT_EQ(h.edges.front(), -1000);
    EXPECT_EQ(h.edges.back(), 1000);
    for (std::size_t k = 1; k < h.edges.size(); ++k) EXPECT_GT(h.edges[k], h.edges[k - 1]);
    // Exact voxel counts: the two values of the file, in the first and the last bin, nothing between.
    const Volume ball = loadVolume(srv.dir.path / "ball.nrrd");
    const auto& vox = ball.voxels<std::int16_t>();
    const double inside = double(std::count(vox.begin(), vox.end(), std::int16_t(1000)));
    EXPECT_EQ(h.counts.back(), inside);
    EXPECT_EQ(h.counts.front(), double(vox.size()) - inside);
    EXPECT_GT(inside, 0);
    for (std::size_t k = 1; k + 1 < h.counts.size(); ++k) EXPECT_EQ(h.counts[k], 0) << "bin " << k;
    // An older server sends none: no histogram rather than a wrong one.
    net::VolumeMeta old = *rec.meta;
    old.histogram.clear();
    EXPECT_TRUE(histogramOf(old).empty());
}

TEST(RenderClient, OpeningReportsTheLoadProgressBeforeTheVolume) {
    BallServer srv;
    RenderClient client(srv.server->clientOptions());
    Recorder rec(client);
    struct Report {
        double fraction;
        QString stage;
        bool afterOpened;
    };
    std::vector<Report> reports;
    QObject::connect(&client, &RenderClient::loadProgress, [&](double f, QString stage) {
        reports.push_back({f, stage, rec.meta.has_value()});
    });
    openBall(client, rec, 32, 32);
    ASSERT_TRUE(rec.meta) << (rec.errors.empty() ? "" : rec.errors[0].toStdString());
    ASSERT_GE(reports.size(), 2u) << "the first report and the last at least";
    for (std::size_t i = 0; i < reports.size(); ++i) {
        EXPECT_FALSE(reports[i].afterOpened) << "progress comes before volumeOpened()";
        EXPECT_GE(reports[i].fraction, 0.0);
        EXPECT_LE(reports[i].fraction, 1.0);
        EXPECT_FALSE(reports[i].stage.isEmpty());
        if (i > 0) {
            EXPECT_GE(reports[i].fraction, reports[i - 1].fraction);
        }
    }
    EXPECT_EQ(reports.back().fraction, 1.0);
    // Opened again, the series is resident: no load, no progress.
    const std::size_t before = reports.size();
    rec.meta.reset();
    client.openSeries(rec.catalog[0].id);
    ASSERT_TRUE(waitFor([&] { return rec.meta.has_value(); }));
    EXPECT_EQ(reports.size(), before);
}

TEST(RenderClient, SegmentTfsAreStoredBeforeTheFrameThatNamesThem) {
    test::ServedFolder folder("viewer-segments");
    folder.withLabelledBall("ball", {40, 36, 32}, 0);  // labels 3 (left half) and 7 (right half)
    const test::TestServer& srv = folder.serve();
    RenderClient client(srv.clientOptions("viewer-test"));
    Recorder rec(client);
    ViewState s = openBall(client, rec, 48, 40);
    ASSERT_TRUE(rec.meta);
    ASSERT_EQ(rec.meta->segments.size(), 2u);
    s.segments = segmentsOf(rec.meta->segments);
    auto order = [&](std::uint64_t sequence) {
        FrameOrder o = orderOf(s, sequence, false, 48, 40);
        o.segmentTfs = segmentTfPlan(s.segments, s.tf).tfs;
        return o;
    };
    client.requestFrame(order(1));
    ASSERT_TRUE(waitFor([&] { return rec.frames.size() == 1 || !rec.errors.empty(); }));
    setSegmentVisible(s.segments, 3, false);
    segmentLook(s.segments, 7).opacity = 0.5;
    client.requestFrame(order(2));
    ASSERT_TRUE(waitFor([&] { return rec.frames.size() == 2 || !rec.errors.empty(); }));
    ASSERT_TRUE(rec.errors.empty()) << rec.errors[0].toStdString();
    EXPECT_NE(rec.frames[0]->rgba8, rec.frames[1]->rgba8) << "hiding and fading changed the frame";

    // The same frame through the client library, its TFs stored by hand.
    net::Client direct(srv.clientOptions("direct"));
    direct.openVolume(s.volume.seriesId);
    direct.setTransferFunction(kFrameTfId, s.tf);
    direct.setTransferFunction(kFirstSegmentTfId, withOpacityScaled(s.tf, 0.5));
    net::RenderRequest q = order(2).request;
    q.tfId = kFrameTfId;
    EXPECT_EQ(q.hiddenLabels, (std::vector<std::uint32_t>{3}));
    ASSERT_EQ(q.segmentTfs.size(), 1u);
    EXPECT_EQ(direct.render(q).rgba8, rec.frames[1]->rgba8);

    // Another opacity re-stores that id before the next frame.
    segmentLook(s.segments, 7).opacity = 0.2;
    client.requestFrame(order(3));
    ASSERT_TRUE(waitFor([&] { return rec.frames.size() == 3 || !rec.errors.empty(); }));
    ASSERT_TRUE(rec.errors.empty()) << rec.errors[0].toStdString();
    direct.setTransferFunction(kFirstSegmentTfId, withOpacityScaled(s.tf, 0.2));
    EXPECT_EQ(direct.render(q).rgba8, rec.frames[2]->rgba8);
}

TEST(RenderClient, NavigatesOnTheServerWithTheRealLabelMapWhileAFrameIsInFlight) {
    test::ServedFolder folder("viewer-navigate");
    folder.withLabelledBall("ball", {40, 36, 32}, 0);  // labels 3 (left half) and 7 (right half)
    const test::TestServer& srv = folder.serve();
    RenderClient client(srv.clientOptions("viewer-test"));
    EXPECT_EQ(client.serverMinor(), -1) << "unknown before the Hello";
    Recorder rec(client);
    ViewState s = openBall(client, rec, 48, 40);
    ASSERT_TRUE(rec.meta);
    s.segments = segmentsOf(rec.meta->segments);
    EXPECT_TRUE(serverNavigates(client.serverMinor())) << "this server speaks 1." << client.serverMinor();

    std::vector<std::tuple<std::string, int, net::NavigationResult>> answers;
    QObject::connect(&client, &RenderClient::navigated,
                     [&](std::string id, int label, net::NavigationResult r) { answers.emplace_back(id, label, r); });
    client.requestFrame(orderOf(s, 1, false, 48, 40));  // in flight while the navigation goes out
    client.navigate(s.volume.seriesId, 7, 48, 40);
    ASSERT_TRUE(waitFor([&] { return (answers.size() == 1 && rec.frames.size() == 1) || !rec.errors.empty(); }));
    ASSERT_TRUE(rec.errors.empty()) << rec.errors[0].toStdString();
    EXPECT_EQ(std::get<0>(answers[0]), s.volume.seriesId);
    EXPECT_EQ(std::get<1>(answers[0]), 7);

    // What navigate.h computes on the real label map and CT (not on the boxes).
    const std::filesystem::path dir = folder.dir.path / "ball";
    const Volume ct = loadVolume(dir / "ball.nrrd");
    const Volume labels = loadLabelMap(dir / "ball_labels.nrrd", ct);
    const std::vector<SegmentStats> stats = segmentStatistics(labels);
    NavigationOptions o;
    o.width = 48;
    o.height = 40;
    const Navigation want = navigateToSegment(labels, stats.at(1), o, &ct);
    const net::NavigationResult& got = std::get<2>(answers[0]);
    for (int i = 0; i < 16; ++i) EXPECT_NEAR(got.projection.m[i / 4][i % 4], want.projection.m[i / 4][i % 4], 1e-9);
    ASSERT_EQ(got.clipPlanes.size(), want.clipPlanes.size());
    for (int k = 0; k < 4; ++k) EXPECT_NEAR(got.clipPlanes[0][k], want.clipPlanes[0][k], 1e-9);

    // Applied to the state as the local navigation would be: its camera, its plane, the focus.
    applyNavigation(s, navigationFromServer(got));
    EXPECT_LT(length(s.camera.position - want.camera.position), 1e-9);
    EXPECT_EQ(s.segments.focus, 7);
    ASSERT_EQ(s.clipPlanes.size(), 1u);
    const Vec4d pi = planeInVolumeSpace(s.clipPlanes[0], s.volume.indexToPatient);
    for (int k = 0; k < 4; ++k)
        EXPECT_NEAR(pi[k] / length(pi.xyz()), want.clipPlanes[0][k] / length(want.clipPlanes[0].xyz()), 1e-9);

    // A refused Navigate is a failure, not an answer.
    client.navigate(s.volume.seriesId, 9, 48, 40);
    ASSERT_TRUE(waitFor([&] { return !rec.errors.empty(); }));
    EXPECT_TRUE(rec.errors[0].contains("label 9 is not in the series' label map")) << rec.errors[0].toStdString();
    EXPECT_EQ(answers.size(), 1u);
}

TEST(RenderClient, ReportsAnUnknownSeries) {
    BallServer srv;
    RenderClient client(srv.server->clientOptions());
    Recorder rec(client);
    client.connectAndList();
    ASSERT_TRUE(waitFor([&] { return rec.listed; }));
    client.openSeries("nrrd:does-not-exist");
    ASSERT_TRUE(waitFor([&] { return !rec.errors.empty(); }));
    EXPECT_FALSE(rec.meta.has_value());
}

}  // namespace
}  // namespace vx::viewer

int main(int argc, char** argv) {
    QCoreApplication app(argc, argv);  // queued signals from the RenderClient thread need one
    ::testing::InitGoogleTest(&argc, argv);
    return RUN_ALL_TESTS();
}
