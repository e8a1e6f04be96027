// vx_server_latency: end-to-end latency of interactive frames on loopback (issue 6): request sent →
// image decoded, one client, one frame in flight, split into the server's queue, render and encode
// times, the transport (round trip − server time) and the client's decode. Writes JSON. A program,
// not a test: its figures go to docs/BENCHMARKS.md with the machine and the command.
//
//   vx_server_latency --data DIR [--series ID] [--devices cpu|cuda:0] [--size 512] [--frames 200]
//                     [--codec jpeg|png|raw] [--quality 85] [--jpeg-strips 4] [--sampler hardware|software]
//                     [--gpu-skip fused|breadth-first|runs] [--ray-segments 0|1|2|4|8] [--no-gpu-mapped-images]
//                     [--no-shade] [--no-preintegrate]
//                     [--server ADDR (an external server instead of an in-process one)] [--out F.json]
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <sys/utsname.h>

#include "vx/core/latency_summary.h"
#include "vx/geometry/camera.h"
#include "vx/net/client.h"
#include "vx/server/server.h"

using vx::latencySummary;

int main(int argc, char** argv) {
    CLI::App app{"End-to-end latency of interactive frames from a voxcast server on loopback, as JSON."};
    std::string data, series, devices = "cpu", server, codec = "jpeg", sampler = "hardware", gpuSkip = "breadth-first", out;
    int raySegments = 0;
    bool mappedImages = true;
    int size = 512, frames = 200, warmup = 10, quality = 85, jpegStrips = 4;
    bool shade = true, preintegrate = true;
    app.add_option("--data", data, "Data root for the in-process server");
    app.add_option("--series", series, "Series id [default: the catalog's first]");
    app.add_option("--devices", devices, "Device of the in-process server: cpu or cuda:N")->capture_default_str();
    app.add_option("--server", server, "Benchmark a running server at this address instead");
    app.add_option("--size", size, "Image side, pixels")->capture_default_str();
    app.add_option("--frames", frames, "Timed frames")->capture_default_str();
    app.add_option("--warmup", warmup, "Untimed frames first")->capture_default_str();
    app.add_option("--codec", codec, "jpeg | png | raw")->capture_default_str();
    app.add_option("--quality", quality, "JPEG quality (below 90: 4:2:0 chroma)")->capture_default_str();
    app.add_option("--jpeg-strips", jpegStrips,
                   "JPEG frames in up to this many strips, encoded and decoded in parallel (the viewer's "
                   "default); 1: one JPEG")
        ->capture_default_str();
    app.add_option("--sampler", sampler, "CUDA sampler: hardware (the viewer's interactive frames) or software")
        ->check(CLI::IsMember({"hardware", "software"}))
        ->capture_default_str();
    app.add_option("--gpu-skip", gpuSkip, "In-process server's CUDA skipping: fused, breadth-first or runs")
        ->check(CLI::IsMember({"fused", "breadth-first", "runs"}))
        ->capture_default_str();
    app.add_option("--ray-segments", raySegments, "In-process server's pieces per ray (breadth-first, runs): 0, 1, 2, 4, 8")
        ->capture_default_str();
    app.add_flag("--gpu-mapped-images,!--no-gpu-mapped-images", mappedImages,
                 "In-process server's CUDA kernels write each frame straight into pinned host memory [default: on]");
    app.add_flag("--shade,!--no-shade", shade, "Gradient shading [default: on]");
    app.add_flag("--preintegrate,!--no-preintegrate", preintegrate, "Pre-integration [default: on]");
    app.add_option("--out", out, "Write the JSON here as well as to stdout");
    CLI11_PARSE(app, argc, argv);
    try {
        std::unique_ptr<vx::server::Server> srv;
        if (server.empty()) {
            if (data.empty()) throw std::invalid_argument("give --data DIR (or --server ADDR)");
            vx::server::ServerConfig cfg;
            cfg.listen = {"tcp://127.0.0.1:0"};
            cfg.dataDir = data;
            cfg.devices = vx::server::parseDeviceList(devices);
            cfg.gpuSkip = vx::server::parseGpuSkip(gpuSkip);
            cfg.gpuRaySegments = raySegments;
            cfg.gpuMappedImages = mappedImages;
            cfg.log = [](const std::string& l) { std::fprintf(stderr, "server: %s\n", l.c_str()); };
            srv = std::make_unique<vx::server::Server>(cfg);
            server = srv->endpoints().front();
        }
        vx::net::ClientOptions co;
        co.address = server;
        co.clientName = "vx_server_latency";
        co.jpegStrips = jpegStrips;
        vx::net::Client client(co);
        const auto hello = client.hello();
        if (series.empty()) series = client.listSeries().at(0).id;
        const auto meta = client.openVolume(series);
        vx::net::RenderRequest q;
        q.seriesId = series;
        q.width = q.height = size;
        q.shade = shade;
        q.preintegrate = preintegrate;
        q.interactive = true;
        q.hardwareSampler = sampler == "hardware";
        q.codec = codec == "png" ? vx::net::Codec::Png : codec == "raw" ? vx::net::Codec::RawFloat : vx::net::Codec::Jpeg;
        q.quality = codec == "jpeg" ? quality : 0;
        std::vector<double> queue, render, encode, serverMs, transport, decode, total;
        std::size_t bytes = 0;
        std::string device;
        for (int i = 0; i < warmup + frames; ++i) {
            // An orbit, 360° over the timed frames: each frame a new camera, as a drag makes them.
            q.projection = vx::projectionForNamedView(vx::NamedView{360.0 * i / std::max(1, frames), 15, 1},
                                                      meta.series.dims, meta.indexToPatient, size, size);
            const vx::net::RenderResult r = client.render(q);
            if (r.superseded) throw std::runtime_error("a lone frame was superseded");
            if (i < warmup) continue;
            queue.push_back(r.times.queueMs);
            render.push_back(r.times.renderMs);
            encode.push_back(r.times.encodeMs);
            serverMs.push_back(r.times.serverMs);
            transport.push_back(std::max(0.0, r.times.roundTripMs - r.times.serverMs));
            decode.push_back(r.times.decodeMs);
            total.push_back(r.times.roundTripMs + r.times.decodeMs);
            bytes += r.encodedBytes;
            device = r.device;
        }
        utsname u{};
        uname(&u);
        nlohmann::json j{{"benchmark", "server end-to-end latency, one client, loopback"},
                         {"machine", std::string(u.nodename) + " " + u.machine},
                         {"endpoint", server},
                         {"device", device},
                         {"serverDevices", hello.devices},
                         {"series", series},
                         {"dims", meta.series.dims},
                         {"size", {size, size}},
                         {"codec", codec},
                         {"quality", q.quality},
                         {"jpegStrips", jpegStrips},
                         {"shade", shade},
                         {"preintegrate", preintegrate},
                         {"sampler", sampler},
                         {"gpuSkip", gpuSkip},
                         {"raySegments", raySegments}, {"gpuMappedImages", mappedImages},
                         {"gpuHalfTables", vx::server::ServerConfig{}.gpuHalfTables},
                         {"frames", frames},
                         {"meanEncodedBytes", frames ? double(bytes) / frames : 0.0},
                         {"ms",
                          {{"queue", latencySummary(queue)},
                           {"render", latencySummary(render)},
                           {"encode", latencySummary(encode)},
                           {"server", latencySummary(serverMs)},
                           {"transport", latencySummary(transport)},
                           {"decode", latencySummary(decode)},
                           {"endToEnd", latencySummary(total)}}}};
        std::cout << j.dump(2) << std::endl;
        if (!out.empty()) std::ofstream(out) << j.dump(2) << "\n";
        return 0;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vx_server_latency: %s\n", e.what());
        return 1;
    }
}
