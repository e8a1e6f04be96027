// voxcast bench: frame times over an orbit of views, and (--sweep) run time against error.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <iostream>
#include <numeric>
#include <optional>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "vx/codec/png.h"
#include "vx/core/latency_summary.h"
#include "vx/core/utc_time.h"
#include "vx/geometry/camera.h"
#include "vx/io/presets.h"
#include "vx/io/volume_io.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/kernels/cuda_renderer.h"
#include "vx/kernels/gpu_devices.h"
#include "vx/kernels/render_model.h"
#include "vx/volume/resample.h"

namespace fs = std::filesystem;
using nlohmann::json;

namespace vx::cli {
namespace {

struct BenchArgs {
    std::string path, series, json, cache = "bench-cache";
    std::vector<std::string> tfs{"bones", "internal"};  ///< preset names or files
    std::string size = "512x512", mode = "composite", backend = "cpu", sampler = "software";
    std::vector<int> batches{1, 8, 32};
    std::vector<std::string> gpuSkip{"fused"};       ///< CUDA skipping schemes to measure
    std::vector<std::string> gradient{"on-the-fly"};  ///< CUDA gradient sources (hardware sampler)
    std::vector<std::string> tileOrder{"cost-first"};  ///< CUDA tile orders (the renderer's default first)
    std::vector<std::string> sampleBatching{"auto"};  ///< CUDA composite sample evaluation
    std::vector<std::string> blockShape{"tile"};  ///< CUDA ray kernels' blocks
    std::vector<std::string> readBack{"mapped"};  ///< CUDA: how the images reach host memory
    std::vector<int> pieceRound{FrameParams{}.pieceRound};  ///< CUDA rays in pieces: samples between looks at the pieces in front (0: none)
    std::vector<std::string> dependentLaunch{"off"};  ///< CUDA breadth-first kernels started while the previous ends
    std::vector<std::string> skipPasses{"auto"};  ///< CUDA breadth-first skip passes: how they are launched
    std::vector<std::string> tablePrecision{"float"};  ///< CUDA hardware sampler's TF table textures
    std::vector<int> raySegments{1};  ///< CUDA breadth-first integration: pieces per ray (0: by the launch)
    /// The skip pyramid's brick sizes to measure, each "fine,…,coarse" (CUDA: each is measured; CPU: the first)
    std::vector<std::string> bricks{"8,64"};
    /// RenderOptions::cullTransparentValues to measure ("on", "off"; the CPU orbit takes the first)
    std::vector<std::string> cullTransparent{"on"};
    int device = 0;
    int views = 24, sweepViews = 2, resampleZ = 0, threads = 0, warmup = 1;
    std::string sweepSize = "256x256";
    std::string cameraJson, peerPng;  ///< the GPU peer run: VTK's cameras, and where to put our montage
    double elevation = 0;
    float step = 0.5f, ert = 0.99f;
    bool skip = true, shade = true, preintegrate = true, sweep = false, bothShading = false;
    bool batchesNoSkip = false;  ///< CUDA: also time each batch with skipping off (its skip speed-up)
};

// The CUDA variants' names on the command line (checked before anything loads).
const std::vector<std::string> kSkipSchemeNames{"fused", "breadth-first", "runs"};
const std::vector<std::string> kGradientNames{"on-the-fly", "volume"};
const std::vector<std::string> kTileOrderNames{"row-major", "centre-first", "cost-first", "packed-rays"};
const std::vector<std::string> kSampleBatchingNames{"single", "batched", "auto"};
const std::vector<std::string> kOnOffNames{"on", "off"};
const std::vector<std::string> kSkipPassesNames{"auto", "per-level", "one-kernel", "in-integration"};
const std::vector<std::string> kBlockShapeNames{"tile", "warp"};
const std::vector<std::string> kReadBackNames{"copy", "mapped"};
const std::vector<std::string> kTablePrecisionNames{"float", "half"};
void requireNames(const std::vector<std::string>& given, const std::vector<std::string>& names,
                  const std::string& option) {
    for (const std::string& g : given) {
        if (std::find(names.begin(), names.end(), g) == names.end()) {
            std::string list;
            for (std::size_t i = 0; i < names.size(); ++i)
                list += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + names[i];
            throw std::invalid_argument(option + " takes " + list + ", not '" + g + "'");
        }
    }
}
GpuSkipScheme skipSchemeNamed(const std::string& n) {
    return n == "runs" ? GpuSkipScheme::Runs : n == "breadth-first" ? GpuSkipScheme::BreadthFirst : GpuSkipScheme::Fused;
}
/// "auto": the renderer's choice by the launch (skipPassesFor).
std::optional<GpuSkipPasses> skipPassesNamed(const std::string& n) {
    if (n == "auto") return std::nullopt;
    return n == "one-kernel" ? GpuSkipPasses::OneKernel : n == "in-integration" ? GpuSkipPasses::InIntegration : GpuSkipPasses::PerLevel;
}
GpuGradient gradientNamed(const std::string& n) { return n == "volume" ? GpuGradient::Volume : GpuGradient::OnTheFly; }
GpuTileOrder tileOrderNamed(const std::string& n) {
    return n == "centre-first" ? GpuTileOrder::CentreFirst
           : n == "cost-first" ? GpuTileOrder::CostFirst
           : n == "packed-rays" ? GpuTileOrder::PackedRays
                                : GpuTileOrder::RowMajor;
}
GpuBlockShape blockShapeNamed(const std::string& n) { return n == "warp" ? GpuBlockShape::Warp : GpuBlockShape::Tile; }
GpuReadBack readBackNamed(const std::string& n) { return n == "mapped" ? GpuReadBack::Mapped : GpuReadBack::Copy; }
GpuTablePrecision tablePrecisionNamed(const std::string& n) {
    return n == "half" ? GpuTablePrecision::Half : GpuTablePrecision::Float;
}
/// "auto": the renderer's choice by the frame (sampleBatchingFor).
std::optional<SampleBatching> sampleBatchingNamed(const std::string& n) {
    if (n == "auto") return std::nullopt;
    return n == "batched" ? SampleBatching::Batched : SampleBatching::Single;
}

/// The brick sizes of "8,64" (fine to coarse); std::invalid_argument where it is not a list of
/// whole numbers (the renderer checks the sizes themselves: validateRenderOptions).
std::vector<int> brickSizesNamed(const std::string& list) {
    std::vector<int> sizes;
    std::stringstream in(list);
    std::string item;
    while (std::getline(in, item, ',')) {
        std::size_t used = 0;
        int b = 0;
        try {
            b = std::stoi(item, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (used == 0 || used != item.size())
            throw std::invalid_argument("--bricks takes brick sizes as fine,…,coarse (e.g. 8,64), not '" + list + "'");
        sizes.push_back(b);
    }
    return sizes;
}

/// Wall-clock milliseconds since `t0`.
double msSince(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

std::string cpuModel() {
    std::ifstream in("/proc/cpuinfo");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind("model name", 0) == 0) return line.substr(line.find(':') + 2);
    return "unknown CPU";
}


struct Scene {
    std::string tfName;
    TransferFunction tf;
    bool shade;
};

/// Root-mean-square difference of two pre-multiplied RGBA frames (all four channels).
double rmse(const std::vector<float>& a, const std::vector<float>& b) {
    double s = 0;
    for (std::size_t i = 0; i < a.size(); ++i) {
        const double d = double(a[i]) - double(b[i]);
        s += d * d;
    }
    return std::sqrt(s / double(a.size()));
}

/// The converged reference of one view: float64 at step Δ/16, no skipping, no termination,
/// pre-integrated, cached on disk by a key of everything that determines it (kRenderModel too).
std::vector<float> convergedReference(CpuRenderer& renderer, const RenderOptions& base, const TransferFunction& tf,
                                      const std::string& key, const fs::path& cacheDir) {
    const fs::path file = cacheDir / (key + ".f32");
    const std::size_t n = std::size_t(base.width) * base.height * 4;
    std::vector<float> ref(n);
    if (std::ifstream in(file, std::ios::binary); in && fs::file_size(file) == n * sizeof(float)) {
        in.read(reinterpret_cast<char*>(ref.data()), static_cast<std::streamsize>(n * sizeof(float)));
        return ref;
    }
    RenderOptions o = base;
    o.step = base.step / 16;
    o.float64 = true;
    o.skip = false;
    o.ertThreshold = 1.0f;
    o.preintegrate = o.mode == IntegrationMode::Composite;
    renderer.render(o, tf, ref);
    fs::create_directories(cacheDir);
    std::ofstream out(file, std::ios::binary);
    out.write(reinterpret_cast<const char*>(ref.data()), static_cast<std::streamsize>(n * sizeof(float)));
    return ref;
}

std::string hashKey(const std::string& s) {
    std::uint64_t h = 1469598103934665603ull;
    for (unsigned char c : s) {
        h ^= c;
        h *= 1099511628211ull;
    }
    char buf[17];
    std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
    return buf;
}

RenderOptions orbitOptions(const BenchArgs& a, const Volume& volume, IntegrationMode mode, bool shade, double az,
                           int width, int height) {
    RenderOptions o;
    o.projection = projectionForNamedView({az, a.elevation, 1.0}, volume.dims, volume.indexToPatient, width, height);
    o.width = width;
    o.height = height;
    o.mode = mode;
    o.step = a.step;
    o.ertThreshold = a.ert;
    o.skip = a.skip;
    o.cullTransparentValues = a.cullTransparent.front() == "on";
    o.brickSizes = brickSizesNamed(a.bricks.front());
    o.shade = shade && mode == IntegrationMode::Composite;
    o.preintegrate = a.preintegrate && mode == IntegrationMode::Composite;
    return o;
}

/// Run time against error on the GPU (as the CPU sweep): both samplers, steps 2 … 0.25, plain and
/// pre-integrated, and the gradient volume, each against a converged float64 render of the same
/// view (step/16, no skipping or termination, pre-integrated) that the GPU's software sampler
/// computes in double, the shared code the CPU's float64 path runs. Kernel times by CUDA events.
json sweepCuda(const BenchArgs& a, const Volume& volume, const std::vector<Scene>& scenes, IntegrationMode mode,
               CudaRenderer& renderer) {
    const auto [sw, sh] = parseImageSize(a.sweepSize, "--sweep-size");
    struct Variant {
        GpuSampler sampler;
        GpuGradient gradient;
        float step;
        bool preintegrate;
    };
    std::vector<Variant> variants;
    for (GpuSampler sm : {GpuSampler::Software, GpuSampler::Hardware})
        for (float st : {2.0f, 1.0f, 0.5f, 0.25f})
            for (bool pre : {false, true}) variants.push_back({sm, GpuGradient::OnTheFly, st, pre});
    for (float st : {1.0f, 0.5f}) variants.push_back({GpuSampler::Hardware, GpuGradient::Volume, st, true});
    renderer.setSkipScheme(GpuSkipScheme::Fused);
    json sweep = json::array();
    std::vector<float> ref, frame;
    for (const Scene& s : scenes) {
        for (int v = 0; v < a.sweepViews; ++v) {
            const double az = 360.0 * v / a.sweepViews + 15.0;  // off the axes
            RenderOptions base = orbitOptions(a, volume, mode, s.shade, az, sw, sh);
            base.step = 0.5f;
            RenderOptions r = base;
            r.step = base.step / 16;
            r.float64 = true;
            r.skip = false;
            r.ertThreshold = 1.0f;
            r.preintegrate = mode == IntegrationMode::Composite;
            renderer.setGradient(GpuGradient::OnTheFly);
            renderer.render(r, s.tf, ref, GpuSampler::Software);
            for (const Variant& var : variants) {
                RenderOptions o = base;
                o.step = var.step;
                o.preintegrate = var.preintegrate && mode == IntegrationMode::Composite;
                renderer.setGradient(var.gradient);
                renderer.render(o, s.tf, frame, var.sampler);  // warm the tables
                std::vector<double> ms;
                for (int k = 0; k < 5; ++k) {
                    GpuFrameTimes t;
                    renderer.render(o, s.tf, frame, var.sampler, &t);
                    ms.push_back(t.kernelMs);
                }
                sweep.push_back({{"tf", s.tfName}, {"shade", s.shade}, {"view", v}, {"variant", "step"},
                                 {"sampler", var.sampler == GpuSampler::Hardware ? "hardware" : "software"},
                                 {"gradient", var.gradient == GpuGradient::Volume ? "volume" : "on-the-fly"},
                                 {"step", var.step}, {"ert", o.ertThreshold}, {"preintegrate", o.preintegrate},
                                 {"skip", o.skip}, {"medianMs", quantile(ms, 0.5)}, {"rmse", rmse(frame, ref)},
                                 {"size", {sw, sh}}});
            }
        }
    }
    renderer.setGradient(GpuGradient::OnTheFly);
    return sweep;
}

/// VTK-style cameras (vtk_gpu_bench.py's `cameras`, bare or under "cameras") in VTK's world frame.
std::vector<CameraParams> loadVtkCameras(const std::string& file, const std::array<int, 3>& dims, const Mat4d& indexToWorld) {
    std::ifstream in(file);
    if (!in) throw std::runtime_error("cannot read --camera-json " + file);
    json j;
    try {
        in >> j;
    } catch (const json::exception& e) {
        throw std::invalid_argument("--camera-json " + file + " is not JSON: " + e.what());
    }
    const json list = j.is_object() && j.contains("cameras") ? j["cameras"] : j;
    if (!list.is_array() || list.empty()) throw std::invalid_argument("--camera-json " + file + " holds no cameras");
    auto vec = [&](const json& c, const char* key, Vec3d fallback) {
        if (!c.contains(key)) return fallback;
        const json& v = c[key];
        if (!v.is_array() || v.size() != 3) throw std::invalid_argument(std::string("camera ") + key + " must be 3 numbers");
        return Vec3d{v[0].get<double>(), v[1].get<double>(), v[2].get<double>()};
    };
    // The box's bounding sphere, for cameras without a clipping range.
    const Vec3d lo{indexToWorld.m[0][3], indexToWorld.m[1][3], indexToWorld.m[2][3]};
    const Vec3d hi{indexToWorld.m[0][0] * (dims[0] - 1) + lo.x, indexToWorld.m[1][1] * (dims[1] - 1) + lo.y,
                   indexToWorld.m[2][2] * (dims[2] - 1) + lo.z};
    const Vec3d centre = (lo + hi) * 0.5;
    const double radius = length(hi - lo) * 0.5;
    std::vector<CameraParams> cams;
    for (const json& c : list) {
        if (!c.contains("position") || !c.contains("focalPoint"))
            throw std::invalid_argument("every camera needs a position and a focalPoint");
        CameraParams cam;
        cam.position = vec(c, "position", {});
        cam.focalPoint = vec(c, "focalPoint", {});
        cam.viewUp = vec(c, "viewUp", {0, 0, 1});
        cam.viewAngleDeg = c.value("viewAngle", 30.0);
        cam.parallelProjection = c.value("parallelProjection", false);
        cam.parallelScale = c.value("parallelScale", 1.0);
        if (c.contains("clippingRange")) {
            cam.clippingNear = c["clippingRange"][0].get<double>();
            cam.clippingFar = c["clippingRange"][1].get<double>();
        } else {
            const double d = length(centre - cam.position);
            cam.clippingNear = std::max((d - radius) * 0.99, radius * 1e-3);
            cam.clippingFar = (d + radius) * 1.01;
        }
        cams.push_back(cam);
    }
    return cams;
}

/// 8-bit RGB over black, as a PNG stores a frame, back in [0, 1].
std::vector<double> rgb8(const std::vector<float>& rgba, int w, int h) {
    const Image8 im = overBlackRgb8(rgba, w, h);
    std::vector<double> out(im.pixels.size());
    for (std::size_t i = 0; i < out.size(); ++i) out[i] = im.pixels[i] / 255.0;
    return out;
}

/// The GPU peer run (issue 5): VTK's cameras (VTK's world frame: voxel (i, j, k) at
/// (i·sx, j·sy, k·sz)), our converged render (float64, step/16, no skipping or termination,
/// pre-integrated) and our variants (steps 2, 1.5, 1.25, 1, 0.75, 0.5 and 0.25, plain and
/// pre-integrated), for each --read-back, each timed as a whole frame — request to the RGBA8 image
/// in host memory (what the server encodes), wall clock, read where the renderer left it
/// (finishBatchInPlace; the copy into a vector of its own is timed after it, apart) — and its
/// error taken as the RMSE of its 8-bit RGB image against the converged render's, as VTK's PNGs
/// are compared.
json peerCuda(const BenchArgs& a, const Volume& volume, const std::vector<Scene>& scenes, int w, int h,
              CudaRenderer& renderer, GpuSampler sampler) {
    const std::vector<CameraParams> cams = loadVtkCameras(a.cameraJson, volume.dims, volume.indexToPatient);
    renderer.setSkipScheme(skipSchemeNamed(a.gpuSkip.front()));
    renderer.setGradient(gradientNamed(a.gradient.front()));
    renderer.setTileOrder(tileOrderNamed(a.tileOrder.front()));
    renderer.setSampleBatching(sampleBatchingNamed(a.sampleBatching.front()));
    renderer.setRaySegments(a.raySegments.front());
    renderer.setBlockShape(blockShapeNamed(a.blockShape.front()));
    renderer.setPieceRound(a.pieceRound.front());
    renderer.setDependentLaunch(a.dependentLaunch.front() == "on");
    renderer.setSkipPasses(skipPassesNamed(a.skipPasses.front()));
    renderer.setTablePrecision(tablePrecisionNamed(a.tablePrecision.front()));
    json scenesOut = json::array();
    std::vector<float> frame;
    Image8 montage;
    const int cols = int(std::ceil(std::sqrt(double(cams.size()))));
    const int rows = int((cams.size() + std::size_t(cols) - 1) / std::size_t(cols));
    for (const Scene& s : scenes) {
        auto optionsAt = [&](std::size_t c) {
            RenderOptions o;
            o.projection = projectionFromCamera(cams[c], volume.indexToPatient, w, h);
            o.width = w;
            o.height = h;
            o.step = a.step;
            o.ertThreshold = a.ert;
            o.skip = true;
            o.shade = s.shade;
            o.preintegrate = true;
            return o;
        };
        std::vector<std::vector<double>> refs;
        for (std::size_t c = 0; c < cams.size(); ++c) {
            RenderOptions r = optionsAt(c);
            r.step = 0.5f / 16;
            r.float64 = true;
            r.skip = false;
            r.ertThreshold = 1.0f;
            renderer.render(r, s.tf, frame, GpuSampler::Software);
            refs.push_back(rgb8(frame, w, h));
        }
        json variants = json::array();
        // Steps between 2 and 0.5 as fine as the other variants', so the fastest one at or below
        // each of VTK's errors is not one rung finer than it needs to be.
        for (const std::string& rb : a.readBack) {
            renderer.setReadBack(readBackNamed(rb));
            for (float st : {2.0f, 1.5f, 1.25f, 1.0f, 0.75f, 0.5f, 0.25f}) {
                for (bool pre : {false, true}) {
                    // The whole frame and its parts: preparation, kernels, read-back; and apart, what
                    // copying the image out of pinned memory into a vector of its own costs after it.
                    std::vector<double> total, kernel, prepare, readBack, copyOut, totalWithCopy;
                    double sq = 0, n = 0;
                    for (std::size_t c = 0; c < cams.size(); ++c) {
                        RenderOptions o = optionsAt(c);
                        o.step = st;
                        o.preintegrate = pre;
                        // The frame as the server renders it: RGBA8 in host memory (a batch of one).
                        const std::vector<RenderOptions> one{o};
                        const std::vector<const TransferFunction*> tfs{&s.tf};
                        std::vector<std::uint8_t> rgba8;
                        renderer.submitBatch(one, tfs, sampler);  // warm
                        (void)renderer.finishBatchInPlace();
                        for (int k = 0; k < 5; ++k) {
                            GpuFrameTimes t;
                            renderer.submitBatch(one, tfs, sampler);
                            const GpuBatchImages images = renderer.finishBatchInPlace(&t);
                            const auto copyStart = std::chrono::steady_clock::now();
                            rgba8.assign(images.frame(0), images.frame(0) + images.bytesPerFrame);
                            const double copyMs = msSince(copyStart);
                            total.push_back(t.totalMs);
                            kernel.push_back(t.kernelMs);
                            prepare.push_back(t.prepareMs);
                            readBack.push_back(t.readBackMs);
                            copyOut.push_back(copyMs);
                            totalWithCopy.push_back(t.totalMs + copyMs);
                        }
                        frame.resize(rgba8.size());
                        for (std::size_t i = 0; i < frame.size(); ++i) frame[i] = float(rgba8[i]) / 255.0f;
                        const std::vector<double> img = rgb8(frame, w, h);
                        for (std::size_t i = 0; i < img.size(); ++i) {
                            const double d = img[i] - refs[c][i];
                            sq += d * d;
                        }
                        n += double(img.size());
                        if (!a.peerPng.empty() && st == 0.5f && pre && &s == &scenes.front() && rb == a.readBack.front()) {
                            if (montage.pixels.empty()) montage = {cols * w, rows * h, 3, std::vector<std::uint8_t>(std::size_t(cols * w) * std::size_t(rows * h) * 3)};
                            const Image8 im = overBlackRgb8(frame, w, h);
                            const int ox = int(c % std::size_t(cols)) * w, oy = int(c / std::size_t(cols)) * h;
                            for (int y = 0; y < h; ++y)
                                std::copy_n(&im.pixels[std::size_t(y) * w * 3], std::size_t(w) * 3,
                                            &montage.pixels[(std::size_t(oy + y) * std::size_t(cols * w) + std::size_t(ox)) * 3]);
                        }
                    }
                    variants.push_back({{"step", st}, {"preintegrate", pre}, {"readBack", rb},
                                        {"totalMedianMs", quantile(total, 0.5)}, {"totalP95Ms", quantile(total, 0.95)},
                                        {"kernelMedianMs", quantile(kernel, 0.5)},
                                        {"prepareMedianMs", quantile(prepare, 0.5)},
                                        {"readBackMedianMs", quantile(readBack, 0.5)},
                                        {"copyOutMedianMs", quantile(copyOut, 0.5)},
                                        {"totalWithCopyMedianMs", quantile(totalWithCopy, 0.5)}, {"rmse8", std::sqrt(sq / n)}});
                }
            }
        }
        scenesOut.push_back({{"tf", s.tfName}, {"shade", s.shade}, {"variants", variants}});
        progressToStderr(double(scenesOut.size()) / double(scenes.size()), "peer " + s.tfName);
    }
    if (!a.peerPng.empty() && !montage.pixels.empty()) writePng(a.peerPng, montage);
    return json{{"cameras", int(cams.size())}, {"size", {w, h}}, {"sampler", a.sampler},
                {"skipScheme", a.gpuSkip.front()}, {"gradient", a.gradient.front()}, {"tileOrder", a.tileOrder.front()},
                {"sampleBatching", a.sampleBatching.front()}, {"raySegments", a.raySegments.front()},
                {"blockShape", a.blockShape.front()}, {"cullTransparent", a.cullTransparent.front()},
                {"readBack", a.readBack}, {"pieceRound", a.pieceRound.front()},
                {"dependentLaunch", a.dependentLaunch.front()}, {"skipPasses", a.skipPasses.front()},
                {"tablePrecision", a.tablePrecision.front()},
                {"image", "in place (finishBatchInPlace); copyOut and totalWithCopy: a copy into a vector after it"},
                {"frame", "VTK world: voxel (i, j, k) at (i·sx, j·sy, k·sz)"}, {"scenes", scenesOut},
                {"montage", {{"cols", cols}, {"rows", rows}, {"tf", scenes.front().tfName}, {"step", 0.5}, {"preintegrate", true}}}};
}

/// The CUDA orbit: per scene, single frames (kernel time by CUDA events, and request → image in
/// host memory by wall clock), batches of B frames per launch, skipping on against off, and the
/// cost of a TF edit before the next frame.
json benchCuda(const BenchArgs& a, const Volume& volume, const std::vector<Scene>& scenes, IntegrationMode mode,
               int w, int h, const std::array<int, 3>& srcDims) {
    const GpuInventory gpus = listGpuDevices();
    if (gpus.devices.empty()) throw std::runtime_error("--backend cuda: " + gpus.note);
    const GpuSampler sampler = a.sampler == "hardware" ? GpuSampler::Hardware : GpuSampler::Software;
    CudaRenderer renderer(volume, a.device);
    json out;
    out["date"] = utcTimestamp();
    const GpuDevice& gpu = gpus.devices.at(std::size_t(a.device));
    out["machine"] = {{"gpu", gpu.name}, {"multiprocessors", gpu.multiprocessors}, {"cpu", cpuModel()}};
    out["backend"] = "cuda";
    out["sampler"] = a.sampler;
    out["volume"] = {{"path", a.path}, {"id", volume.id}, {"dims", volume.dims}, {"sourceDims", srcDims},
                     {"resampledAlongZ", a.resampleZ > 0}, {"spacing", {volume.spacing.x, volume.spacing.y, volume.spacing.z}}};
    if (!a.cameraJson.empty()) {
        out["peer"] = peerCuda(a, volume, scenes, w, h, renderer, sampler);
        return out;
    }
    out["orbit"] = json::array();
    std::vector<float> frame;
    struct Variant {
        std::string skip, gradient, tiles, batching;
        int segments = 1;
        std::string cull = "on";
        std::string blocks = "tile";
        std::string readBack = "mapped";
        int pieceRound = FrameParams{}.pieceRound;
        std::string dependentLaunch = "off";
        std::string skipPasses = "auto";
        std::string tablePrecision = "float";
        std::string bricks = "8,64";
    };
    // Every combination of the options' values (the first option outermost), then those that
    // apply: a value other than an option's first only where that option acts.
    std::vector<Variant> variants{Variant{}};
    auto vary = [&variants](const auto& values, auto set) {
        std::vector<Variant> more;
        for (const Variant& v : variants)
            for (const auto& x : values) {
                Variant each = v;
                set(each, x);
                more.push_back(each);
            }
        variants = std::move(more);
    };
    vary(a.gpuSkip, [](Variant& v, const std::string& x) { v.skip = x; });
    vary(a.gradient, [](Variant& v, const std::string& x) { v.gradient = x; });
    vary(a.tileOrder, [](Variant& v, const std::string& x) { v.tiles = x; });
    vary(a.sampleBatching, [](Variant& v, const std::string& x) { v.batching = x; });
    vary(a.raySegments, [](Variant& v, int x) { v.segments = x; });
    vary(a.cullTransparent, [](Variant& v, const std::string& x) { v.cull = x; });
    vary(a.blockShape, [](Variant& v, const std::string& x) { v.blocks = x; });
    vary(a.readBack, [](Variant& v, const std::string& x) { v.readBack = x; });
    vary(a.pieceRound, [](Variant& v, int x) { v.pieceRound = x; });
    vary(a.dependentLaunch, [](Variant& v, const std::string& x) { v.dependentLaunch = x; });
    vary(a.skipPasses, [](Variant& v, const std::string& x) { v.skipPasses = x; });
    vary(a.tablePrecision, [](Variant& v, const std::string& x) { v.tablePrecision = x; });
    vary(a.bricks, [](Variant& v, const std::string& x) { v.bricks = x; });
    Variant firsts = variants.front();  // every option's first value
    const auto doesNotApply = [&](const Variant& v) {
        const bool fused = v.skip == "fused";
        // The software sampler always differentiates on the fly.
        if (sampler == GpuSampler::Software && v.gradient != "on-the-fly") return true;
        // Pieces of rays apply to the breadth-first (and runs) integration pass only; rounds, to
        // rays in pieces only; dependent launches and how the skip passes run, to the breadth-first
        // kernels only.
        if (fused && v.segments != a.raySegments.front()) return true;
        if ((fused || v.segments == 1) && v.pieceRound != a.pieceRound.front()) return true;
        if (fused && v.dependentLaunch != a.dependentLaunch.front()) return true;
        if (fused && v.skipPasses != a.skipPasses.front()) return true;
        // Table textures, to the hardware sampler only.
        return sampler != GpuSampler::Hardware && v.tablePrecision != a.tablePrecision.front();
    };
    variants.erase(std::remove_if(variants.begin(), variants.end(), doesNotApply), variants.end());
    if (variants.empty()) {  // the software sampler asked for the gradient volume only
        firsts.gradient = "on-the-fly";
        variants.push_back(firsts);
    }
    for (std::size_t si = 0; si < scenes.size() * variants.size(); ++si) {
        const Scene& s = scenes[si / variants.size()];
        const Variant& variant = variants[si % variants.size()];
        renderer.setSkipScheme(skipSchemeNamed(variant.skip));
        renderer.setGradient(gradientNamed(variant.gradient));
        renderer.setTileOrder(tileOrderNamed(variant.tiles));
        renderer.setSampleBatching(sampleBatchingNamed(variant.batching));
        renderer.setRaySegments(variant.segments);
        renderer.setBlockShape(blockShapeNamed(variant.blocks));
        renderer.setReadBack(readBackNamed(variant.readBack));
        renderer.setPieceRound(variant.pieceRound);
        renderer.setDependentLaunch(variant.dependentLaunch == "on");
        renderer.setSkipPasses(skipPassesNamed(variant.skipPasses));
        renderer.setTablePrecision(tablePrecisionNamed(variant.tablePrecision));
        BenchArgs va = a;  // the variant's render options
        va.cullTransparent = {variant.cull};
        va.bricks = {variant.bricks};
        auto measure = [&](bool skip) {
            BenchArgs b = va;
            b.skip = skip;
            auto view = [&](int v) { return orbitOptions(b, volume, mode, s.shade, 360.0 * v / a.views, w, h); };
            for (int i = 0; i < std::max(1, a.warmup); ++i) renderer.render(view(0), s.tf, frame, sampler);
            std::vector<double> kernel, total, skipPass, readBack, copyOut;
            double taken = 0, skipped = 0;
            for (int v = 0; v < a.views; ++v) {
                GpuFrameTimes t;
                renderer.render(view(v), s.tf, frame, sampler, &t);
                kernel.push_back(t.kernelMs);
                total.push_back(t.totalMs);
                skipPass.push_back(t.skipPassMs);
                readBack.push_back(t.readBackMs);
                copyOut.push_back(t.copyOutMs);
            }
            // The samples, counted in frames of their own, so that the timed frames are the
            // server's, which does not count (the counters' atomics: a pair a warp).
            for (int v = 0; v < a.views; ++v) {
                RenderStats st;
                renderer.render(view(v), s.tf, frame, sampler, nullptr, &st);
                taken += double(st.samplesTaken);
                skipped += double(st.samplesSkipped);
            }
            return json{{"kernelMedianMs", quantile(kernel, 0.5)}, {"kernelP95Ms", quantile(kernel, 0.95)},
                        {"totalMedianMs", quantile(total, 0.5)}, {"totalP95Ms", quantile(total, 0.95)},
                        {"skipPassMedianMs", quantile(skipPass, 0.5)}, {"readBackMedianMs", quantile(readBack, 0.5)},
                        {"copyOutMedianMs", quantile(copyOut, 0.5)}, {"samplesTakenPerFrame", taken / a.views},
                        {"samplesSkippedPerFrame", skipped / a.views}};
        };
        json entry{{"tf", s.tfName}, {"shade", s.shade}, {"mode", a.mode}, {"size", {w, h}}, {"step", a.step},
                   {"ert", a.ert}, {"preintegrate", a.preintegrate}, {"views", a.views},
                   {"skipScheme", variant.skip}, {"gradient", variant.gradient}, {"tileOrder", variant.tiles},
                   {"sampleBatching", variant.batching}, {"raySegments", variant.segments},
                   {"cullTransparent", variant.cull}, {"blockShape", variant.blocks}, {"readBack", variant.readBack},
                   {"pieceRound", variant.pieceRound}, {"dependentLaunch", variant.dependentLaunch},
                   {"skipPasses", variant.skipPasses},
                   {"tablePrecision", variant.tablePrecision}, {"bricks", brickSizesNamed(variant.bricks)}};
        entry["skip"] = measure(true);
        entry["noSkip"] = measure(false);
        entry["skipSpeedup"] = entry["noSkip"]["kernelMedianMs"].get<double>() / entry["skip"]["kernelMedianMs"].get<double>();
        json batches = json::array();
        for (int B : a.batches) {
            if (B < 1 || B > 256) throw std::invalid_argument("--batch sizes must be within 1…256");
            std::vector<std::vector<std::uint8_t>> rgba8;
            // Kernel ms per frame (median) and frames per second of B frames a launch.
            auto timeBatches = [&](bool skip, std::vector<double>& perFrame, std::vector<double>& fps) {
                BenchArgs b = va;
                b.skip = skip;
                for (int rep = 0; rep < std::max(3, a.views / B); ++rep) {
                    std::vector<RenderOptions> frames;
                    for (int k = 0; k < B; ++k)
                        frames.push_back(orbitOptions(b, volume, mode, s.shade, 360.0 * ((rep * B + k) % a.views) / a.views, w, h));
                    GpuFrameTimes t;
                    renderer.renderBatch(frames, s.tf, rgba8, sampler, &t);
                    if (rep == 0) continue;  // warm-up
                    perFrame.push_back(t.kernelMs / B);
                    fps.push_back(1000.0 * B / t.totalMs);
                }
            };
            std::vector<double> perFrame, fps;
            timeBatches(va.skip, perFrame, fps);
            json batch{{"frames", B}, {"kernelPerFrameMedianMs", quantile(perFrame, 0.5)},
                       {"framesPerSecond", quantile(fps, 0.5)}};
            if (a.batchesNoSkip && va.skip) {
                std::vector<double> noSkipPerFrame, noSkipFps;
                timeBatches(false, noSkipPerFrame, noSkipFps);
                batch["noSkipKernelPerFrameMedianMs"] = quantile(noSkipPerFrame, 0.5);
                batch["skipSpeedup"] = quantile(noSkipPerFrame, 0.5) / quantile(perFrame, 0.5);
            }
            batches.push_back(batch);
        }
        entry["batches"] = batches;
        // A TF edit: the next frame's host preparation and uploads, beyond an unchanged frame's.
        {
            const RenderOptions o = orbitOptions(va, volume, mode, s.shade, 0, w, h);
            std::vector<double> edit, same, prepare;
            for (int k = 0; k < 9; ++k) {
                // Scale the most opaque point's opacity and colour together (they stay
                // pre-multiplied); a point of α = 0 would leave the TF unchanged.
                std::vector<TfPoint> pts = s.tf.points();
                TfPoint& p = *std::max_element(pts.begin(), pts.end(),
                                               [](const TfPoint& x, const TfPoint& y) { return x.a < y.a; });
                const double f = k % 2 ? 0.99 : 0.98;
                p.a *= f;
                p.r *= f;
                p.g *= f;
                p.b *= f;
                const TransferFunction edited(pts, s.tf.unitDistance(), s.tf.name());
                GpuFrameTimes t1, t2;
                renderer.render(o, edited, frame, sampler, &t1);
                renderer.render(o, edited, frame, sampler, &t2);
                edit.push_back(t1.totalMs - t1.kernelMs);
                same.push_back(t2.totalMs - t2.kernelMs);
                prepare.push_back(t1.prepareMs);
            }
            // The edit's cost before the next frame: what an edited frame spends outside its kernel
            // beyond an unchanged one (tables, classification, texture copies, uploads).
            entry["tfEditMs"] = quantile(edit, 0.5) - quantile(same, 0.5);
            entry["tfEditPrepareMs"] = quantile(prepare, 0.5);
        }
        out["orbit"].push_back(entry);
        progressToStderr(double(si + 1) / double(scenes.size() * variants.size()),
                         "CUDA " + s.tfName + (s.shade ? " shaded" : "") + " " + variant.skip + " " + variant.gradient +
                             " " + variant.tiles + " cull " + variant.cull + " blocks " + variant.blocks);
    }
    if (a.sweep) out["sweep"] = sweepCuda(a, volume, scenes, mode, renderer);
    return out;
}

}  // namespace

Command addBenchCommand(CLI::App& app) {
    auto* cmd = app.add_subcommand(
        "bench",
        "Time frames over an orbit of views and write JSON (median, p95, samples taken and skipped). "
        "--sweep also measures run time against error (step, pre-integration, skipping, ERT) against "
        "a converged float64 reference (step/16, cached).");
    auto a = std::make_shared<BenchArgs>();
    cmd->add_option("PATH", a->path, "A DICOM series folder, or a NRRD/NIfTI file")->required();
    cmd->add_option("--series", a->series, "SeriesInstanceUID, when the folder holds several series");
    cmd->add_option("--tf", a->tfs, "Transfer functions: preset names (data/presets, or the TR stand-ins bones, "
                                    "internal, muscle, native) or files")->capture_default_str();
    cmd->add_option("--size", a->size, "Image size WxH")->capture_default_str();
    cmd->add_option("--views", a->views, "Views in the orbit (azimuth steps of 360/N degrees)")->capture_default_str();
    cmd->add_option("--elevation", a->elevation, "Elevation of the orbit, degrees")->capture_default_str();
    cmd->add_option("--mode", a->mode, "composite | mip | minip | average")->capture_default_str();
    cmd->add_option("--step", a->step, "Sample distance, voxels")->capture_default_str();
    cmd->add_option("--ert", a->ert, "Early ray termination threshold (1: off)")->capture_default_str();
    cmd->add_flag("--skip,!--no-skip", a->skip, "Empty-space skipping [default: on]");
    cmd->add_flag("--shade,!--no-shade", a->shade, "Shading [default: on]");
    cmd->add_flag("--both-shading", a->bothShading, "Run every TF shaded and unshaded");
    cmd->add_flag("--preintegrate,!--no-preintegrate", a->preintegrate, "Pre-integration [default: on]");
    cmd->add_option("--resample-z", a->resampleZ, "Resample the volume along z to this many slices first (trilinear)");
    cmd->add_option("--threads", a->threads, "CPU threads (0: all cores)");
    cmd->add_option("--warmup", a->warmup, "Untimed frames before the orbit")->capture_default_str();
    cmd->add_option("--backend", a->backend, "cpu | cuda")->capture_default_str();
    cmd->add_option("--sampler", a->sampler, "CUDA sampler: software | hardware")->capture_default_str();
    cmd->add_option("--device", a->device, "CUDA device index")->capture_default_str();
    cmd->add_option("--batch", a->batches, "CUDA: frames per launch to measure (frames per second per GPU)")
        ->capture_default_str();
    cmd->add_flag("--batches-no-skip", a->batchesNoSkip,
                  "CUDA: also time each batch with skipping off, for the skip speed-up at that batch size");
    cmd->add_option("--gpu-skip", a->gpuSkip, "CUDA skipping schemes to measure: fused, breadth-first (TR §4.2), runs (its passes keeping the gaps)")
        ->capture_default_str();
    cmd->add_option("--gradient", a->gradient,
                    "CUDA hardware sampler's gradients to measure: on-the-fly (6 taps), volume (precomputed)")
        ->capture_default_str();
    cmd->add_option("--tile-order", a->tileOrder, "CUDA tile orders to measure: row-major, centre-first, cost-first, packed-rays")
        ->capture_default_str();
    cmd->add_option("--sample-batching", a->sampleBatching,
                    "CUDA composite samples to measure: single (one at a time), batched (2 or 4 fetches in flight), "
                    "auto (batched with the hardware sampler outside the fused walk, else single)")
        ->capture_default_str();
    cmd->add_option("--ray-segments", a->raySegments,
                    "CUDA breadth-first integration: pieces per ray to measure, 1, 2, 4, 8 (0: by the launch: up to "
                    "one 512² frame's rays 4 where its TF ends rays soon and 8 where not, 2 up to three's, 1 for more)")
        ->capture_default_str();
    cmd->add_option("--block-shape", a->blockShape,
                    "CUDA ray kernels' blocks to measure: tile (an 8x8 tile a block), warp (one warp a block)")
        ->capture_default_str();
    cmd->add_option("--read-back", a->readBack,
                    "CUDA: how images reach host memory, to measure: copy (read back after the launch), mapped "
                    "(the kernels write pinned host memory)")
        ->capture_default_str();
    cmd->add_option("--piece-round", a->pieceRound,
                    "CUDA rays in pieces: samples a piece integrates between looks at the pieces in front of it, "
                    "stopping once one has terminated, to measure (0: none, each piece to its own end)")
        ->capture_default_str();
    cmd->add_option("--dependent-launch", a->dependentLaunch,
                    "CUDA breadth-first kernels, each started while the one before it ends (Hopper's programmatic "
                    "dependent launch), to measure: off, on (on: the skip passes' time is not measured)")
        ->capture_default_str();
    cmd->add_option("--skip-passes", a->skipPasses,
                    "CUDA breadth-first (and runs) skip passes to measure: auto (by the launch's pieces), per-level "
                    "(the TR's, a kernel a pyramid level), one-kernel (every level in one kernel), in-integration "
                    "(run by the integration kernel itself; the passes' time is then not measured)")
        ->capture_default_str();
    cmd->add_option("--table-precision", a->tablePrecision,
                    "CUDA hardware sampler's TF table textures to measure: float, half (half floats)")
        ->capture_default_str();
    cmd->add_option("--bricks", a->bricks,
                    "The skip pyramid's brick sizes, voxels, fine to coarse, to measure: e.g. 8,64 4,16,64 (CUDA: "
                    "each is measured; CPU: the first)")
        ->capture_default_str();
    cmd->add_option("--cull-transparent", a->cullTransparent,
                    "Classify samples where the TF's alpha is 0 without table reads: on, off (CUDA: each is "
                    "measured; CPU: the first)")
        ->capture_default_str();
    cmd->add_option("--camera-json", a->cameraJson,
                    "CUDA peer run: render VTK's cameras (vtk_gpu_bench.py JSON) in VTK's world frame, against "
                    "our converged render, instead of the orbit");
    cmd->add_option("--peer-png", a->peerPng, "With --camera-json: a PNG montage of our step-0.5 frames of the first TF");
    cmd->add_option("--json", a->json, "Write the results here (default: stdout)");
    cmd->add_flag("--sweep", a->sweep, "Also measure run time against error");
    cmd->add_option("--sweep-views", a->sweepViews, "Views of the sweep (few: each needs a converged reference)")
        ->capture_default_str();
    cmd->add_option("--sweep-size", a->sweepSize, "Image size of the sweep")->capture_default_str();
    cmd->add_option("--cache", a->cache, "Folder for the cached converged references")->capture_default_str();
    return {cmd, [a]() {
        if (a->backend != "cpu" && a->backend != "cuda") throw std::invalid_argument("--backend must be cpu or cuda");
        if (a->sampler != "software" && a->sampler != "hardware")
            throw std::invalid_argument("--sampler must be software or hardware");
        const auto [w, h] = parseImageSize(a->size, "--size");
        if (a->views < 1 || a->views > 3600) throw std::invalid_argument("--views must be within 1…3600");
        requireNames(a->gpuSkip, kSkipSchemeNames, "--gpu-skip");
        requireNames(a->gradient, kGradientNames, "--gradient");
        requireNames(a->tileOrder, kTileOrderNames, "--tile-order");
        requireNames(a->sampleBatching, kSampleBatchingNames, "--sample-batching");
        requireNames(a->cullTransparent, kOnOffNames, "--cull-transparent");
        requireNames(a->blockShape, kBlockShapeNames, "--block-shape");
        requireNames(a->readBack, kReadBackNames, "--read-back");
        requireNames(a->dependentLaunch, kOnOffNames, "--dependent-launch");
        requireNames(a->skipPasses, kSkipPassesNames, "--skip-passes");
        requireNames(a->tablePrecision, kTablePrecisionNames, "--table-precision");
        for (const std::string& b : a->bricks) {
            RenderOptions o;
            o.width = o.height = 1;
            o.brickSizes = brickSizesNamed(b);
            try {
                validateRenderOptions(o);  // the sizes' own rules, before the volume loads
            } catch (const std::invalid_argument& e) {
                throw std::invalid_argument("--bricks " + b + ": " + e.what());
            }
        }
        for (const int pr : a->pieceRound)
            if (!validPieceRound(pr))
                throw std::invalid_argument("--piece-round takes 0 … 4096 samples, not " + std::to_string(pr));
        for (const int r : a->raySegments)
            if (!validRaySegments(r))
                throw std::invalid_argument("--ray-segments takes 0, 1, 2, 4 or 8, not " + std::to_string(r));
        if (!a->cameraJson.empty() && a->backend != "cuda")
            throw std::invalid_argument("--camera-json needs --backend cuda");
        const IntegrationMode mode = parseMode(a->mode);
        std::vector<Scene> scenes;
        for (const auto& t : a->tfs) {
            const TransferFunction tf = loadTransferFunction(t);
            if (a->bothShading) {
                scenes.push_back({t, tf, false});
                scenes.push_back({t, tf, true});
            } else {
                scenes.push_back({t, tf, a->shade});
            }
        }

        LoadCallbacks cb{progressToStderr, warningToStderr};
        Volume volume = loadVolume(a->path, a->series, cb);
        const std::array<int, 3> srcDims = volume.dims;
        if (a->resampleZ > 0) {
            progressToStderr(0.0, "resampling along z to " + std::to_string(a->resampleZ) + " slices");
            volume = resampleTrilinear(volume, {volume.dims[0], volume.dims[1], a->resampleZ});
        }
        if (!a->cameraJson.empty()) {
            // VTK's world frame (vtk_gpu_bench.py with --spacing and no origin): no direction, origin 0.
            Mat4d m = Mat4d::identity();
            m.m[0][0] = volume.spacing.x;
            m.m[1][1] = volume.spacing.y;
            m.m[2][2] = volume.spacing.z;
            volume.indexToPatient = m;
        }
        if (a->backend == "cuda") {
            const json out = benchCuda(*a, volume, scenes, mode, w, h, srcDims);
            const std::string text = out.dump(2);
            if (a->json.empty()) std::cout << text << std::endl;
            else if (!(std::ofstream(a->json) << text << "\n")) throw std::runtime_error("cannot write " + a->json);
            return 0;
        }
        CpuRenderer renderer(volume, a->threads);
        json out;
        out["date"] = utcTimestamp();
        out["machine"] = {{"cpu", cpuModel()}, {"threads", renderer.threadCount()},
                          {"hardwareThreads", std::thread::hardware_concurrency()}};
        out["backend"] = "cpu";
        out["volume"] = {{"path", a->path},
                         {"id", volume.id},
                         {"dims", volume.dims},
                         {"sourceDims", srcDims},
                         {"resampledAlongZ", a->resampleZ > 0},
                         {"spacing", {volume.spacing.x, volume.spacing.y, volume.spacing.z}}};
        out["orbit"] = json::array();

        auto optionsFor = [&](const Scene& s, double az, int width, int height) {
            return orbitOptions(*a, volume, mode, s.shade, az, width, height);
        };

        std::vector<float> frame;
        for (std::size_t si = 0; si < scenes.size(); ++si) {
            const Scene& s = scenes[si];
            for (int i = 0; i < a->warmup; ++i) renderer.render(optionsFor(s, 0, w, h), s.tf, frame);
            std::vector<double> ms;
            double taken = 0, skipped = 0, visible = 0;
            for (int v = 0; v < a->views; ++v) {
                RenderStats st;
                const auto t0 = std::chrono::steady_clock::now();
                renderer.render(optionsFor(s, 360.0 * v / a->views, w, h), s.tf, frame, &st);
                ms.push_back(msSince(t0));
                taken += double(st.samplesTaken);
                skipped += double(st.samplesSkipped);
                visible += double(st.samplesVisible);
                progressToStderr((double(si) + (v + 1.0) / a->views) / double(scenes.size()),
                                 s.tfName + (s.shade ? " shaded" : "") + ": view " + std::to_string(v + 1));
            }
            out["orbit"].push_back({{"tf", s.tfName},
                                    {"shade", s.shade},
                                    {"mode", a->mode},
                                    {"size", {w, h}},
                                    {"step", a->step},
                                    {"ert", a->ert},
                                    {"skip", a->skip},
                                    {"cullTransparent", a->cullTransparent.front()},
                                    {"preintegrate", a->preintegrate},
                                    {"views", a->views},
                                    {"medianMs", quantile(ms, 0.5)},
                                    {"p95Ms", quantile(ms, 0.95)},
                                    {"meanMs", std::accumulate(ms.begin(), ms.end(), 0.0) / double(ms.size())},
                                    {"samplesTakenPerFrame", taken / a->views},
                                    {"samplesSkippedPerFrame", skipped / a->views},
                                    // Composite samples of α > 0: the ideal skipper's fetches.
                                    {"samplesVisiblePerFrame", visible / a->views}});
        }

        if (a->sweep) {
            const auto [sw, sh] = parseImageSize(a->sweepSize, "--sweep-size");
            struct Variant {
                std::string name;
                float step, ert;
                bool preintegrate, skip;
            };
            std::vector<Variant> variants;
            for (float st : {2.0f, 1.0f, 0.5f, 0.25f})
                for (bool pre : {false, true}) variants.push_back({"step", st, 0.99f, pre, true});
            variants.push_back({"noskip", 0.5f, 0.99f, true, false});
            for (float e : {0.9f, 0.95f, 1.0f}) variants.push_back({"ert", 0.5f, e, true, true});
            json sweep = json::array();
            for (std::size_t si = 0; si < scenes.size(); ++si) {
                const Scene& s = scenes[si];
                for (int v = 0; v < a->sweepViews; ++v) {
                    const double az = 360.0 * v / a->sweepViews + 15.0;  // off the axes
                    RenderOptions base = optionsFor(s, az, sw, sh);
                    base.step = 0.5f;
                    const std::string key =
                        hashKey(std::string("model ") + kRenderModel + "|" + volume.id + "|" + s.tf.toJson() + "|" +
                                std::to_string(az) + "|" + std::to_string(sw) + "x" + std::to_string(sh) + "|" +
                                a->mode + (base.shade ? "|shaded" : "") + "|" + std::to_string(a->elevation));
                    progressToStderr(double(si) / double(scenes.size()), "converged reference for " + s.tfName + " view " +
                                                                      std::to_string(v + 1) + " (float64, step 1/32)");
                    const std::vector<float> ref = convergedReference(renderer, base, s.tf, key, a->cache);
                    for (const Variant& var : variants) {
                        RenderOptions o = base;
                        o.step = var.step;
                        o.ertThreshold = var.ert;
                        o.preintegrate = var.preintegrate && mode == IntegrationMode::Composite;
                        o.skip = var.skip;
                        renderer.render(o, s.tf, frame);  // warm the tables and caches
                        std::vector<double> ms;
                        for (int r = 0; r < 3; ++r) {
                            const auto t0 = std::chrono::steady_clock::now();
                            renderer.render(o, s.tf, frame);
                            ms.push_back(msSince(t0));
                        }
                        sweep.push_back({{"tf", s.tfName}, {"shade", s.shade}, {"view", v}, {"variant", var.name},
                                         {"step", var.step}, {"ert", var.ert}, {"preintegrate", o.preintegrate},
                                         {"skip", var.skip}, {"medianMs", quantile(ms, 0.5)},
                                         {"rmse", rmse(frame, ref)}, {"size", {sw, sh}}});
                    }
                }
            }
            out["sweep"] = sweep;
        }
        const std::string text = out.dump(2);
        if (a->json.empty()) std::cout << text << std::endl;
        else {
            std::ofstream f(a->json);
            f << text << "\n";
            if (!f) throw std::runtime_error("cannot write " + a->json);
        }
        return 0;
    }};
}

}  // namespace vx::cli
