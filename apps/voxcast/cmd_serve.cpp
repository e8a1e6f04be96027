// voxcast serve --listen tcp://127.0.0.1:PORT --data DIR: the render server (DESIGN.md §5).
#include <csignal>
#include <cstdio>
#include <iostream>

#include <pthread.h>
#include <sys/resource.h>

#include "commands.h"
#include "vx/net/curve.h"
#include "vx/net/protocol.h"
#include "vx/server/server.h"

namespace vx::cli {

namespace {
struct ServeArgs {
    std::vector<std::string> listen;
    std::string data, devices, curveSecret, curveAllow, logCommands;
    int maxImageSide = net::kDefaultMaxImageSide;
    double cacheBudgetMb = 0;
    double sessionTimeout = net::kDefaultSessionTimeoutS;
    int encoders = 2;
    int jpegStripThreads = 4;
    std::string gpuSkip = "breadth-first";
    int raySegments = 0;
    bool gpuMappedImages = true;
    bool gpuHalfTables = true;
    int gpuMaxBatch = 8;
    int gpuConcurrentSeries = 4;
    int gpuTfsPerLaunch = 4;
    bool insecure = false;
};
}  // namespace

Command addServeCommand(CLI::App& app) {
    auto* cmd = app.add_subcommand(
        "serve",
        "Serve the series under --data to Voxcast clients over ZeroMQ (protocol: docs/SERVER.md). "
        "Prints each bound endpoint on stdout, logs one line per session event on stderr, and stops "
        "cleanly on SIGINT or SIGTERM.");
    auto a = std::make_shared<ServeArgs>();
    cmd->add_option("--listen", a->listen,
                    "Endpoint to listen on, repeatable: tcp://HOST:PORT (PORT 0 picks a free one) or "
                    "ipc://PATH")
        ->required();
    cmd->add_option("--data", a->data, "The data root: DICOM series folders and NRRD/NIfTI files, scanned at start")
        ->required();
    cmd->add_option("--devices", a->devices,
                    "Devices to render on, comma-separated: cpu, cuda:N; one named twice gets two device threads "
                    "that share it [default: the CPU and every GPU]");
    cmd->add_option("--max-image-side", a->maxImageSide, "Largest image side a client may ask for, pixels")
        ->capture_default_str();
    cmd->add_option("--cache-budget-mb", a->cacheBudgetMb,
                    "Volume-cache budget per device, MiB [default: half the RAM for the CPU, 80% of free "
                    "memory for a GPU, split among its entries where --devices names it more than once]");
    cmd->add_option("--session-timeout", a->sessionTimeout, "Seconds after which a silent client's session is freed")
        ->capture_default_str();
    cmd->add_option("--encoders", a->encoders, "Encoder threads (JPEG/PNG/zstd)")->capture_default_str();
    cmd->add_option("--jpeg-strip-threads", a->jpegStripThreads,
                    "Threads each encoder gives the strips of one JPEG frame, for clients that ask for "
                    "strips (Render.jpeg_strips)")
        ->capture_default_str();
    cmd->add_option("--gpu-skip", a->gpuSkip, "CUDA devices' empty-space skipping: fused, breadth-first (TR §4.2) or runs "
                    "(the TR's passes, the finest keeping the gaps between visible bricks)")
        ->capture_default_str();
    cmd->add_option("--ray-segments", a->raySegments,
                    "CUDA devices with --gpu-skip breadth-first or runs: pieces per ray, 1, 2, 4, 8, or 0 (4 for a lone "
                    "512² frame, fewer for more rays a launch)")
        ->capture_default_str();
    cmd->add_flag("--gpu-mapped-images,!--no-gpu-mapped-images", a->gpuMappedImages,
                  "CUDA devices: the kernels write each frame straight into pinned host memory, instead of a "
                  "read-back after the launch [default: on]");
    cmd->add_flag("--gpu-half-tables,!--no-gpu-half-tables", a->gpuHalfTables,
                  "CUDA devices, hardware sampler: the TF tables as half-float textures, faster to fetch than "
                  "float ones, within 0.003 of their image [default: on]");
    cmd->add_option("--gpu-max-batch", a->gpuMaxBatch,
                    "CUDA devices: the most queued frames of one series and configuration per launch, 1 … 64")
        ->capture_default_str();
    cmd->add_option("--gpu-concurrent-series", a->gpuConcurrentSeries,
                    "CUDA devices: the most series whose launches run side by side, each on its own stream, "
                    "1 … 16 (1: one launch at a time)")
        ->capture_default_str();
    cmd->add_option("--gpu-tfs-per-launch", a->gpuTfsPerLaunch,
                    "CUDA devices: the most transfer functions among the frames of one launch, 1 … 4")
        ->capture_default_str();
    cmd->add_option("--curve-secret", a->curveSecret,
                    "CurveZMQ: the server's secret-key file (voxcast keygen); clients need its .pub");
    cmd->add_option("--curve-allow", a->curveAllow,
                    "CurveZMQ: file of client public keys allowed to connect, one per line");
    cmd->add_option("--log-commands", a->logCommands,
                    "Append every request of every connection, with its arrival time, to a file per "
                    "connection in this folder (created if needed), for voxcast replay (docs/REPLAY.md)");
    cmd->add_flag("--insecure", a->insecure,
                  "Allow plain TCP on a non-loopback address (otherwise CurveZMQ is required there)");
    return {cmd, [a]() {
        server::ServerConfig cfg;
        cfg.listen = a->listen;
        cfg.dataDir = a->data;
        if (!a->devices.empty()) cfg.devices = server::parseDeviceList(a->devices);
        cfg.maxImageSide = a->maxImageSide;
        if (a->cacheBudgetMb < 0) throw std::invalid_argument("--cache-budget-mb must not be negative");
        cfg.cacheBudgetBytes = std::uint64_t(a->cacheBudgetMb * 1024.0 * 1024.0);
        cfg.sessionTimeoutS = a->sessionTimeout;
        cfg.encoderThreads = a->encoders;
        cfg.jpegStripThreads = a->jpegStripThreads;
        cfg.gpuSkip = server::parseGpuSkip(a->gpuSkip);
        cfg.gpuRaySegments = a->raySegments;
        cfg.gpuMappedImages = a->gpuMappedImages;
        cfg.gpuHalfTables = a->gpuHalfTables;
        cfg.gpuMaxBatch = a->gpuMaxBatch;
        cfg.gpuConcurrentSeries = a->gpuConcurrentSeries;
        cfg.gpuTfsPerLaunch = a->gpuTfsPerLaunch;
        cfg.allowInsecureRemote = a->insecure;
        cfg.commandLogDir = a->logCommands;
        if (!a->curveSecret.empty()) {
            cfg.curveSecretKey = net::readSecretKeyFile(a->curveSecret);
            if (a->curveAllow.empty())
                throw std::invalid_argument("--curve-secret needs --curve-allow FILE (the client keys to accept)");
            cfg.curveAllowedClients = net::readPublicKeys(a->curveAllow);
        } else if (!a->curveAllow.empty()) {
            throw std::invalid_argument("--curve-allow needs --curve-secret");
        }
        // Block the stop signals in every thread; this one waits for them.
        sigset_t stopSignals;
        sigemptyset(&stopSignals);
        sigaddset(&stopSignals, SIGINT);
        sigaddset(&stopSignals, SIGTERM);
        pthread_sigmask(SIG_BLOCK, &stopSignals, nullptr);
        // Every client is a connection (and with --log-commands a file too): lift the soft limit on
        // open files (often 1024) to the hard one.
        rlimit files{};
        if (::getrlimit(RLIMIT_NOFILE, &files) == 0 && files.rlim_cur < files.rlim_max) {
            files.rlim_cur = files.rlim_max;
            ::setrlimit(RLIMIT_NOFILE, &files);
        }
        server::Server srv(cfg);
        for (const auto& e : srv.endpoints()) std::cout << e << "\n";
        std::cout.flush();
        int sig = 0;
        sigwait(&stopSignals, &sig);
        std::fprintf(stderr, "voxcast serve: %s received, stopping\n", sig == SIGINT ? "SIGINT" : "SIGTERM");
        srv.stop();
        std::fprintf(stderr, "voxcast serve: stopped\n");
        return 0;
    }};
}

}  // namespace vx::cli
