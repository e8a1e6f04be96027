// vx_stress_random: the long randomized run of the stress suite (issue 4). Renders N scenes of
// stress_scene.h from consecutive seeds, checks every property, and prints a summary (seeds, cases,
// worst errors with their seeds, failures, time) for docs/ACCURACY.md.
//
//   vx_stress_random [--cases N] [--seed FIRST] [--threads T]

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
    for (int i = 1; i + 1 < argc; i += 2) {
        if (!std::strcmp(argv[i], "--cases"))
            cases = std::strtoull(argv[i + 1], nullptr, 10);
        else if (!std::strcmp(argv[i], "--seed"))
            first = std::strtoull(argv[i + 1], nullptr, 10);
        else {
            std::fprintf(stderr, "usage: %s [--cases N] [--seed FIRST]\n", argv[0]);
            return 2;
        }
    }
    const auto start = std::chrono::steady_clock::now();
    Worst f32, f32NoErt, skip, perturb, perturbNoErt;
    std::uint64_t failures = 0, insane = 0, threadMismatch = 0, exceptions = 0, visible = 0,
                  withSteps = 0, samples = 0;
    for (std::uint64_t seed = first; seed < first + cases; ++seed) {
        std::string what = "(scene not built)";
        try {
            const Scene s = makeScene(seed);
            what = s.description;
            const PropertyResult p = checkScene(s);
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
                if (!p.threadsBitExact) {
                    ++threadMismatch;
                    fail = true;
                }
                if (p.perturbation >= 0) {
                    perturb.add(p.perturbation, seed);
                    if (s.options.ertThreshold >= 1.0f) perturbNoErt.add(p.perturbation, seed);
                    if (p.perturbation > perturbationTol(s.options)) fail = true;
                }
                if (fail) {
                    std::printf("FAIL seed %llu: f32 %.3g skip %.3g threads %d nudge %.3g (%s)\n",
                                (unsigned long long)seed, p.f32VsF64, p.skipVsNoSkip,
                                int(p.threadsBitExact), p.perturbation, s.description.c_str());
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
    std::printf("\nvx_stress_random summary\n");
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
    std::printf(
        "  not sane (NaN/Inf/unwritten/range): %llu; thread-count mismatches: %llu; "
        "exceptions: %llu\n",
        (unsigned long long)insane, (unsigned long long)threadMismatch,
        (unsigned long long)exceptions);
    std::printf("  failures: %llu\n", (unsigned long long)failures);
    return failures == 0 ? 0 : 1;
}
