// The real viewer window under Xvfb (each test process has its own X server: with-xvfb.sh).
// Script tests run the voxcast-viewer executable, in local mode on the real torso CT or against an
// in-process server; QTest tests build the MainWindow in this process and drive it with mouse,
// wheel and widget events, or with a script run in process (the segment panel on the abdomen CT).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <thread>

#include <QApplication>
#include <QComboBox>
#include <QElapsedTimer>
#include <QHeaderView>
#include <QProcess>
#include <QProgressBar>
#include <QSlider>
#include <QSurfaceFormat>
#include <QTest>
#include <QTreeWidget>
#include <QVTKOpenGLNativeWidget.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "server/server_test_util.h"
#include "vx/codec/png.h"
#include "vx/net/curve.h"
#include "widgets/main_window.h"
#include "widgets/render_view.h"
#include "widgets/script_runner.h"
#include "widgets/segment_panel.h"
#include "widgets/tf_editor.h"

namespace vx::viewer {
namespace {

using namespace std::chrono_literals;
namespace fs = std::filesystem;

fs::path outputDir(const std::string& test) {
    const fs::path d = fs::path(VX_TEST_OUTPUT_DIR) / test;
    fs::remove_all(d);
    fs::create_directories(d);
    return d;
}

struct ViewerRun {
    int exitCode = -1;
    std::string stdErr;
    nlohmann::json stats;
};

/// Runs voxcast-viewer with `args` plus --script and --stats-out; waits up to `timeoutS`.
ViewerRun runViewer(const fs::path& dir, const std::string& script, QStringList args, int timeoutS = 400) {
    const fs::path scriptFile = dir / "script.vxs";
    std::ofstream(scriptFile) << script;
    const fs::path statsFile = dir / "stats.json";
    args << "--script" << QString::fromStdString(scriptFile.string()) << "--stats-out"
         << QString::fromStdString(statsFile.string());
    QProcess p;
    p.setWorkingDirectory(QString::fromStdString(dir.string()));
    p.start(VX_VIEWER_BINARY, args);
    ViewerRun r;
    if (!p.waitForStarted(10000)) return r;
    if (!p.waitForFinished(timeoutS * 1000)) {
        p.kill();
        p.waitForFinished(5000);
    }
    r.exitCode = p.exitStatus() == QProcess::NormalExit ? p.exitCode() : -1;
    r.stdErr = p.readAllStandardError().toStdString();
    std::ifstream in(statsFile);
    if (in) in >> r.stats;
    return r;
}

/// The 3D view's pixels of a window screenshot, as linear grey values in [0, 1].
struct Grey {
    int width = 0, height = 0;
    std::vector<double> v;
    double at(int x, int y) const { return v[std::size_t(y) * std::size_t(width) + std::size_t(x)]; }
};

Grey viewPixels(const fs::path& png, const nlohmann::json& view) {
    const Image8 img = readPng(png);
    Grey g;
    const int x0 = view["x"], y0 = view["y"];
    g.width = view["width"];
    g.height = view["height"];
    EXPECT_LE(x0 + g.width, img.width);
    EXPECT_LE(y0 + g.height, img.height);
    for (int y = 0; y < g.height; ++y)
        for (int x = 0; x < g.width; ++x) {
            const std::uint8_t* p = &img.pixels[(std::size_t(y0 + y) * std::size_t(img.width) + std::size_t(x0 + x)) * std::size_t(img.channels)];
            g.v.push_back((p[0] + p[1] + p[2]) / (3 * 255.0));
        }
    return g;
}

/// Mean grey over the columns [fx0, fx1) (fractions of the width), leaving out a margin of rows.
double meanOver(const Grey& g, double fx0, double fx1) {
    double sum = 0;
    int n = 0;
    for (int y = g.height / 10; y < g.height * 9 / 10; ++y)
        for (int x = int(fx0 * g.width); x < int(fx1 * g.width); ++x) {
            sum += g.at(x, y);
            ++n;
        }
    return n ? sum / n : 0;
}

/// Share of pixels brighter than a faint background over the columns [fx0, fx1) (the overlays'
/// thin lines are few).
double litShare(const Grey& g, double fx0 = 0, double fx1 = 1) {
    int lit = 0, n = 0;
    for (int y = 0; y < g.height; ++y)
        for (int x = int(fx0 * g.width); x < int(fx1 * g.width); ++x) {
            lit += g.at(x, y) > 0.08;
            ++n;
        }
    return n ? double(lit) / n : 0;
}

/// Of the pixels lit in `before` over the columns [fx0, fx1), the share still lit in `after`. The
/// rows of the orientation marker (the bottom-left 18 % of the view) are left out; the outline's
/// lines, lit in both, count as kept.
double stillLit(const Grey& before, const Grey& after, double fx0, double fx1) {
    int lit = 0, kept = 0;
    for (int y = 0; y < before.height * 8 / 10; ++y)
        for (int x = int(fx0 * before.width); x < int(fx1 * before.width); ++x)
            if (before.at(x, y) > 0.08) {
                ++lit;
                kept += after.at(x, y) > 0.08;
            }
    return lit ? double(kept) / lit : 1.0;
}

double meanAbsDiff(const Grey& a, const Grey& b) {
    if (a.v.size() != b.v.size()) return 1.0;
    double s = 0;
    for (std::size_t i = 0; i < a.v.size(); ++i) s += std::abs(a.v[i] - b.v[i]);
    return s / double(a.v.size());
}

TEST(ViewerScript, LocalModeOnTheTorsoRotatesClipsWheelsAndSwitchesPresetAndMode) {
    VX_REQUIRE_SHARED_DATA();
    if (!fs::is_directory(test::torsoDicomDir()))
        GTEST_SKIP() << "the torso CT is not unpacked at " << test::torsoDicomDir() << " (the unpack_test_data fixture)";
    const fs::path out = outputDir("torso");
    test::TempDir data("viewer-torso");
    fs::create_directory_symlink(test::torsoDicomDir(), data.path / "torso");
    // Small window, unit step, no shading: each still costs about a second on the CPU device here.
    const std::string script =
        "open *\n"
        "set shade off\n"
        "set step 1\n"
        "view 0 0\n"
        "screenshot front.png\n"
        "rotate 90 0\n"
        "screenshot side.png\n"
        "rotate -90 0\n"
        "clip sagittal 0.5   # keeps the patient's left: the right half of the image from the front\n"
        "screenshot clipped.png\n"
        "view 30 20\n"
        "screenshot oblique-clipped.png\n"
        "wheel 0.5 0.5 6     # the plane under the centre moves 6 notches along +x (toward the left)\n"
        "screenshot wheeled.png\n"
        "clip off\n"
        "view 0 0\n"
        "preset ct-bone\n"
        "screenshot bone.png\n"
        "mode mip\n"
        "screenshot mip.png\n"
        "quit\n";
    const ViewerRun r = runViewer(out, script,
                                  {"--local", QString::fromStdString(data.path.string()), "--geometry", "720x460"});
    ASSERT_EQ(r.exitCode, 0) << r.stdErr;
    ASSERT_TRUE(r.stats.contains("view")) << r.stdErr;
    const auto& view = r.stats["view"];
    EXPECT_GE(int(r.stats["stillsShown"]), 7);
    const Grey front = viewPixels(out / "front.png", view);
    const Grey side = viewPixels(out / "side.png", view);
    const Grey clipped = viewPixels(out / "clipped.png", view);
    const Grey oblique = viewPixels(out / "oblique-clipped.png", view);
    const Grey wheeled = viewPixels(out / "wheeled.png", view);
    const Grey bone = viewPixels(out / "bone.png", view);
    const Grey mip = viewPixels(out / "mip.png", view);

    EXPECT_GT(litShare(front), 0.15) << "the torso fills a good part of the view";
    EXPECT_GT(meanAbsDiff(front, side), 0.02) << "rotating changed the image";
    // From the front the patient's right is the image's left: that half is gone (but for the
    // overlays' lines), the other stays.
    EXPECT_GT(litShare(front, 0.05, 0.45), 0.1);
    EXPECT_GT(litShare(front, 0.55, 0.95), 0.1);
    EXPECT_LT(stillLit(front, clipped, 0.05, 0.45), 0.2) << "the clipped half is gone";
    EXPECT_GT(stillLit(front, clipped, 0.55, 0.95), 0.85) << "the kept half stays";
    EXPECT_GT(meanOver(clipped, 0.55, 0.95), 0.7 * meanOver(front, 0.55, 0.95));
    // The wheel moved the plane toward the left: less of the torso is left.
    EXPECT_GT(meanAbsDiff(oblique, wheeled), 0.005);
    EXPECT_LT(litShare(wheeled), litShare(oblique) - 0.01);
    EXPECT_GT(meanAbsDiff(front, bone), 0.01) << "the bone preset looks different";
    EXPECT_GT(meanAbsDiff(bone, mip), 0.01) << "MIP looks different";
    EXPECT_GT(litShare(mip), 0.05) << "the bone preset's MIP shows the skeleton";
}

TEST(ViewerScript, ABadLineIsReportedWithItsNumberAndFails) {
    const fs::path out = outputDir("bad-line");
    const ViewerRun r = runViewer(out, "# fine\nopen *\nrotate left 5\nquit\n",
                                  {"--local", QString::fromStdString(out.string())}, 60);
    EXPECT_EQ(r.exitCode, 2);
    EXPECT_NE(r.stdErr.find("line 3: 'left' is not a number"), std::string::npos) << r.stdErr;
}

struct SlowBallServer {
    test::TempDir dir{"viewer-gui"};
    std::unique_ptr<test::TestServer> server;
    explicit SlowBallServer(int renderDelayMs) {
        test::writeBallVolume(dir.path / "ball.nrrd", {48, 40, 36}, 0);
        server::ServerConfig cfg;
        cfg.dataDir = dir.path;
        cfg.devices = server::parseDeviceList("cpu");
        cfg.testRenderDelayMs = renderDelayMs;
        server = std::make_unique<test::TestServer>(cfg);
    }
};

TEST(ViewerScript, TheWindowStaysResponsiveWhileASlowServerDelaysFrames) {
    SlowBallServer srv(1500);  // every frame waits 1.5 s on the server
    const fs::path out = outputDir("slow-server");
    const ViewerRun r = runViewer(out,
                                  "open *\nscreenshot first.png\nrotate 20 0\nwait 100\nrotate 20 10\n"
                                  "screenshot second.png\nquit\n",
                                  {"--server", QString::fromStdString(srv.server->endpoint), "--geometry", "640x420"});
    ASSERT_EQ(r.exitCode, 0) << r.stdErr;
    EXPECT_GE(double(r.stats["waitingMs"]), 2500.0) << "frames were awaited for seconds";
    // The UI's 10 ms probe timer never waited long while frames were outstanding: a blocking
    // client would stall it ≥ 1500 ms; a VTK redraw under llvmpipe takes some tens of ms, more on a
    // loaded CI machine.
    EXPECT_LT(double(r.stats["maxUiStallMs"]), 500.0);
    const Grey first = viewPixels(out / "first.png", r.stats["view"]);
    const Grey second = viewPixels(out / "second.png", r.stats["view"]);
    EXPECT_GT(litShare(first), 0.02);
    EXPECT_GT(meanAbsDiff(first, second), 0.001);
}

TEST(ViewerScript, AScreenshotWithoutItsStillFrameFailsAfterTheTimeout) {
    SlowBallServer srv(6000);
    const fs::path out = outputDir("timeout");
    const ViewerRun r = runViewer(out, "open *\nscreenshot never.png\nquit\n",
                                  {"--server", QString::fromStdString(srv.server->endpoint), "--timeout", "2"}, 120);
    EXPECT_EQ(r.exitCode, 3) << r.stdErr;
    EXPECT_NE(r.stdErr.find("line 2:"), std::string::npos) << r.stdErr;
    EXPECT_FALSE(fs::exists(out / "never.png"));
}

TEST(ViewerScript, ConnectsWithCurveZmqKeysAndIsRefusedWithoutAnAllowedOne) {
    if (!net::curveAvailable()) GTEST_SKIP() << "this libzmq has no CurveZMQ";
    const fs::path out = outputDir("curve");
    const net::CurveKeyPair serverKeys = net::generateCurveKeyPair(), alice = net::generateCurveKeyPair();
    net::writeKeyFiles(out / "server", serverKeys);
    net::writeKeyFiles(out / "alice", alice);
    test::TempDir data("viewer-curve");
    test::writeBallVolume(data.path / "ball.nrrd", {32, 32, 32}, 0);
    server::ServerConfig cfg;
    cfg.dataDir = data.path;
    cfg.devices = server::parseDeviceList("cpu");
    cfg.curveSecretKey = serverKeys.secretKey;
    cfg.curveAllowedClients = {alice.publicKey};
    test::TestServer srv(cfg);
    const QString endpoint = QString::fromStdString(srv.endpoint);
    const QString serverPub = QString::fromStdString((out / "server.pub").string());
    const ViewerRun ok = runViewer(out, "open *\nscreenshot ok.png\nquit\n",
                                   {"--server", endpoint, "--server-key", serverPub, "--client-key",
                                    QString::fromStdString((out / "alice.key").string()), "--geometry", "480x360"});
    EXPECT_EQ(ok.exitCode, 0) << ok.stdErr;
    EXPECT_TRUE(fs::exists(out / "ok.png"));
    // An ephemeral key is not on the allow-list: the server never answers, the client says why.
    const ViewerRun refused = runViewer(out, "open *\nquit\n", {"--server", endpoint, "--server-key", serverPub}, 120);
    EXPECT_EQ(refused.exitCode, 3) << refused.stdErr;
    EXPECT_NE(refused.stdErr.find("refused"), std::string::npos) << refused.stdErr;
}

TEST(ViewerScript, AnUnknownSegmentIsAnErrorWithItsLineNumber) {
    test::ServedFolder folder("viewer-unknown-segment");
    folder.withLabelledBall("labelled", {40, 36, 32}, 0).withBalls(1);
    const test::TestServer& srv = folder.serve();
    const fs::path out = outputDir("unknown-segment");
    const QStringList server{"--server", QString::fromStdString(srv.endpoint), "--geometry",
                             "480x360"};
    std::string labelled;
    for (const auto& s : net::Client(srv.clientOptions()).listSeries())
        if (s.dims[0] == 40) labelled = s.id;
    ASSERT_FALSE(labelled.empty());
    const ViewerRun bad = runViewer(
        out, "open " + labelled + "\nsegment hide 3\nsegment hide 99\nquit\n", server, 120);
    EXPECT_EQ(bad.exitCode, 3) << bad.stdErr;
    EXPECT_NE(bad.stdErr.find("line 3: this series has no segment 99 (its labels: 3, 7; 0 is the "
                              "background)"),
              std::string::npos)
        << bad.stdErr;
    // A series without a label map has no segments at all.
    std::string plain;
    for (const auto& s : net::Client(srv.clientOptions()).listSeries())
        if (s.id != labelled) plain = s.id;
    const ViewerRun none = runViewer(out, "open " + plain + "\nnavigate 3\nquit\n", server, 120);
    EXPECT_EQ(none.exitCode, 3) << none.stdErr;
    EXPECT_NE(none.stdErr.find("line 2: this series has no label map"), std::string::npos)
        << none.stdErr;
}

// ---- QTest: the window in this process -------------------------------------------------------

template <class Pred>
bool waitUntil(Pred done, int timeoutMs = 120000) {
    QElapsedTimer t;
    t.start();
    while (!done()) {
        if (t.elapsed() > timeoutMs) return false;
        QTest::qWait(10);
    }
    return true;
}

struct OpenWindow {
    SlowBallServer srv{0};
    MainWindow window;
    OpenWindow() {
        window.resize(700, 460);
        window.show();
        EXPECT_TRUE(QTest::qWaitForWindowExposed(&window));
        net::ClientOptions o = srv.server->clientOptions("qtest");
        window.connectTo(o);
        EXPECT_TRUE(waitUntil([&] { return !window.catalog().empty(); }));
        EXPECT_TRUE(window.openSeries("*"));
        EXPECT_TRUE(waitUntil([&] { return window.isSettled(); }));
        window.setShading(false);
    }
};

void sendMouse(QWidget* w, QEvent::Type type, QPoint pos, Qt::MouseButton button, Qt::MouseButtons held) {
    QMouseEvent e(type, pos, w->mapToGlobal(pos), button, held, Qt::NoModifier);
    QApplication::sendEvent(w, &e);
}

/// The window's pixels inside `widget`, for viewPixels and the like.
nlohmann::json regionOf(const QWidget* widget, const QWidget& window) {
    const QPoint at = widget->mapTo(&window, QPoint(0, 0));
    return {{"x", at.x()}, {"y", at.y()}, {"width", widget->width()}, {"height", widget->height()}};
}

/// Runs `script` against `window` in this process; the exit code of ScriptRunner::finished.
int runScript(MainWindow& window, const std::string& script, int timeoutMs = 400000) {
    ScriptRunner runner(window, parseScript(script), "segments.vxs", timeoutMs);
    int code = -1;
    QObject::connect(&runner, &ScriptRunner::finished, [&](int c) { code = c; });
    runner.start();
    waitUntil([&] { return code >= 0; }, timeoutMs);
    return code;
}

TEST(ViewerSegments, TheAbdomensPanelFollowsAScriptThatHidesTheLiverAndNavigates) {
    VX_REQUIRE_ABDOMEN();
    test::ServedFolder folder("viewer-abdomen");
    folder.withAbdomen();
    const test::TestServer& srv = folder.serve();
    const fs::path out = outputDir("segments");
    MainWindow w;
    w.resize(1000, 600);
    w.show();
    ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
    w.connectTo(srv.clientOptions("qtest"));
    ASSERT_TRUE(waitUntil([&] { return !w.catalog().empty(); }));
    const auto shot = [&](const char* name) { return (out / name).string(); };
    // Unshaded at a unit step: a still of the 512 × 512 × 20 CT takes a few seconds on this CPU.
    const std::string script = "open *\nset shade off\nset step 1\nview 20 60\nscreenshot " +
                               shot("all.png") + "\nsegment hide 5   # the liver\nscreenshot " +
                               shot("no-liver.png") + "\nnavigate 1   # the spleen\nscreenshot " +
                               shot("spleen.png") + "\nsegment colour on\nscreenshot " +
                               shot("coloured.png") + "\n";
    ASSERT_EQ(runScript(w, script), 0);

    // The panel lists the background and the 31 organs; the liver's box is unchecked.
    SegmentPanel* panel = w.segmentPanel();
    ASSERT_TRUE(panel->isVisible()) << "a series with a label map shows its segments";
    EXPECT_EQ(panel->list()->topLevelItemCount(), 32);
    ASSERT_NE(panel->rowOf(5), nullptr);
    EXPECT_EQ(panel->rowOf(5)->text(SegmentPanel::kName), "liver");
    EXPECT_EQ(panel->rowOf(5)->checkState(SegmentPanel::kName), Qt::Unchecked);
    EXPECT_EQ(panel->rowOf(6)->checkState(SegmentPanel::kName), Qt::Checked);
    EXPECT_EQ(panel->rowOf(0)->checkState(SegmentPanel::kName), Qt::Checked);
    EXPECT_TRUE(panel->rowOf(1)->font(SegmentPanel::kName).bold()) << "the spleen is in focus";
    EXPECT_EQ(hiddenLabels(w.state().segments), (std::vector<std::uint32_t>{5}));

    // Hiding the liver changed the frame; navigating framed the spleen behind one clip plane.
    const nlohmann::json view = regionOf(w.view(), w);
    const Grey all = viewPixels(out / "all.png", view);
    const Grey noLiver = viewPixels(out / "no-liver.png", view);
    const Grey spleen = viewPixels(out / "spleen.png", view);
    EXPECT_GT(litShare(all), 0.1) << "the abdomen fills a good part of the view";
    int changed = 0, lit = 0;
    for (std::size_t i = 0; i < all.v.size(); ++i) {
        changed += std::abs(all.v[i] - noLiver.v[i]) > 0.02;
        lit += all.v[i] > 0.08;
    }
    EXPECT_GT(changed, lit / 10) << "the liver's pixels changed (of " << lit << " lit)";
    EXPECT_GT(meanAbsDiff(noLiver, spleen), 0.01) << "navigation changed the view";
    EXPECT_EQ(w.state().clipPlanes.size(), 1u);
    EXPECT_EQ(w.state().segments.focus, 1);
    EXPECT_TRUE(w.state().segments.colourBySegment);
    EXPECT_GT(meanAbsDiff(spleen, viewPixels(out / "coloured.png", view)), 0.01)
        << "each segment in its colour";

    // The panel is drawn beside the view: not one flat colour in the screenshot.
    const Grey panelPixels = viewPixels(out / "no-liver.png", regionOf(panel, w));
    const auto [lo, hi] = std::minmax_element(panelPixels.v.begin(), panelPixels.v.end());
    EXPECT_GT(*hi - *lo, 0.3) << "the panel's rows are drawn";
    EXPECT_LE(int(view["x"]), int(regionOf(panel, w)["x"]) + panel->width() - 1 + 20)
        << "the panel lies left of the view";
}

TEST(ViewerSegments, ThePanelsCheckBoxSliderAndDoubleClickDriveTheFrames) {
    test::ServedFolder folder("viewer-panel");
    folder.withLabelledBall("labelled", {40, 36, 32}, 0);
    const test::TestServer& srv = folder.serve();
    MainWindow w;
    w.resize(800, 480);
    w.show();
    ASSERT_TRUE(QTest::qWaitForWindowExposed(&w));
    w.connectTo(srv.clientOptions("qtest"));
    ASSERT_TRUE(waitUntil([&] { return !w.catalog().empty(); }));
    ASSERT_TRUE(w.openSeries("*"));
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    SegmentPanel* panel = w.segmentPanel();
    ASSERT_EQ(panel->list()->topLevelItemCount(), 3) << "background, left (3), right (7)";
    EXPECT_EQ(panel->rowOf(7)->text(SegmentPanel::kName), "right");

    // Unchecking a row hides its label: an interactive frame at once, then the still.
    const int stills = w.stats().stillsShown, interactive = w.stats().interactiveShown;
    panel->rowOf(3)->setCheckState(SegmentPanel::kName, Qt::Unchecked);
    EXPECT_EQ(hiddenLabels(w.state().segments), (std::vector<std::uint32_t>{3}));
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    EXPECT_GT(w.stats().interactiveShown, interactive);
    EXPECT_EQ(w.stats().stillsShown, stills + 1);

    // The opacity slider becomes the label's TF.
    auto* slider =
        static_cast<QSlider*>(panel->list()->itemWidget(panel->rowOf(7), SegmentPanel::kOpacity));
    ASSERT_NE(slider, nullptr);
    slider->setValue(40);
    EXPECT_DOUBLE_EQ(segmentLook(w.state().segments, 7).opacity, 0.4);
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));

    // A double-click navigates; the script's `segment all` shows every label again.
    QTreeWidget* list = panel->list();
    // On the ID column: a click on the name column's check box would toggle it too.
    const QHeaderView* header = list->header();
    const QPoint id(header->sectionViewportPosition(SegmentPanel::kLabel) +
                        header->sectionSize(SegmentPanel::kLabel) / 2,
                    list->visualItemRect(panel->rowOf(7)).center().y());
    QTest::mouseClick(list->viewport(), Qt::LeftButton, Qt::NoModifier, id);
    QTest::mouseDClick(list->viewport(), Qt::LeftButton, Qt::NoModifier, id);
    // Asked of the server (protocol 1.3): not settled until its answer is applied and drawn.
    EXPECT_FALSE(w.isSettled());
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    EXPECT_EQ(w.state().segments.focus, 7);
    EXPECT_EQ(w.view()->clipPlanes().size(), 1u);
    ASSERT_EQ(runScript(w, "segment all\n"), 0);
    EXPECT_TRUE(hiddenLabels(w.state().segments).empty());
    EXPECT_EQ(panel->rowOf(3)->checkState(SegmentPanel::kName), Qt::Checked);
    EXPECT_EQ(w.state().segments.focus, -1);
    EXPECT_THROW(w.setSegmentVisible(12, false), std::invalid_argument);
}

TEST(ViewerWindow, TheSeriesBrowserShowsTheLoadProgressThenHidesIt) {
    OpenWindow ow;
    const QProgressBar* bar = ow.window.openProgressBar();
    ASSERT_NE(bar, nullptr);
    EXPECT_FALSE(bar->isVisible()) << "hidden once the series is open";
    // The server's last report (fraction 1) left the bar determinate and full, not a busy bar.
    EXPECT_GT(bar->maximum(), 0);
    EXPECT_EQ(bar->value(), bar->maximum());
    EXPECT_TRUE(ow.window.tfEditor()->hasHistogram());
}

TEST(ViewerWindow, DraggingRotatesWithInteractiveFramesThenOneStill) {
    OpenWindow ow;
    MainWindow& w = ow.window;
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    const CameraParams before = w.view()->camera();
    const int stillsBefore = w.stats().stillsShown;
    RenderView* v = w.view();
    const QPoint c(v->width() / 2, v->height() / 2);
    sendMouse(v, QEvent::MouseButtonPress, c, Qt::LeftButton, Qt::LeftButton);
    for (int i = 1; i <= 12; ++i) {
        sendMouse(v, QEvent::MouseMove, c + QPoint(6 * i, 2 * i), Qt::NoButton, Qt::LeftButton);
        QTest::qWait(40);  // a drag at 25 events/s; the still waits for the release
    }
    QTest::qWait(500);  // holding still with the button down: not a stop, no still yet
    EXPECT_EQ(w.stats().stillsShown, stillsBefore);
    const int interactiveDuringDrag = w.stats().interactiveShown;
    sendMouse(v, QEvent::MouseButtonRelease, c + QPoint(72, 24), Qt::LeftButton, Qt::NoButton);
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    EXPECT_GT(length(w.view()->camera().position - before.position), 1.0) << "the camera turned";
    EXPECT_GT(interactiveDuringDrag, 0) << "interactive frames followed the drag";
    EXPECT_EQ(w.stats().stillsShown, stillsBefore + 1) << "one still when the user stopped";
    EXPECT_EQ(w.state().camera.position.x, w.view()->camera().position.x) << "the still shows the final camera";
}

TEST(ViewerWindow, TheWheelOverAClipPlaneMovesItAlongItsNormal) {
    OpenWindow ow;
    MainWindow& w = ow.window;
    w.setNamedView(NamedView{30, 20, 1});
    w.addQuickPlane(QuickPlane::Axial, 0.5);
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    ASSERT_EQ(w.view()->clipPlanes().size(), 1u);
    const ClipPlane before = w.view()->clipPlanes()[0];
    const CameraParams cameraBefore = w.view()->camera();
    RenderView* v = w.view();
    const QPointF centre(v->width() / 2.0, v->height() / 2.0);
    for (int i = 0; i < 3; ++i) {
        QWheelEvent e(centre, v->mapToGlobal(centre.toPoint()), QPoint(), QPoint(0, 120), Qt::NoButton,
                      Qt::NoModifier, Qt::NoScrollPhase, false);
        QApplication::sendEvent(v, &e);
    }
    const ClipPlane after = w.view()->clipPlanes()[0];
    const double moved = dot(after.origin - before.origin, before.normal);
    EXPECT_GT(moved, 1.0) << "three notches forward move the plane along +normal (superior)";
    EXPECT_LT(length((after.origin - before.origin) - before.normal * moved), 1e-9) << "along the normal only";
    EXPECT_LT(length(w.view()->camera().position - cameraBefore.position), 1e-9) << "the wheel did not zoom";
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    EXPECT_EQ(w.state().clipPlanes[0], after) << "the still was rendered with the moved plane";

    // Off the volume (a corner of the view) the wheel zooms instead.
    const QPointF corner(4, 4);
    QWheelEvent e(corner, v->mapToGlobal(corner.toPoint()), QPoint(), QPoint(0, 120), Qt::NoButton, Qt::NoModifier,
                  Qt::NoScrollPhase, false);
    QApplication::sendEvent(v, &e);
    EXPECT_EQ(w.view()->clipPlanes()[0], after);
    EXPECT_GT(length(w.view()->camera().position - cameraBefore.position), 1e-6);
}

TEST(ViewerWindow, DraggingAClipPlaneWidgetMovesThePlaneWithFramesThatFollow) {
    OpenWindow ow;
    MainWindow& w = ow.window;
    w.setNamedView(NamedView{30, 20, 1});
    w.addQuickPlane(QuickPlane::Axial, 0.5);
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    const ClipPlane before = w.view()->clipPlanes()[0];
    const int stillsBefore = w.stats().stillsShown, interactiveBefore = w.stats().interactiveShown;
    RenderView* v = w.view();
    // Grab the plane a little below its centre handle and push it.
    const QPoint grab(v->width() / 2, v->height() / 2 + 25);
    sendMouse(v, QEvent::MouseButtonPress, grab, Qt::LeftButton, Qt::LeftButton);
    for (int i = 1; i <= 8; ++i) {
        sendMouse(v, QEvent::MouseMove, grab + QPoint(0, -6 * i), Qt::NoButton, Qt::LeftButton);
        QTest::qWait(30);
    }
    sendMouse(v, QEvent::MouseButtonRelease, grab + QPoint(0, -48), Qt::LeftButton, Qt::NoButton);
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    const ClipPlane after = w.view()->clipPlanes()[0];
    EXPECT_FALSE(after == before) << "the drag moved the plane";
    EXPECT_EQ(w.state().clipPlanes[0], after) << "the still was rendered with the dragged plane";
    EXPECT_GT(w.stats().interactiveShown, interactiveBefore);
    EXPECT_EQ(w.stats().stillsShown, stillsBefore + 1);
}

TEST(ViewerWindow, DraggingATfKeypointSendsFramesThatFollow) {
    OpenWindow ow;
    MainWindow& w = ow.window;
    w.applyPreset("ct-bone");
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    TfEditor* tf = w.tfEditor();
    EXPECT_TRUE(tf->hasHistogram()) << "the histogram came with the VolumeInfo";
    const std::uint64_t versionBefore = w.state().tfVersion;
    const auto pointsBefore = w.state().tf.points();
    // Find a keypoint on screen: the editor draws them where toScreen puts them; grab the third.
    const TfPoint target = pointsBefore[2];
    const QRectF plot(8, 6, tf->width() - 16, tf->height() - 24);
    const double lo = w.state().volume.valueMin, hi = w.state().volume.valueMax;
    const QPoint at(int(std::lround(plot.left() + (target.x - lo) / (hi - lo) * plot.width())),
                    int(std::lround(plot.bottom() - target.a * plot.height())));
    QTest::mousePress(tf, Qt::LeftButton, Qt::NoModifier, at);
    ASSERT_EQ(tf->selectedPoint(), 2) << "the keypoint was picked";
    for (int i = 1; i <= 5; ++i) {
        QMouseEvent move(QEvent::MouseMove, at - QPoint(0, 12 * i), tf->mapToGlobal(at - QPoint(0, 12 * i)), Qt::NoButton,
                         Qt::LeftButton, Qt::NoModifier);
        QApplication::sendEvent(tf, &move);
        QTest::qWait(30);
    }
    QTest::mouseRelease(tf, Qt::LeftButton, Qt::NoModifier, at - QPoint(0, 60));
    EXPECT_GT(w.state().tfVersion, versionBefore + 4) << "each drag step is an edit";
    EXPECT_GT(w.state().tf.points()[2].a, target.a + 0.1) << "the point's opacity went up";
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    EXPECT_GT(w.stats().interactiveShown, 0);

    // Mode and preset through the panel's own widgets.
    QComboBox* modeCombo = nullptr;
    for (QComboBox* c : w.findChildren<QComboBox*>())
        if (c->findText("Maximum intensity (MIP)") >= 0) modeCombo = c;
    ASSERT_NE(modeCombo, nullptr);
    w.setMode(net::Mode::Maximum);
    EXPECT_EQ(modeCombo->currentData().toInt(), int(net::Mode::Maximum));
    ASSERT_TRUE(waitUntil([&] { return w.isSettled(); }));
    EXPECT_EQ(w.state().mode, net::Mode::Maximum);
    EXPECT_THROW(w.applyPreset("no-such-preset"), std::invalid_argument);
}

}  // namespace
}  // namespace vx::viewer

int main(int argc, char** argv) {
    QSurfaceFormat::setDefaultFormat(QVTKOpenGLNativeWidget::defaultFormat());
    QApplication app(argc, argv);
    ::testing::InitGoogleTest(&argc, argv);
    return RUN_ALL_TESTS();
}
