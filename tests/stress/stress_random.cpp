// vx_stress_random: the long randomized run of the stress suite (issue 4). Renders N scenes of
// stress_scene.h from consecutive seeds, checks every property, and prints a summary (seeds, cases,
// worst errors with their seeds, failures, time) for docs/ACCURACY.md.
//
//   vx_stress_random [--cases N] [--seed FIRST] [--backend cpu|cuda]
//
// --backend cuda renders every property on the CUDA backend (software sampler) and adds its float32
// image against the CPU backend's float64 reference; the bit-exactness property is then "a repeated
// render is identical" (a GPU has no thread count to vary). The hardware sampler is checked only
// for what does not depend on interpolation accuracy (sane output, skipping on ≡ off), and its
// distance from the software sampler is reported as a measurement. Exit status 0: no failure; 1:
// some scene failed; 2: bad arguments; 3: the backend cannot run here (no GPU, built without CUDA).
// VOXCAST_STRESS_SKIP_SCHEME=breadth-first selects the CUDA backend's breadth-first skipping,
// VOXCAST_STRESS_SAMPLE_BATCHING=single or batched its composite samples one at a time or in
// batches (default: the renderer's choice).

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <string>

#include "stress_scene.h"
#include "stress_tolerances.h"

namespace {

struct Worst {
    double value = 0.0;
    std::uint64_t seed = 0;
    void add(double v, std::uint64_t s) {
        if (v > value) {
            value = v;
            seed = s;
        }
    }
};

}  // namespace

int main(int argc, char** argv) {
    using namespace vx::stress;
    std::uint64_t first = 1, cases = 2000;
    Backend backend = Backend::Cpu;
    for (int i = 1; i < argc; i += 2) {
        if (i + 1 >= argc) {
            std::fprintf(stderr, "%s: %s needs a value\n", argv[0], argv[i]);
            return 2;
        }
        if (!std::strcmp(argv[i], "--cases")) {
            cases = std::strtoull(argv[i + 1], nullptr, 10);
        } else if (!std::strcmp(argv[i], "--seed")) {
            first = std::strtoull(argv[i + 1], nullptr, 10);
        } else if (!std::strcmp(argv[i], "--backend") && !std::strcmp(argv[i + 1], "cpu")) {
            backend = Backend::Cpu;
        } else if (!std::strcmp(argv[i], "--backend") && !std::strcmp(argv[i + 1], "cuda")) {
            backend = Backend::Cuda;
        } else {
            std::fprintf(stderr, "usage: %s [--cases N] [--seed FIRST] [--backend cpu|cuda]\n",
                         argv[0]);
            return 2;
        }
    }
    if (const std::string why = backendUnavailable(backend); !why.empty()) {
        std::fprintf(stderr, "%s: the %s backend cannot run here: %s\n", argv[0],
                     backendName(backend), why.c_str());
        return 3;
    }
    defaultBackend() = backend;
    std::printf("vx_stress_random: backend %s\n", backendDescription(backend).c_str());
    const auto start = std::chrono::steady_clock::now();
    Worst f32, f32NoErt, skip, perturb, perturbNoErt, gpuCpu, gpuCpuNoErt, gpuCpu64, hwSkip, hwSw;
    std::uint64_t failures = 0, insane = 0, threadMismatch = 0, hwInsane = 0, exceptions = 0,
                  visible = 0, withSteps = 0, samples = 0;
    for (std::uint64_t seed = first; seed < first + cases; ++seed) {
        std::string what = "(scene not built)";
        try {
            const Scene s = makeScene(seed);
            what = s.description;
            const PropertyResult p = checkScene(s, backend);
            samples += p.samples;
            bool fail = false;
            if (!p.sane) {
                ++insane;
                fail = true;
                std::printf("FAIL seed %llu: %s (%s)\n", (unsigned long long)seed,
                            p.saneMessage.c_str(), s.description.c_str());
            } else {
                if (p.meanAlpha > 1e-3) ++visible;
                if (s.tfHasStep) ++withSteps;
                if (p.f32VsF64 >= 0) {
                    f32.add(p.f32VsF64, seed);
                    if (s.options.ertThreshold >= 1.0f) f32NoErt.add(p.f32VsF64, seed);
                    if (p.f32VsF64 > f32Tol(s.options)) fail = true;
                }
                skip.add(p.skipVsNoSkip, seed);
                if (p.skipVsNoSkip > kSkipTol) fail = true;
                if (!p.bitExact) {
                    ++threadMismatch;
                    fail = true;
                }
                if (p.gpuF64VsCpuF64 >= 0) gpuCpu64.add(p.gpuF64VsCpuF64, seed);
                if (p.gpuVsCpuF64 >= 0) {
                    gpuCpu.add(p.gpuVsCpuF64, seed);
                    if (s.options.ertThreshold >= 1.0f) gpuCpuNoErt.add(p.gpuVsCpuF64, seed);
                    if (p.gpuVsCpuF64 > f32Tol(s.options)) fail = true;
                }
                if (!p.hwSane) {
                    ++hwInsane;
                    fail = true;
                    std::printf("FAIL seed %llu: hardware sampler: %s (%s)\n",
                                (unsigned long long)seed, p.hwSaneMessage.c_str(),
                                s.description.c_str());
                }
                if (p.hwVsSw >= 0) hwSw.add(p.hwVsSw, seed);
                if (p.hwSkipVsNoSkip >= 0) {
                    hwSkip.add(p.hwSkipVsNoSkip, seed);
                    if (p.hwSkipVsNoSkip > kSkipTol) fail = true;
                }
                if (p.perturbation >= 0) {
                    perturb.add(p.perturbation, seed);
                    if (s.options.ertThreshold >= 1.0f) perturbNoErt.add(p.perturbation, seed);
                    if (p.perturbation > perturbationTol(s.options)) fail = true;
                }
                if (fail) {
                    std::printf(
                        "FAIL seed %llu: f32 %.3g skip %.3g bit-exact %d nudge %.3g gpu-cpu %.3g "
                        "hw-skip %.3g (%s)\n",
                        (unsigned long long)seed, p.f32VsF64, p.skipVsNoSkip, int(p.bitExact),
                        p.perturbation, p.gpuVsCpuF64, p.hwSkipVsNoSkip, s.description.c_str());
                }
            }
            if (fail) ++failures;
        } catch (const std::exception& e) {
            ++exceptions;
            ++failures;
            std::printf("FAIL seed %llu: exception %s (%s)\n", (unsigned long long)seed, e.what(),
                        what.c_str());
        }
    }
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("\nvx_stress_random summary (backend %s)\n", backendName(backend));
    std::printf("  seeds %llu .. %llu (%llu cases), %.1f s, %.3g samples\n",
                (unsigned long long)first, (unsigned long long)(first + cases - 1),
                (unsigned long long)cases, seconds, double(samples));
    std::printf("  scenes showing something: %llu; with TF steps: %llu\n",
                (unsigned long long)visible, (unsigned long long)withSteps);
    std::printf("  worst |f32 - f64| (no TF steps, ERT off) %.3g (seed %llu), tolerance %.3g\n",
                f32NoErt.value, (unsigned long long)f32NoErt.seed, double(kRandomF32Tol));
    std::printf(
        "  worst |f32 - f64| (no TF steps, any ERT) %.3g (seed %llu), tolerance %.3g + "
        "(1 - ERT)\n",
        f32.value, (unsigned long long)f32.seed, double(kRandomF32Tol));
    std::printf("  worst |skip - no skip|            %.3g (seed %llu), tolerance %.3g\n",
                skip.value, (unsigned long long)skip.seed, double(kSkipTol));
    std::printf("  worst nudge change (ERT off)      %.3g (seed %llu), tolerance 1e-3\n",
                perturbNoErt.value, (unsigned long long)perturbNoErt.seed);
    std::printf(
        "  worst nudge change (any ERT)      %.3g (seed %llu), tolerance 1e-3 + (1 - ERT)\n",
        perturb.value, (unsigned long long)perturb.seed);
    if (backend == Backend::Cuda) {
        std::printf("  worst |GPU f32 - CPU f64| (ERT off) %.3g (seed %llu), tolerance %.3g\n",
                    gpuCpuNoErt.value, (unsigned long long)gpuCpuNoErt.seed, double(kRandomF32Tol));
        std::printf(
            "  worst |GPU f32 - CPU f64| (any ERT) %.3g (seed %llu), tolerance %.3g + (1 - ERT)\n",
            gpuCpu.value, (unsigned long long)gpuCpu.seed, double(kRandomF32Tol));
        std::printf("  worst |GPU f64 - CPU f64| (measured, any scene) %.3g (seed %llu)\n",
                    gpuCpu64.value, (unsigned long long)gpuCpu64.seed);
        std::printf(
            "  hardware sampler: worst |skip - no skip| %.3g (seed %llu), tolerance %.3g; "
            "not sane: %llu\n",
            hwSkip.value, (unsigned long long)hwSkip.seed, double(kSkipTol),
            (unsigned long long)hwInsane);
        std::printf(
            "  hardware sampler: worst |hardware - software| (measured, no bound) %.3g "
            "(seed %llu)\n",
            hwSw.value, (unsigned long long)hwSw.seed);
    }
    std::printf(
        "  not sane (NaN/Inf/unwritten/range): %llu; %s: %llu; "
        "exceptions: %llu\n",
        (unsigned long long)insane,
        backend == Backend::Cuda ? "repeat mismatches" : "thread-count mismatches",
        (unsigned long long)threadMismatch, (unsigned long long)exceptions);
    std::printf("  failures: %llu\n", (unsigned long long)failures);
    return failures == 0 ? 0 : 1;
}
