// voxcast-viewer: the desktop viewer (DESIGN.md §1, §7).
//   voxcast-viewer --server tcp://HOST:PORT [--server-key Z85 [--client-key FILE]]
//   voxcast-viewer --local [DATA_DIR]      starts `voxcast serve` on loopback itself
//   … [--open SERIES] [--script FILE] [--geometry WxH] [--stats-out FILE] [--timeout S]
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <fstream>
#include <sstream>

#include <csignal>
#include <sys/socket.h>
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <QApplication>
#include <QDir>
#include <QSocketNotifier>
#include <QSurfaceFormat>
#include <QTimer>
#include <QVTKOpenGLNativeWidget.h>
#include <nlohmann/json.hpp>

#include "logic/local_server.h"
#include "vx/net/curve.h"
#include "widgets/main_window.h"
#include "widgets/render_view.h"
#include "widgets/script_runner.h"

namespace {

/// SIGINT and SIGTERM end the event loop (self-pipe: a handler may only write), so the local
/// server is stopped and the statistics written as on a normal quit.
int gSignalPipe[2] = {-1, -1};
void onStopSignal(int) {
    const char c = 1;
    [[maybe_unused]] const auto n = ::write(gSignalPipe[0], &c, 1);
}

void writeStats(const std::string& path, const vx::viewer::MainWindow& w) {
    const auto& s = w.stats();
    const auto& f = w.frameStats();
    nlohmann::json j = {{"framesShown", s.framesShown},       {"stillsShown", s.stillsShown},
                        {"interactiveShown", s.interactiveShown}, {"staleDropped", s.staleDropped},
                        {"maxUiStallMs", s.maxUiStallMs},      {"waitingMs", s.waitingMs},
                        {"lastStillLatencyMs", s.lastStillLatencyMs}, {"framesMeasured", f.count()},
                        {"shareUnder67ms", f.shareUnder(vx::viewer::kGoldMs)},
                        {"shareUnder100ms", f.shareUnder(vx::viewer::kSilverMs)}};
    // Where the 3D view lies in the window's screenshots, for checks of its pixels.
    const QWidget* view = w.view();
    const QPoint at = view->mapTo(&w, QPoint(0, 0));
    j["view"] = {{"x", at.x()}, {"y", at.y()}, {"width", view->width()}, {"height", view->height()}};
    j["window"] = {{"width", w.width()}, {"height", w.height()}};
    std::ofstream(path) << j.dump(2) << "\n";
}

}  // namespace

int main(int argc, char** argv) {
    // --help needs no display; everything else does (Debian's VTK renders through X11/GLX only).
    bool wantsHelp = false;
    for (int i = 1; i < argc; ++i) wantsHelp = wantsHelp || std::string(argv[i]) == "--help" || std::string(argv[i]) == "-h";
    if (!wantsHelp && !std::getenv("DISPLAY") && !std::getenv("WAYLAND_DISPLAY") && !std::getenv("QT_QPA_PLATFORM")) {
        std::fprintf(stderr, "voxcast-viewer: no display ($DISPLAY is not set); run it on a desktop, or under "
                             "scripts/with-xvfb.sh for scripts\n");
        return 2;
    }
    // QVTKOpenGLNativeWidget needs its surface format before the QApplication exists.
    QSurfaceFormat::setDefaultFormat(QVTKOpenGLNativeWidget::defaultFormat());
    std::optional<QApplication> qapp;
    if (!wantsHelp) qapp.emplace(argc, argv);  // takes Qt's own options (-platform, …) out of argv
    QApplication::setApplicationName("voxcast-viewer");

    CLI::App cli{"voxcast-viewer: the Voxcast desktop viewer. Connects to a render server (--server) or "
                 "starts one on this machine (--local)."};
    std::string server, serverKey, clientKey, scriptPath, geometry, statsOut;
    std::string localDir;
    int timeoutS = 120;
    auto* serverOpt = cli.add_option("--server", server, "The render server, tcp://HOST:PORT or ipc://PATH");
    cli.add_option("--server-key", serverKey, "The server's CurveZMQ public key (Z85, 40 characters, or a .pub file)");
    cli.add_option("--client-key", clientKey, "This client's CurveZMQ key file (voxcast keygen); default: an ephemeral key");
    auto* localOpt = cli.add_option("--local", localDir,
                                    "Start `voxcast serve` on loopback on this data folder (default: the current folder)")
                         ->expected(0, 1);
    serverOpt->excludes(localOpt);
    std::string openId;
    cli.add_option("--open", openId, "Open this series once the catalog is in (its id or SeriesInstanceUID; * : the first)");
    cli.add_option("--script", scriptPath, "Run the commands of FILE (see viewer/state/script.h), then exit");
    cli.add_option("--geometry", geometry, "The window's size, WxH pixels");
    cli.add_option("--stats-out", statsOut, "Write the session's frame statistics as JSON to FILE at exit");
    cli.add_option("--timeout", timeoutS, "Seconds a request (and a script's screenshot) may wait")->capture_default_str();
    try {
        cli.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return cli.exit(e);
    }
    if (!qapp) return 0;  // --help without its exception (a CLI11 quirk): nothing more to do
    QApplication& app = *qapp;
    const bool local = localOpt->count() > 0;
    if (!local && server.empty()) {
        std::fprintf(stderr, "voxcast-viewer: give --server tcp://HOST:PORT or --local [DATA_DIR]\n");
        return 2;
    }

    // The script is checked in full before anything starts: a bad line fails at once.
    std::vector<vx::viewer::ScriptCommand> script;
    if (!scriptPath.empty()) {
        std::ifstream in(scriptPath);
        if (!in) {
            std::fprintf(stderr, "voxcast-viewer: cannot read the script %s\n", scriptPath.c_str());
            return 2;
        }
        std::stringstream text;
        text << in.rdbuf();
        try {
            script = vx::viewer::parseScript(text.str());
        } catch (const vx::viewer::ScriptError& e) {
            std::fprintf(stderr, "voxcast-viewer: %s: %s\n", scriptPath.c_str(), e.what());
            return 2;
        }
    }

    vx::net::ClientOptions options;
    options.clientName = "voxcast-viewer";
    options.timeoutMs = timeoutS * 1000;
    options.jpegStrips = 4;  // interactive frames decoded on 4 threads (docs/BENCHMARKS.md)
    if (!serverKey.empty()) {
        options.serverPublicKey = vx::net::publicKeyArgument(serverKey);
        if (!clientKey.empty()) options.clientSecretKey = vx::net::readSecretKeyFile(clientKey);
    }

    vx::viewer::MainWindow window;
    int w = 1200, h = 760;
    if (!geometry.empty() && std::sscanf(geometry.c_str(), "%dx%d", &w, &h) != 2) {
        std::fprintf(stderr, "voxcast-viewer: --geometry takes WxH, not %s\n", geometry.c_str());
        return 2;
    }
    window.resize(w, h);
    window.show();

    int exitCode = 0;
    std::unique_ptr<vx::viewer::ScriptRunner> runner;
    if (!scriptPath.empty()) {
        runner = std::make_unique<vx::viewer::ScriptRunner>(window, std::move(script), QString::fromStdString(scriptPath),
                                                            options.timeoutMs);
        QObject::connect(runner.get(), &vx::viewer::ScriptRunner::finished, &app, [&](int code) {
            exitCode = code;
            app.quit();
        });
        QObject::connect(&window, &vx::viewer::MainWindow::catalogReady, runner.get(), &vx::viewer::ScriptRunner::start);
        // Failing to connect or to start the local server ends a script too.
        QObject::connect(&window, &vx::viewer::MainWindow::errorOccurred, &app, [&](const QString& what) {
            if (window.catalog().empty() && window.state().volume.seriesId.empty()) {
                std::fprintf(stderr, "voxcast-viewer: %s\n", qPrintable(what));
                exitCode = 3;
                app.quit();
            }
        });
    }

    if (!openId.empty()) {
        QObject::connect(&window, &vx::viewer::MainWindow::catalogReady, &window, [&window, openId] {
            if (window.state().volume.seriesId.empty() && !window.openSeries(openId))
                std::fprintf(stderr, "voxcast-viewer: no series '%s' in the catalog\n", openId.c_str());
        });
    }

    std::unique_ptr<vx::viewer::LocalServer> localServer;
    if (local) {
        const QString dir = QDir(QString::fromStdString(localDir.empty() ? "." : localDir)).absolutePath();
        localServer = std::make_unique<vx::viewer::LocalServer>(dir);
        window.setConnectionNote("Starting a local server on " + dir + "…");
        QObject::connect(localServer.get(), &vx::viewer::LocalServer::ready, &window, [&](const QString& endpoint) {
            options.address = endpoint.toStdString();
            window.connectTo(options);
        });
        QObject::connect(localServer.get(), &vx::viewer::LocalServer::failed, &app, [&](const QString& what) {
            std::fprintf(stderr, "voxcast-viewer: local server: %s\n", qPrintable(what));
            window.setConnectionNote("Local server failed: " + what);
            if (runner) {
                exitCode = 3;
                app.quit();
            }
        });
        localServer->start();
    } else {
        options.address = server;
        try {
            window.connectTo(options);
        } catch (const std::exception& e) {
            std::fprintf(stderr, "voxcast-viewer: %s\n", e.what());
            return 2;
        }
    }

    std::unique_ptr<QSocketNotifier> stopNotifier;
    if (::socketpair(AF_UNIX, SOCK_STREAM, 0, gSignalPipe) == 0) {
        stopNotifier = std::make_unique<QSocketNotifier>(gSignalPipe[1], QSocketNotifier::Read);
        QObject::connect(stopNotifier.get(), &QSocketNotifier::activated, &app, [&] {
            std::fprintf(stderr, "voxcast-viewer: stop signal received, closing\n");
            app.quit();
        });
        std::signal(SIGINT, onStopSignal);
        std::signal(SIGTERM, onStopSignal);
    }

    const int loopCode = app.exec();
    if (!statsOut.empty()) writeStats(statsOut, window);
    if (localServer) localServer->stop();
    return exitCode != 0 ? exitCode : loopCode;
}
