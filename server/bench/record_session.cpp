// vx_record_session: plays the TR's clinician workload (TR §6.3) as a scripted real client against a
// running `voxcast serve --log-commands DIR`, so that the server's command log of this connection
// becomes a recorded session for `voxcast replay` (data/sessions/, docs/REPLAY.md). The phases and
// their shares of the session are the TR's: load a series (20 s of 245), load several transfer
// functions (15), drag a TF keypoint (10), orbit at 15 fps (150), define and drag clip planes at
// 15 fps (40), passive viewing with occasional still frames (10); --duration scales them all.
// Interactive frames are JPEG, a still PNG follows every stop. Requests go out on schedule without
// waiting for the replies (a CPU server takes seconds a frame): only the requests and their times
// matter to the log, and the server supersedes interactive frames it has not started.
//
//   vx_record_session --server ADDR [--series ID] [--duration 60] [--size 512] [--fps 15]
//                     [--tf FILE]... [--seed 1] [--name NAME]
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <thread>

#include <CLI/CLI.hpp>

#include "vx/geometry/camera.h"
#include "vx/net/client.h"

namespace {

using Clock = std::chrono::steady_clock;

/// The TR's phases, seconds of its ≈245-second sequences.
constexpr double kTrLoad = 20, kTrTfs = 15, kTrTfDrag = 10, kTrOrbit = 150, kTrClip = 40, kTrPassive = 10;
constexpr double kTrTotal = kTrLoad + kTrTfs + kTrTfDrag + kTrOrbit + kTrClip + kTrPassive;

class Recorder {
public:
    Recorder(vx::net::Client& client, const vx::net::VolumeMeta& meta, int size, double fps, Clock::time_point start)
        : mClient(client), mMeta(meta), mSize(size), mFps(fps), mStart(start) {}

    double now() const { return std::chrono::duration<double>(Clock::now() - mStart).count(); }

    /// Drains render replies until `t` seconds after the start.
    void waitUntil(double t) {
        while (now() < t) {
            const int leftMs = int(std::ceil((t - now()) * 1000));
            if (mInFlight == 0) {
                std::this_thread::sleep_for(std::chrono::milliseconds(leftMs));
                continue;
            }
            try {
                const vx::net::RenderResult r = mClient.receiveRender(std::max(1, leftMs));
                --mInFlight;
                ++(r.superseded ? mSuperseded : mFrames);
            } catch (const vx::net::TimeoutError&) {
            } catch (const vx::net::ServerError& e) {
                --mInFlight;
                ++mErrors;
                std::fprintf(stderr, "vx_record_session: server error: %s\n", e.what());
            }
        }
    }

    void frame(const vx::NamedView& view, std::uint32_t tfId, bool still, const std::vector<vx::Vec4d>& planes = {}) {
        vx::net::RenderRequest q;
        q.seriesId = mMeta.series.id;
        q.projection = vx::projectionForNamedView(view, mMeta.series.dims, mMeta.indexToPatient, mSize, mSize);
        q.width = q.height = mSize;
        q.shade = true;
        q.preintegrate = true;
        q.tfId = tfId;
        q.clipPlanes = planes;
        q.interactive = !still;
        q.hardwareSampler = !still;  // as the viewer asks: interactive frames by the texture filter
        q.codec = still ? vx::net::Codec::Png : vx::net::Codec::Jpeg;
        mClient.sendRender(q);
        ++mInFlight;
        ++mSent;
    }

    double frameInterval() const { return 1.0 / mFps; }
    std::string summary() const {
        return std::to_string(mSent) + " renders sent, " + std::to_string(mFrames) + " frames and " +
               std::to_string(mSuperseded) + " superseded received, " + std::to_string(mErrors) + " errors";
    }

private:
    vx::net::Client& mClient;
    const vx::net::VolumeMeta& mMeta;
    int mSize;
    double mFps;
    Clock::time_point mStart;
    int mInFlight = 0, mSent = 0, mFrames = 0, mSuperseded = 0, mErrors = 0;
};

/// The preset with one keypoint moved by `dx` HU: its most opaque interior point (a drag of a point
/// of α 0 would change nothing), kept strictly between its neighbours.
vx::TransferFunction movedKeypoint(const vx::TransferFunction& tf, double fraction) {
    std::vector<vx::TfPoint> pts = tf.points();
    if (pts.size() < 3) {
        for (auto& p : pts) p.x += 50 * fraction;
        return vx::TransferFunction(pts, tf.unitDistance(), tf.name() + " (dragged)");
    }
    std::size_t k = 1;
    for (std::size_t i = 1; i + 1 < pts.size(); ++i)
        if (pts[i].a > pts[k].a) k = i;
    const double room = 0.45 * std::min(pts[k].x - pts[k - 1].x, pts[k + 1].x - pts[k].x);
    pts[k].x += room * fraction;
    return vx::TransferFunction(pts, tf.unitDistance(), tf.name() + " (dragged)");
}

void progress(const char* phase, double t) { std::fprintf(stderr, "vx_record_session: %6.1f s  %s\n", t, phase); }

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"Plays the TR's clinician workload against a voxcast serve --log-commands DIR, so that its "
                 "command log holds a recorded session (docs/REPLAY.md)."};
    std::string server, series, name = "vx_record_session";
    double duration = 60, fps = 15;
    int size = 512;
    unsigned seed = 1;
    std::vector<std::string> tfFiles;
    app.add_option("--server", server, "The server, tcp://HOST:PORT or ipc://PATH")->required();
    app.add_option("--series", series, "Series id [default: the catalog's largest]");
    app.add_option("--duration", duration, "Session length, s; the TR's phases keep their shares")->capture_default_str();
    app.add_option("--size", size, "Image side, pixels")->capture_default_str();
    app.add_option("--fps", fps, "Interactive frame rate while dragging")->capture_default_str();
    app.add_option("--tf", tfFiles, "Transfer-function files loaded in the TF phase, in order; the last is dragged")
        ->required()
        ->check(CLI::ExistingFile);
    app.add_option("--seed", seed, "Seed of the orbit's drags and pauses")->capture_default_str();
    app.add_option("--name", name, "Client name (the server's log)");
    CLI11_PARSE(app, argc, argv);
    try {
        if (!(duration >= 10)) throw std::invalid_argument("--duration must be at least 10 s");
        if (!(fps > 0 && fps <= 60)) throw std::invalid_argument("--fps must lie in (0, 60]");
        std::vector<vx::TransferFunction> tfs;
        for (const auto& f : tfFiles) tfs.push_back(vx::TransferFunction::load(f));
        const double f = duration / kTrTotal;
        const double tTfs = kTrLoad * f, tDrag = tTfs + kTrTfs * f, tOrbit = tDrag + kTrTfDrag * f,
                     tClip = tOrbit + kTrOrbit * f, tPassive = tClip + kTrClip * f, tEnd = tPassive + kTrPassive * f;
        std::mt19937 rng(seed);
        auto uniform = [&](double lo, double hi) { return std::uniform_real_distribution<double>(lo, hi)(rng); };

        vx::net::ClientOptions co;
        co.address = server;
        co.clientName = name;
        co.timeoutMs = 300000;  // a first open of a 512³ series on a busy CPU server takes a while
        vx::net::Client client(co);

        // Load a series (the session's clock starts with its Hello).
        const auto start = Clock::now();
        client.hello();
        const auto catalog = client.listSeries();
        if (catalog.empty()) throw std::runtime_error("the server's catalog is empty");
        if (series.empty()) {
            auto voxels = [](const vx::net::SeriesSummary& s) { return double(s.dims[0]) * s.dims[1] * s.dims[2]; };
            series = std::max_element(catalog.begin(), catalog.end(), [&](const auto& a, const auto& b) {
                         return voxels(a) < voxels(b);
                     })->id;
        }
        progress("load", 0);
        const vx::net::VolumeMeta meta = client.openVolume(series);
        Recorder r(client, meta, size, fps, start);
        vx::NamedView view{0, 10, 1};
        r.frame(view, 0, true);
        r.waitUntil(tTfs);

        // Load several transfer functions, each looked at in a still frame.
        progress("load transfer functions", r.now());
        for (std::size_t k = 0; k < tfs.size(); ++k) {
            r.waitUntil(tTfs + (tDrag - tTfs) * double(k) / double(tfs.size()));
            client.setTransferFunction(std::uint32_t(k + 1), tfs[k]);
            r.frame(view, std::uint32_t(k + 1), true);
        }
        const std::uint32_t chosen = std::uint32_t(tfs.size());

        // Drag a keypoint of the last one out and back, a SetTransferFunction and a frame per step.
        progress("drag a transfer-function keypoint", r.now());
        const std::uint32_t dragged = 100;
        const int dragSteps = std::max(2, int((tOrbit - tDrag) * fps) - 1);
        for (int s = 0; s < dragSteps; ++s) {
            r.waitUntil(tDrag + s * r.frameInterval());
            const double phase = std::sin(2 * M_PI * (s + 1) / dragSteps);
            client.setTransferFunction(dragged, movedKeypoint(tfs.back(), phase));
            r.frame(view, dragged, false);
        }
        r.waitUntil(tDrag + dragSteps * r.frameInterval());
        r.frame(view, dragged, true);

        // Orbit: drags of a few seconds at fps, each ending in a still, with short pauses between.
        progress("orbit", r.now());
        double t = tOrbit;
        while (t < tClip - 1.0) {
            const double dragEnd = std::min(tClip - 0.5, t + uniform(2.0, 5.0));
            const double azSpeed = uniform(25, 60) * (uniform(0, 1) < 0.5 ? -1 : 1);  // °/s
            const double elSpeed = uniform(-10, 10);
            for (; t < dragEnd; t += r.frameInterval()) {
                r.waitUntil(t);
                view.azimuthDeg += azSpeed / fps;
                view.elevationDeg = std::clamp(view.elevationDeg + elSpeed / fps, -60.0, 60.0);
                r.frame(view, chosen, false);
            }
            r.waitUntil(t);
            r.frame(view, chosen, true);
            t += uniform(0.5, 1.5);
        }

        // Clip planes: an axial one dragged through the volume, then a sagittal one beside it.
        progress("clip planes", r.now());
        const auto& dims = meta.series.dims;
        std::vector<vx::Vec4d> planes;
        const double clipHalf = tClip + (tPassive - tClip) / 2;
        t = std::max(t, tClip);
        for (int plane = 0; plane < 2; ++plane) {
            const double end = plane == 0 ? clipHalf : tPassive - 0.5;
            const int axis = plane == 0 ? 2 : 0;
            const double extent = dims[std::size_t(axis)] - 1.0;
            planes.push_back(vx::Vec4d(axis == 0 ? 1 : 0, 0, axis == 2 ? 1 : 0, -0.2 * extent));
            r.waitUntil(t);
            r.frame(view, chosen, true, planes);  // the plane appears
            t += 0.5;
            while (t < end - 0.5) {
                const double dragEnd = std::min(end - 0.5, t + uniform(1.5, 4.0));
                const double target = uniform(0.15, 0.7) * extent;
                const double from = -planes.back().w;
                const double steps = std::max(1.0, (dragEnd - t) * fps);
                for (int s = 1; t < dragEnd; ++s, t += r.frameInterval()) {
                    r.waitUntil(t);
                    planes.back().w = -(from + (target - from) * std::min(1.0, s / steps));
                    r.frame(view, chosen, false, planes);
                }
                r.waitUntil(t);
                r.frame(view, chosen, true, planes);
                t += uniform(0.3, 0.8);
            }
        }

        // Passive viewing: a still now and then, nothing moving.
        progress("passive viewing", r.now());
        for (double s = std::max(t, tPassive); s < tEnd - 0.5; s += 4.0) {
            r.waitUntil(s);
            r.frame(view, chosen, true, planes);
        }
        r.waitUntil(tEnd);
        client.close("");
        progress("done", r.now());
        std::fprintf(stderr, "vx_record_session: %s\n", r.summary().c_str());
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vx_record_session: %s\n", e.what());
        return 1;
    }
}
