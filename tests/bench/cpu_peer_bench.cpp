// The CPU peer benchmark (issue 3): our CPU backend against VTK's fastest CPU path
// (vtkFixedPointVolumeRayCastMapper) on the same scenes in the same run, both timed as whole frames
// by wall clock, each renderer's error taken against its own converged render so that model
// differences do not count. Needs an X display: run under scripts/with-xvfb.sh (scripts/bench-cpu.sh
// does).
//
// Usage: vx_cpu_peer_bench VOLUME OUT.json [--size N] [--views N] [--error-views N] [--cache DIR]
//
// Timing is interleaved per view (every setting of ours, then every VTK step, view after view), so
// the machine's load moves both renderers' medians alike.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <map>
#include <thread>

#include <nlohmann/json.hpp>

#include "render/vtk_reference.h"
#include "vx/geometry/camera.h"
#include "vx/io/volume_io.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/kernels/render_model.h"

namespace fs = std::filesystem;
using nlohmann::json;
using namespace vx;

namespace {

/// The 1-minute load average (/proc/loadavg; -1 where absent): timings on a shared machine are
/// only comparable within one scene's run, and this says how busy the machine was.
double loadAverage() {
    std::ifstream f("/proc/loadavg");
    double l = -1;
    if (f) f >> l;
    return l;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

/// RMSE of two RGB images in [0, 1] after 8-bit quantisation (what a client sees; VTK's frame is 8-bit).
double rmse8(const test::RgbImage& a, const test::RgbImage& b) {
    double s = 0;
    for (std::size_t i = 0; i < a.rgb.size(); ++i) {
        const double d = std::round(std::clamp(a.rgb[i], 0.f, 1.f) * 255.f) - std::round(std::clamp(b.rgb[i], 0.f, 1.f) * 255.f);
        s += d * d;
    }
    return std::sqrt(s / double(a.rgb.size())) / 255.0;
}

test::RgbImage toRgb(const std::vector<float>& rgba, int w, int h) {
    test::RgbImage im{w, h, std::vector<float>(std::size_t(w) * h * 3)};
    for (std::size_t i = 0; i < std::size_t(w) * h; ++i)
        for (int c = 0; c < 3; ++c) im.rgb[i * 3 + c] = rgba[i * 4 + c];
    return im;
}

bool loadCached(const fs::path& f, test::RgbImage& im) {
    std::ifstream in(f, std::ios::binary);
    if (!in || fs::file_size(f) != im.rgb.size() * sizeof(float)) return false;
    in.read(reinterpret_cast<char*>(im.rgb.data()), static_cast<std::streamsize>(im.rgb.size() * sizeof(float)));
    return bool(in);
}

void saveCached(const fs::path& f, const test::RgbImage& im) {
    fs::create_directories(f.parent_path());
    std::ofstream out(f, std::ios::binary);
    out.write(reinterpret_cast<const char*>(im.rgb.data()), static_cast<std::streamsize>(im.rgb.size() * sizeof(float)));
}

}  // namespace

int main(int argc, char** argv) {
    if (argc < 3) {
        std::fprintf(stderr, "usage: %s VOLUME OUT.json [--size N] [--views N] [--error-views N] [--cache DIR]\n", argv[0]);
        return 2;
    }
    const fs::path volumePath = argv[1], outPath = argv[2];
    int size = 512, views = 8, errorViews = 2;
    fs::path cache = "bench-cache";
    for (int i = 3; i + 1 < argc; i += 2) {
        if (!std::strcmp(argv[i], "--size")) size = std::atoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--views")) views = std::atoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--error-views")) errorViews = std::atoi(argv[i + 1]);
        else if (!std::strcmp(argv[i], "--cache")) cache = argv[i + 1];
        else {
            std::fprintf(stderr, "unknown option %s\n", argv[i]);
            return 2;
        }
    }
    try {
        const Volume vol = loadVolume(volumePath);
        const double voxelMm = std::min({vol.spacing.x, vol.spacing.y, vol.spacing.z});
        CpuRenderer ours(vol);
        test::VtkVolumeRenderer vtk(vol);
        struct Scene {
            std::string name;
            TransferFunction tf;
            bool shade;
        };
        const fs::path presets = fs::path(VX_SHARED_DIR) / "presets";
        std::vector<Scene> scenes;
        for (const char* p : {"bones", "internal"})
            for (bool shade : {false, true})
                scenes.push_back({std::string(p) + (shade ? "_shaded" : ""), TransferFunction::load(presets / (std::string(p) + ".json")), shade});
        // Our settings (step in voxels, pre-integrated or not) and VTK's sample distances (the same
        // multiples of the finest voxel spacing, mm). The converged renders use 1/16 of the finest.
        // The equal-error figure takes our cheapest setting at or below VTK's error, so plain
        // sampling runs on a ladder finer than powers of 2 (with a 2× ladder the chosen setting can
        // cost up to twice what the error requires); pre-integration on most of it too (since its
        // segments are shaded at their midpoint it is the more accurate of the two on Bones shaded
        // at coarse steps, PERF_NOTES.md §1).
        struct Setting {
            float step;
            bool pre;
        };
        std::vector<Setting> ourSettings;
        for (float st : {4.0f, 3.0f, 2.0f, 1.5f, 1.0f, 0.75f, 0.5f, 0.35f}) ourSettings.push_back({st, true});
        for (float st : {4.0f, 3.0f, 2.5f, 2.0f, 1.5f, 1.25f, 1.0f, 0.75f, 0.5f, 0.35f, 0.25f})
            ourSettings.push_back({st, false});
        const std::vector<double> vtkSteps = {2.0, 1.0, 0.5, 0.25};
        json out;
        out["volume"] = {{"path", volumePath.string()}, {"dims", vol.dims}, {"spacing", {vol.spacing.x, vol.spacing.y, vol.spacing.z}}};
        out["size"] = size;
        out["views"] = views;
        out["errorViews"] = errorViews;
        out["threads"] = ours.threadCount();
        out["scenes"] = json::array();
        for (const Scene& sc : scenes) {
            json js{{"name", sc.name}, {"ours", json::array()}, {"vtk", json::array()}, {"loadAverageAtStart", loadAverage()}};
            auto cameraFor = [&](int v, int n) {
                return cameraForNamedView({360.0 * v / n + 15.0, 0.0, 1.0}, vol.dims, vol.indexToPatient, size, size);
            };
            auto oursOptions = [&](const CameraParams& cam, float step, bool pre) {
                RenderOptions o;
                o.projection = projectionFromCamera(cam, vol.indexToPatient, size, size);
                o.width = o.height = size;
                o.step = step;
                o.shade = sc.shade;
                o.preintegrate = pre;
                return o;
            };
            auto vtkScene = [&](const CameraParams& cam, double stepVoxels) {
                test::VtkScene s;
                s.camera = cam;
                s.width = s.height = size;
                s.tf = &sc.tf;
                s.shade = sc.shade;
                s.mapper = test::VtkMapper::FixedPoint;
                s.sampleDistanceMm = stepVoxels * voxelMm;
                return s;
            };
            double vtkRefStep = 0.25 / 16;
            // How each renderer converges: RMSE between renders at step s and s/2, from the finest
            // sweep step down to 1/16 of it (view 0 of the error views). A renderer whose differences
            // stop shrinking has reached its own precision floor.
            {
                const CameraParams cam = cameraFor(0, errorViews);
                json conv = json::array();
                test::RgbImage prevOurs, prevVtk;
                for (int k = 0; k <= 4; ++k) {
                    const double st = 0.25 / double(1 << k);
                    RenderOptions o = oursOptions(cam, float(st), true);
                    o.float64 = true;
                    o.ertThreshold = 1.0f;
                    std::vector<float> rgba;
                    ours.render(o, sc.tf, rgba);
                    const test::RgbImage a = toRgb(rgba, size, size);
                    const test::RgbImage b = vtk.render(vtkScene(cam, st));
                    if (k > 0)
                        conv.push_back({{"step", st}, {"oursRmseToPrevious", rmse8(a, prevOurs)},
                                        {"vtkRmseToPrevious", rmse8(b, prevVtk)}});
                    prevOurs = a;
                    prevVtk = b;
                }
                js["convergence"] = conv;
                // VTK's fixed-point mapper quantises the corrected opacity of a step to 15 bits, so its
                // renders drift apart again as the step shrinks; its converged render is the finer one
                // of the pair that differs least, not the finest.
                double best = 1e9;
                for (const auto& c : conv)
                    if (c["vtkRmseToPrevious"].get<double>() < best) {
                        best = c["vtkRmseToPrevious"].get<double>();
                        vtkRefStep = c["step"].get<double>();
                    }
                js["vtkReferenceStepVoxels"] = vtkRefStep;
                std::fprintf(stderr, "convergence %s: %s\n", sc.name.c_str(), conv.dump().c_str());
            }
            // Converged references (cached): ours float64 at the finest step / 16 without termination
            // (skipping stays on: it never moves a sample); VTK's at the step chosen above.
            std::vector<test::RgbImage> oursRef, vtkRef;
            for (int v = 0; v < errorViews; ++v) {
                const CameraParams cam = cameraFor(v, errorViews);
                const std::string key = vol.id + "_" + sc.name + "_vtk" + std::to_string(vtkRefStep) + "_" + std::to_string(size) + "_" + std::to_string(v) + "of" + std::to_string(errorViews);
                // Ours under the model that rendered it (render_model.h); VTK's does not change with it.
                const fs::path oursFile = cache / (std::string("ours_m") + kRenderModel + "_" + key + ".f32");
                test::RgbImage a{size, size, std::vector<float>(std::size_t(size) * size * 3)};
                if (!loadCached(oursFile, a)) {
                    std::fprintf(stderr, "converged reference (ours) %s view %d...\n", sc.name.c_str(), v);
                    RenderOptions o = oursOptions(cam, 0.25f / 16, true);
                    o.float64 = true;
                    o.ertThreshold = 1.0f;
                    std::vector<float> rgba;
                    ours.render(o, sc.tf, rgba);
                    a = toRgb(rgba, size, size);
                    saveCached(oursFile, a);
                }
                oursRef.push_back(a);
                test::RgbImage b = a;
                if (!loadCached(cache / ("vtk_" + key + ".f32"), b)) {
                    std::fprintf(stderr, "converged reference (VTK) %s view %d...\n", sc.name.c_str(), v);
                    b = vtk.render(vtkScene(cam, vtkRefStep));
                    saveCached(cache / ("vtk_" + key + ".f32"), b);
                }
                vtkRef.push_back(b);
                // A converged render that is black cannot be matched by anyone: say so in the JSON.
                double meanA = 0, meanB = 0;
                for (float x : a.rgb) meanA += x;
                for (float x : b.rgb) meanB += x;
                js["oursReferenceMeanRgb"] = meanA / double(a.rgb.size());
                js["vtkReferenceMeanRgb"] = meanB / double(b.rgb.size());
            }
            // Timing, interleaved: each view renders every one of our settings and then every VTK
            // step, view after view, so a change in the machine's load between the first view and
            // the last moves both renderers' medians alike (timed one renderer after the other, a
            // scene's two halves ran minutes apart). One warm-up frame of each setting first.
            // Besides the wall clock, each frame's process CPU time (all threads): on a loaded machine
            // (this one is shared), wall time depends on what else runs at that moment, CPU time far
            // less; a renderer's CPU time over its thread count is its wall time on an idle machine
            // at perfect parallel efficiency.
            std::vector<std::vector<double>> oursMs(ourSettings.size()), vtkMs(vtkSteps.size());
            std::vector<std::vector<double>> oursCpuMs(ourSettings.size()), vtkCpuMs(vtkSteps.size());
            {
                std::vector<float> rgba;
                for (const Setting& setting : ourSettings)
                    ours.render(oursOptions(cameraFor(0, views), setting.step, setting.pre), sc.tf, rgba);
                for (double step : vtkSteps) vtk.render(vtkScene(cameraFor(0, views), step));  // gradients, tables
                for (int v = 0; v < views; ++v) {
                    for (std::size_t i = 0; i < ourSettings.size(); ++i) {
                        const RenderOptions o = oursOptions(cameraFor(v, views), ourSettings[i].step, ourSettings[i].pre);
                        const double c0 = test::processCpuMs();
                        const auto t0 = std::chrono::steady_clock::now();
                        ours.render(o, sc.tf, rgba);
                        oursMs[i].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
                        oursCpuMs[i].push_back(test::processCpuMs() - c0);
                    }
                    for (std::size_t k = 0; k < vtkSteps.size(); ++k) {
                        double t = 0, c = 0;
                        vtk.render(vtkScene(cameraFor(v, views), vtkSteps[k]), &t, &c);
                        vtkMs[k].push_back(t);
                        vtkCpuMs[k].push_back(c);
                    }
                }
            }
            for (std::size_t i = 0; i < ourSettings.size(); ++i) {
                const float step = ourSettings[i].step;
                const bool pre = ourSettings[i].pre;
                std::vector<double> err;
                std::vector<float> rgba;
                for (int v = 0; v < errorViews; ++v) {
                    ours.render(oursOptions(cameraFor(v, errorViews), step, pre), sc.tf, rgba);
                    err.push_back(rmse8(toRgb(rgba, size, size), oursRef[v]));
                }
                js["ours"].push_back({{"step", step}, {"preintegrate", pre}, {"medianMs", median(oursMs[i])},
                                      {"minMs", *std::min_element(oursMs[i].begin(), oursMs[i].end())}, {"medianCpuMs", median(oursCpuMs[i])},
                                      {"rmse", median(err)}});
                std::fprintf(stderr, "ours %s step %.2f%s: %.1f ms (CPU %.1f ms), rmse %.5f\n", sc.name.c_str(), step,
                             pre ? " pre" : "", median(oursMs[i]), median(oursCpuMs[i]), median(err));
            }
            for (std::size_t k = 0; k < vtkSteps.size(); ++k) {
                const double step = vtkSteps[k];
                std::vector<double> err;
                for (int v = 0; v < errorViews; ++v) err.push_back(rmse8(vtk.render(vtkScene(cameraFor(v, errorViews), step)), vtkRef[v]));
                js["vtk"].push_back({{"stepVoxels", step}, {"sampleDistanceMm", step * voxelMm}, {"medianMs", median(vtkMs[k])},
                                     {"minMs", *std::min_element(vtkMs[k].begin(), vtkMs[k].end())}, {"medianCpuMs", median(vtkCpuMs[k])},
                                     {"rmse", median(err)}});
                std::fprintf(stderr, "vtk  %s step %.2f: %.1f ms (CPU %.1f ms), rmse %.5f\n", sc.name.c_str(), step, median(vtkMs[k]),
                             median(vtkCpuMs[k]), median(err));
            }
            // Speed-up at equal or lower error: for each VTK setting, our fastest setting whose error
            // is no larger, by the median of `key` (wall time; CPU time per frame, see above);
            // VTK's time goes out as `vtkKey`.
            auto equalError = [&](const char* key, const char* vtkKey) {
                json cmp = json::array();
                for (const auto& v : js["vtk"]) {
                    double best = -1;
                    json bestCfg;
                    for (const auto& o : js["ours"])
                        if (o["rmse"].get<double>() <= v["rmse"].get<double>() && (best < 0 || o[key].get<double>() < best)) {
                            best = o[key].get<double>();
                            bestCfg = o;
                        }
                    cmp.push_back({{"vtkStepVoxels", v["stepVoxels"]}, {vtkKey, v[key]}, {"vtkRmse", v["rmse"]},
                                   {"oursAtEqualOrLowerError", bestCfg},
                                   {"speedup", best > 0 ? v[key].get<double>() / best : 0.0}});
                }
                return cmp;
            };
            js["equalError"] = equalError("medianMs", "vtkMs");
            js["equalErrorCpuTime"] = equalError("medianCpuMs", "vtkCpuMs");
            js["loadAverageAtEnd"] = loadAverage();
            out["scenes"].push_back(js);
        }
        std::ofstream f(outPath);
        f << out.dump(2) << "\n";
        return f ? 0 : 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "vx_cpu_peer_bench: %s\n", e.what());
        return 1;
    }
}
