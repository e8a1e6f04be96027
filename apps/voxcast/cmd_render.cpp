// voxcast render PATH --out FILE.png: one frame of a volume, headless (with --labels, segments).
#include <algorithm>
#include <cstdio>
#include <fstream>
#include <optional>
#include <iostream>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "server_options.h"
#include "vx/codec/png.h"
#include "vx/core/latency_summary.h"
#include "vx/geometry/camera.h"
#include "vx/geometry/navigate.h"
#include "vx/io/presets.h"
#include "vx/io/volume_io.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/kernels/cuda_renderer.h"
#include "vx/kernels/gpu_devices.h"
#include "vx/kernels/segments.h"
#include "vx/net/image_codec.h"
#include "vx/volume/segment_stats.h"

namespace vx::cli {
namespace {

struct RenderArgs {
    std::string path, out, raw, series, size = "512x512", view, projection, mode = "composite", tf, preset;
    std::string backend = "cpu", sampler = "software";
    int device = 0;
    std::vector<std::string> clips;
    std::string labels, hide, showOnly, navigate;
    std::vector<std::string> segmentTfs;
    float step = 0.5f, ert = 0.99f;
    bool skip = true, shade = true, preintegrate = true, jitter = false, float64 = false;
    int threads = 0;
    int repeat = 1;  ///< frames rendered (the last is written); the times reported are their median
};

Vec4d parsePlane(const std::string& s) {
    Vec4d p;
    int n = 0;
    std::size_t pos = 0;
    while (n < 4) {
        const std::size_t comma = s.find(',', pos);
        const std::string part = s.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
        std::size_t used = 0;
        double v = 0;
        try { v = std::stod(part, &used); } catch (...) { used = 0; }
        if (used == 0 || used != part.size() || !std::isfinite(v))
            throw std::invalid_argument("--clip takes a,b,c,d (four finite numbers; got '" + s + "')");
        p[n++] = v;
        if (comma == std::string::npos) break;
        pos = comma + 1;
    }
    if (n != 4 || s.find(',', pos) != std::string::npos)
        throw std::invalid_argument("--clip takes a,b,c,d (four numbers; got '" + s + "')");
    return p;
}

/// "ID,ID,…" as label values (0 … 65535), for `option`.
std::vector<int> parseLabelList(const std::string& s, const std::string& option) {
    std::vector<int> ids;
    std::size_t pos = 0;
    while (true) {
        const std::size_t comma = s.find(',', pos);
        const std::string part = s.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
        std::size_t used = 0;
        long v = -1;
        try { v = std::stol(part, &used); } catch (...) { used = 0; }
        if (part.empty() || used != part.size() || v < 0 || v > 65535)
            throw std::invalid_argument(option + " takes label ids 0…65535 separated by commas (got '" + s + "')");
        ids.push_back(int(v));
        if (comma == std::string::npos) break;
        pos = comma + 1;
    }
    return ids;
}

/// "ID=FILE": a label's own transfer function (a voxcast.tf/1 file or a preset name).
SegmentTf parseSegmentTf(const std::string& s) {
    const std::size_t eq = s.find('=');
    if (eq == std::string::npos || eq + 1 >= s.size())
        throw std::invalid_argument("--segment-tf takes ID=FILE (a label id and a TF file or preset; got '" + s + "')");
    const std::vector<int> id = parseLabelList(s.substr(0, eq), "--segment-tf");
    if (id.size() != 1) throw std::invalid_argument("--segment-tf takes one label id before '=' (got '" + s + "')");
    return SegmentTf{id[0], loadTransferFunction(s.substr(eq + 1))};
}

Mat4d loadProjection(const std::string& file) {
    std::ifstream in(file);
    if (!in) throw std::invalid_argument("--projection: cannot open " + file);
    nlohmann::json j;
    try { in >> j; } catch (const std::exception& e) { throw std::invalid_argument(file + ": not JSON (" + e.what() + ")"); }
    if (!j.is_object() || !j.contains("matrix") || !j["matrix"].is_array() || j["matrix"].size() != 16)
        throw std::invalid_argument(file + ": expected {\"matrix\": [16 numbers, row-major]}");
    Mat4d m;
    for (int i = 0; i < 16; ++i) {
        if (!j["matrix"][i].is_number()) throw std::invalid_argument(file + ": matrix entries must be numbers");
        m.m[i / 4][i % 4] = j["matrix"][i].get<double>();
    }
    return m;
}

/// Without --tf or --preset: a clinical preset for composite (by modality), and for the scalar
/// modes a grey ramp over the volume's value range, opaque, as a MIP is usually shown.
TransferFunction defaultTransferFunction(const Volume& v, IntegrationMode mode) {
    if (mode != IntegrationMode::Composite) {
        const auto r = v.valueRange();
        const double hi = r[1] > r[0] ? r[1] : r[0] + 1;
        return TransferFunction({{r[0], 1, 0, 0, 0}, {hi, 1, 1, 1, 1}}, 1.0, "grey ramp");
    }
    return TransferFunction::load(findPreset(v.modality == "CT" ? "ct-soft-tissue" : "mr-default"));
}


void writeRaw(const std::string& file, const std::vector<float>& rgba) {
    std::ofstream raw(file, std::ios::binary);
    raw.write(reinterpret_cast<const char*>(rgba.data()), static_cast<std::streamsize>(rgba.size() * sizeof(float)));
    if (!raw) throw std::runtime_error("cannot write " + file);
}

/// The segment options of `render --server` as the request carries them: the labels checked
/// against the series' segments (so a misuse exits 2 before anything is rendered), --show-only
/// turned into hidden labels, and the segment TFs stored under ids 2, 3, … (the frame's TF is 1).
void setSegmentsOnServer(net::Client& client, const net::VolumeMeta& meta, const std::string& series,
                         const RenderOptions& o, const std::vector<int>& showOnly, net::RenderRequest& q) {
    if (o.hiddenLabels.empty() && showOnly.empty() && o.segmentTfs.empty()) return;
    if (meta.segments.empty())
        throw std::invalid_argument("series " + series + " has no segments on the server (no label map): "
                                    "--hide, --show-only and --segment-tf need one");
    std::vector<int> present{0};  // the background is always there
    for (const SegmentStats& s : meta.segments) present.push_back(s.label);
    auto require = [&](int id, const char* option) {
        if (std::find(present.begin(), present.end(), id) == present.end())
            throw std::invalid_argument(std::string(option) + ": label " + std::to_string(id) +
                                        " is not in the label map of series " + series +
                                        " (voxcast info --server ADDR --series ID lists its segments)");
    };
    for (int id : o.hiddenLabels) require(id, "--hide");
    for (int id : showOnly) require(id, "--show-only");
    for (const SegmentTf& s : o.segmentTfs) require(s.label, "--segment-tf");
    std::vector<int> hidden = o.hiddenLabels;
    if (!showOnly.empty())
        for (int label : present)
            if (std::find(showOnly.begin(), showOnly.end(), label) == showOnly.end()) hidden.push_back(label);
    std::sort(hidden.begin(), hidden.end());
    hidden.erase(std::unique(hidden.begin(), hidden.end()), hidden.end());  // the server takes each once
    for (int label : hidden) q.hiddenLabels.push_back(std::uint32_t(label));
    std::uint32_t tfId = 2;
    for (const SegmentTf& s : o.segmentTfs) {
        client.setTransferFunction(tfId, s.tf);
        q.segmentTfs.push_back(net::SegmentTfId{std::uint32_t(s.label), tfId++});
    }
}

/// `render --server`: the same frame rendered by a voxcast serve, as a still (PNG, or the float
/// frame with --raw), written exactly as a local render writes it; with segment options, the server
/// applies them with the series' own label map.
int renderOnServer(const RenderArgs& a, const ServerClientArgs& srv, const RenderOptions& o,
                   const std::vector<int>& showOnly, const TransferFunction* tf, const NamedView& named,
                   const Mat4d& projection) {
    if (a.backend != "cpu" || a.threads != 0 || a.device != 0)
        warningToStderr("--backend, --device and --threads are the server's choice with --server; ignored");
    net::Client client(clientOptions(srv, "voxcast render"));
    const net::VolumeMeta meta = client.openVolume(a.series);
    net::RenderRequest q;
    q.seriesId = a.series;
    q.projection = a.projection.empty()
                       ? projectionForNamedView(named, meta.series.dims, meta.indexToPatient, o.width, o.height)
                       : projection;
    q.width = o.width;
    q.height = o.height;
    q.mode = static_cast<net::Mode>(static_cast<int>(o.mode));
    q.step = o.step;
    q.ertThreshold = o.ertThreshold;
    q.skip = o.skip;
    q.shade = o.shade;
    q.preintegrate = o.preintegrate;
    q.jitter = o.jitter;
    q.float64 = o.float64;
    q.hardwareSampler = a.sampler == "hardware";
    q.clipPlanes = o.clipPlanes;
    q.interactive = false;
    q.codec = a.raw.empty() ? net::Codec::Png : net::Codec::RawFloat;
    if (tf) {
        client.setTransferFunction(1, *tf);
        q.tfId = 1;
    }
    setSegmentsOnServer(client, meta, a.series, o, showOnly, q);
    const net::RenderResult r = client.render(q);
    std::fprintf(stderr, "rendered %dx%d on %s: queue %.2f ms, render %.2f ms, encode %.2f ms, round trip %.2f ms (%zu bytes)\n",
                 r.width, r.height, r.device.c_str(), r.times.queueMs, r.times.renderMs, r.times.encodeMs,
                 r.times.roundTripMs, r.encodedBytes);
    if (r.codec == net::Codec::RawFloat) {
        writePng(a.out, overBlackRgb8(r.rgba, r.width, r.height));
        writeRaw(a.raw, r.rgba);
    } else {
        writePng(a.out, net::rgbOverBlack(r.rgba8, r.width, r.height));
    }
    return 0;
}

/// `--navigate ID`: the camera, a clip plane in front of the segment and the emphasis (every
/// other label faded), applied to `o` in place of --view.
void navigateTo(int label, const Volume& labelMap, const Volume& volume, const TransferFunction& tf,
                const std::string& labelsFile, RenderOptions& o) {
    const std::vector<SegmentStats> stats = segmentStatistics(labelMap);
    const auto target = std::find_if(stats.begin(), stats.end(), [&](const SegmentStats& s) { return s.label == label; });
    if (target == stats.end())
        throw std::invalid_argument("--navigate: label " + std::to_string(label) + " is not in " + labelsFile);
    if (std::find(o.hiddenLabels.begin(), o.hiddenLabels.end(), label) != o.hiddenLabels.end())
        throw std::invalid_argument("--navigate: label " + std::to_string(label) + " is hidden (--hide or --show-only)");
    NavigationOptions no;
    no.width = o.width;
    no.height = o.height;
    const Navigation n = navigateToSegment(labelMap, *target, no, &volume);
    o.projection = n.projection;
    o.clipPlanes.insert(o.clipPlanes.end(), n.clipPlanes.begin(), n.clipPlanes.end());
    std::vector<LabelTf> own;
    for (const SegmentTf& s : o.segmentTfs) own.push_back({s.label, s.tf});
    o.segmentTfs.clear();
    for (const LabelTf& l : emphasiseSegment(label, SegmentLabels(labelMap).labels(), tf, own, 0.15, o.hiddenLabels))
        o.segmentTfs.push_back({l.label, l.tf});
    const Vec4d& p = n.clipPlanes.front();
    std::fprintf(stderr, "navigate: label %d seen from az %.0f el %.0f (occlusion %.1f mm), clip plane %.4f,%.4f,%.4f,%.2f\n",
                 label, n.azimuthDeg, n.elevationDeg, n.chosen.occlusion, p.x, p.y, p.z, p.w);
}

}  // namespace

Command addRenderCommand(CLI::App& app) {
    auto* cmd = app.add_subcommand("render", "Render one frame of a volume to PNG (over black), headless.");
    auto a = std::make_shared<RenderArgs>();
    auto* pathOption = cmd->add_option("PATH", a->path, "A DICOM series folder, or a NRRD/NIfTI file");
    cmd->add_option("--out", a->out, "Output PNG (the pre-multiplied image over black)")->required();
    cmd->add_option("--raw", a->raw, "Also write the unquantized pre-multiplied RGBA as float32 (row 0 first, x fastest)");
    cmd->add_option("--series", a->series,
                    "SeriesInstanceUID, when the folder holds several series; with --server, the series id "
                    "(voxcast info --server lists them)");
    auto srv = std::make_shared<ServerClientArgs>();
    addServerClientOptions(cmd, *srv)->excludes(pathOption);
    cmd->add_option("--size", a->size, "Image size WxH")->capture_default_str();
    auto* view = cmd->add_option("--view", a->view,
                                 "Camera by name AZ,EL[,ZOOM] (degrees; AZ=0,EL=0 looks from anterior, superior up) "
                                 "[default: 0,0]");
    cmd->add_option("--projection", a->projection, "Camera as a JSON file {\"matrix\": [16 numbers, row-major]}: "
                                                   "volume index space -> image space (DESIGN.md §3)")
        ->excludes(view);
    // --navigate's conflicts are checked in the callback, so a misuse exits 2 with a sentence.
    cmd->add_option("--navigate", a->navigate,
                    "One-click navigation to label ID (TR §7; needs --labels; not with --view or --projection): "
                    "a camera framing the segment from the least occluded of 62 directions (anterior and "
                    "lateral preferred), a clip plane cutting away what lies in front of it, and every other "
                    "label faded to 15 % opacity (docs/SEGMENTS.md)");
    cmd->add_option("--mode", a->mode, "composite | mip | minip | average")->capture_default_str();
    auto* tfOption = cmd->add_option("--tf", a->tf, "Transfer function file (voxcast.tf/1 JSON)");
    cmd->add_option("--preset", a->preset,
                    "Transfer-function preset by name from data/presets [default: ct-soft-tissue for CT, "
                    "mr-default otherwise; a grey ramp over the value range for mip/minip/average]")
        ->excludes(tfOption);
    cmd->add_option("--step", a->step, "Sample distance along the ray, voxels (> 0)")->capture_default_str();
    cmd->add_option("--ert", a->ert, "Early ray termination at this opacity, (0, 1]; 1 turns it off")->capture_default_str();
    cmd->add_flag("--skip,!--no-skip", a->skip, "Empty-space skipping [default: on]");
    cmd->add_flag("--shade,!--no-shade", a->shade, "Gradient shading, composite only [default: on]");
    cmd->add_flag("--preintegrate,!--no-preintegrate", a->preintegrate, "Pre-integrated TF, composite only [default: on]");
    cmd->add_flag("--jitter,!--no-jitter", a->jitter, "Jittered ray starts [default: off]");
    cmd->add_option("--clip", a->clips, "Clip plane a,b,c,d in volume index space; keeps a·x+b·y+c·z+d > 0 (repeatable)");
    cmd->add_option("--backend", a->backend, "cpu | cuda")->capture_default_str();
    cmd->add_option("--sampler", a->sampler, "CUDA sampler: software (exact, as the CPU) | hardware (texture unit, faster)")
        ->capture_default_str();
    cmd->add_option("--device", a->device, "CUDA device index")->capture_default_str();
    cmd->add_option("--threads", a->threads, "CPU threads (0: all cores)")->capture_default_str();
    cmd->add_option("--repeat", a->repeat, "Render the frame this many times and report the median time (1…1000)")
        ->capture_default_str();
    cmd->add_flag("--float64", a->float64, "Render in double precision (the reference path; slower)");
    cmd->add_option(
        "--labels", a->labels,
        "Label map (uint8/uint16 NRRD or NIfTI on the volume's grid, or a binary DICOM SEG of its series): "
        "segments, each with its own TF and visibility (composite only; docs/SEGMENTS.md) [default: none]");
    // The segment options' dependencies are checked in the callback, so a misuse exits 2 with a sentence.
    cmd->add_option("--hide", a->hide,
                    "Hide these labels: ID,ID,… (needs --labels, or --server: the series' own label map) [default: none]");
    cmd->add_option("--show-only", a->showOnly,
                    "Hide every label but these: ID,ID,… (so 0, the background, too unless listed; needs --labels or "
                    "--server; not with --hide) [default: all shown]");
    cmd->add_option("--segment-tf", a->segmentTfs,
                    "A label's own TF: ID=FILE (a voxcast.tf/1 file or preset name; repeatable; needs --labels or "
                    "--server) [default: every label takes the frame's TF]");
    return {cmd, [a, srv]() {
        if (a->path.empty() && srv->server.empty()) throw std::invalid_argument("render: give PATH (or --server ADDR)");
        if (!srv->server.empty() && a->series.empty())
            throw std::invalid_argument("render --server needs --series ID (voxcast info --server lists them)");
        const auto [w, h] = parseImageSize(a->size, "--size");
        const IntegrationMode mode = parseMode(a->mode);
        if (a->backend != "cpu" && a->backend != "cuda")
            throw std::invalid_argument("--backend must be cpu or cuda (got '" + a->backend + "')");
        if (a->repeat < 1 || a->repeat > 1000)
            throw std::invalid_argument("--repeat must be within 1…1000 (got " + std::to_string(a->repeat) + ")");
        if (a->sampler != "software" && a->sampler != "hardware")
            throw std::invalid_argument("--sampler must be software or hardware (got '" + a->sampler + "')");
        RenderOptions o;
        o.width = w;
        o.height = h;
        o.mode = mode;
        o.step = a->step;
        o.ertThreshold = a->ert;
        o.skip = a->skip;
        o.shade = a->shade;
        o.preintegrate = a->preintegrate;
        o.jitter = a->jitter;
        o.float64 = a->float64;
        for (const auto& c : a->clips) o.clipPlanes.push_back(parsePlane(c));
        const bool segmentOptions = !a->hide.empty() || !a->showOnly.empty() || !a->segmentTfs.empty();
        if (a->labels.empty() && srv->server.empty() && segmentOptions)
            throw std::invalid_argument("--hide, --show-only and --segment-tf need --labels FILE (or --server)");
        if (!a->navigate.empty() && a->labels.empty()) throw std::invalid_argument("--navigate needs --labels FILE");
        if (!a->navigate.empty() && (!a->view.empty() || !a->projection.empty()))
            throw std::invalid_argument("--navigate chooses the camera itself: it excludes --view and --projection");
        if (!a->hide.empty() && !a->showOnly.empty())
            throw std::invalid_argument("--hide and --show-only exclude each other");
        if (!a->labels.empty() && !srv->server.empty())
            throw std::invalid_argument("--labels is for local renders: with --server the server uses the series' own "
                                        "label map (give --hide, --show-only or --segment-tf alone)");
        if (!srv->server.empty() && segmentOptions && mode != IntegrationMode::Composite)
            throw std::invalid_argument("--hide, --show-only and --segment-tf apply to --mode composite only");
        if (!a->hide.empty()) o.hiddenLabels = parseLabelList(a->hide, "--hide");
        for (const auto& s : a->segmentTfs) o.segmentTfs.push_back(parseSegmentTf(s));
        const std::vector<int> showOnly = a->showOnly.empty() ? std::vector<int>{} : parseLabelList(a->showOnly, "--show-only");
        const std::vector<int> navigate = a->navigate.empty() ? std::vector<int>{} : parseLabelList(a->navigate, "--navigate");
        if (navigate.size() > 1) throw std::invalid_argument("--navigate takes one label id (got '" + a->navigate + "')");
        if (!a->labels.empty() && mode != IntegrationMode::Composite)
            throw std::invalid_argument("--labels: segments apply to --mode composite only");
        // Check everything that does not need the volume before loading it.
        TransferFunction tf;
        const bool haveTf = !a->tf.empty() || !a->preset.empty();
        if (haveTf) tf = TransferFunction::load(a->tf.empty() ? findPreset(a->preset) : std::filesystem::path(a->tf));
        Mat4d projection;
        if (!a->projection.empty()) projection = loadProjection(a->projection);
        const NamedView named = parseNamedView(a->view.empty() ? "0,0" : a->view);

        if (!srv->server.empty())
            return renderOnServer(*a, *srv, o, showOnly, haveTf ? &tf : nullptr, named, projection);
        LoadCallbacks cb{progressToStderr, warningToStderr};
        const Volume volume = loadVolume(a->path, a->series, cb);
        o.projection = a->projection.empty() ? projectionForNamedView(named, volume.dims, volume.indexToPatient, w, h)
                                             : projection;
        if (!haveTf) tf = defaultTransferFunction(volume, mode);
        std::optional<Volume> labelMap;
        if (!a->labels.empty()) {
            labelMap = loadLabelMap(a->labels, volume, cb);
            if (!showOnly.empty()) {
                const SegmentLabels present(*labelMap);
                for (int id : showOnly)
                    if (present.indexOf(id) < 0)
                        throw std::invalid_argument("--show-only: label " + std::to_string(id) + " is not in " + a->labels);
                for (int label : present.labels())
                    if (std::find(showOnly.begin(), showOnly.end(), label) == showOnly.end()) o.hiddenLabels.push_back(label);
            }
            if (!navigate.empty()) navigateTo(navigate[0], *labelMap, volume, tf, a->labels, o);
        }
        std::vector<float> rgba;
        RenderStats stats;
        if (a->backend == "cuda") {
            const GpuInventory gpus = listGpuDevices();
            if (gpus.devices.empty()) throw std::runtime_error("--backend cuda: " + gpus.note);
            CudaRenderer renderer(volume, a->device);
            if (labelMap) renderer.setLabels(*labelMap);
            std::vector<double> total, kernel;
            for (int r = 0; r < a->repeat; ++r) {
                GpuFrameTimes t;
                renderer.render(o, tf, rgba, a->sampler == "hardware" ? GpuSampler::Hardware : GpuSampler::Software,
                                &t, &stats);
                total.push_back(t.totalMs);
                kernel.push_back(t.kernelMs);
            }
            std::fprintf(
                stderr,
                "rendered %dx%d on CUDA device %d in %.3f ms (kernel %.3f ms; median of %d): %llu "
                "samples taken, %llu skipped\n",
                w, h, a->device, quantile(total, 0.5), quantile(kernel, 0.5), a->repeat,
                static_cast<unsigned long long>(stats.samplesTaken),
                static_cast<unsigned long long>(stats.samplesSkipped));
        } else {
            CpuRenderer renderer(volume, a->threads);
            if (labelMap) renderer.setLabels(*labelMap);
            std::vector<double> ms;
            for (int r = 0; r < a->repeat; ++r) {
                renderer.render(o, tf, rgba, &stats);
                ms.push_back(stats.milliseconds);
            }
            std::fprintf(
                stderr,
                "rendered %dx%d in %.1f ms (median of %d) on %d CPU threads: %llu samples taken, "
                "%llu skipped\n",
                w, h, quantile(ms, 0.5), a->repeat, renderer.threadCount(),
                static_cast<unsigned long long>(stats.samplesTaken),
                static_cast<unsigned long long>(stats.samplesSkipped));
        }
        writePng(a->out, overBlackRgb8(rgba, w, h));
        if (!a->raw.empty()) writeRaw(a->raw, rgba);
        return 0;
    }};
}

}  // namespace vx::cli
