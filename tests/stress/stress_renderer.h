#pragma once
// The backend seam of the stress suite (issue 5): every case renders through StressRenderer, which
// wraps the CPU backend or the CUDA backend (software sampler: the exact shared trilinear, so the
// tolerances of the suite hold unchanged). The same sources build two GoogleTest binaries:
//
//   vx_stress_test      VX_STRESS_GPU_TEST=0: CpuRenderer, as the suite always was.
//   vx_stress_gpu_test  VX_STRESS_GPU_TEST=1: CudaRenderer (software sampler, device output
//                       poisoned before each frame); every case skips, with a message, where no
//                       GPU is present (VX_STRESS_REQUIRE_BACKEND at the top of each case).
//
// vx_stress_random chooses at run time (--backend cpu|cuda); it is built with VX_STRESS_HAS_CUDA=1
// and links vx_backends, whose CudaRenderer throws "built without CUDA" where nvcc was not found.
//
// The hardware sampler (texture unit, 8-bit filter weights) is left out of every case whose bound
// is about interpolation accuracy (hand oracles, float32 vs float64, continuity): those bounds were
// set for exact trilinear and none has been measured for it on these scenes (tests/gpu bounds it on
// CT-like data). The random-scene check (stress_scene.h) runs it only for the properties whose
// bounds do not depend on the sampler: a sane, fully written image and skipping on ≡ off (1/255).

#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "vx/kernels/cpu_renderer.h"

#ifndef VX_STRESS_GPU_TEST
#define VX_STRESS_GPU_TEST 0
#endif
#ifndef VX_STRESS_HAS_CUDA
#define VX_STRESS_HAS_CUDA VX_STRESS_GPU_TEST
#endif

#if VX_STRESS_HAS_CUDA
#include "vx/kernels/cuda_renderer.h"
#include "vx/kernels/gpu_devices.h"
#endif

namespace vx::stress {

enum class Backend { Cpu, Cuda };

inline const char* backendName(Backend b) { return b == Backend::Cuda ? "cuda" : "cpu"; }

/// The backend StressRenderer uses when none is named: the GoogleTest binary's (fixed at compile
/// time), or what vx_stress_random's --backend set.
inline Backend& defaultBackend() {
    static Backend b = VX_STRESS_GPU_TEST ? Backend::Cuda : Backend::Cpu;
    return b;
}

#if VX_STRESS_HAS_CUDA
/// The CUDA backend's skipping scheme for the suite: VOXCAST_STRESS_SKIP_SCHEME=breadth-first
/// selects the TR's breadth-first passes, =runs the runs scheme, anything else (or unset) the
/// default fused scheme.
inline GpuSkipScheme stressSkipScheme() {
    const char* e = std::getenv("VOXCAST_STRESS_SKIP_SCHEME");
    if (e && !std::strcmp(e, "breadth-first")) return GpuSkipScheme::BreadthFirst;
    if (e && !std::strcmp(e, "runs")) return GpuSkipScheme::Runs;
    return GpuSkipScheme::Fused;
}
/// VOXCAST_STRESS_SAMPLE_BATCHING=single or batched: composite samples one at a time or in
/// batches (SampleBatching); otherwise the CUDA renderer's choice (sampleBatchingFor).
inline std::optional<SampleBatching> stressSampleBatching() {
    const char* e = std::getenv("VOXCAST_STRESS_SAMPLE_BATCHING");
    if (e && !std::strcmp(e, "single")) return SampleBatching::Single;
    if (e && !std::strcmp(e, "batched")) return SampleBatching::Batched;
    return std::nullopt;
}
/// VOXCAST_STRESS_SKIP_PASSES=per-level, one-kernel or in-integration: how the breadth-first
/// (and runs) skip passes run (GpuSkipPasses); otherwise the renderer's choice (skipPassesFor).
inline std::optional<GpuSkipPasses> stressSkipPasses() {
    const char* e = std::getenv("VOXCAST_STRESS_SKIP_PASSES");
    if (e && !std::strcmp(e, "per-level")) return GpuSkipPasses::PerLevel;
    if (e && !std::strcmp(e, "one-kernel")) return GpuSkipPasses::OneKernel;
    if (e && !std::strcmp(e, "in-integration")) return GpuSkipPasses::InIntegration;
    return std::nullopt;
}
#endif

/// A line naming the backend (and, on the GPU, the sampler and skipping scheme) for logs.
inline std::string backendDescription(Backend b) {
    if (b == Backend::Cpu) return "cpu";
#if VX_STRESS_HAS_CUDA
    return std::string("cuda (software sampler; skip scheme ") +
           (stressSkipScheme() == GpuSkipScheme::BreadthFirst ? "breadth-first"
            : stressSkipScheme() == GpuSkipScheme::Runs       ? "runs"
                                                               : "fused") +
           (!stressSkipPasses()                                   ? ""
            : *stressSkipPasses() == GpuSkipPasses::PerLevel      ? "; passes a kernel a level"
            : *stressSkipPasses() == GpuSkipPasses::OneKernel     ? "; passes in one kernel"
                                                                  : "; passes in the integration kernel") +
           (!stressSampleBatching() ? ")" : *stressSampleBatching() == SampleBatching::Single ? "; single samples)" : "; batched samples)");
#else
    return "cuda (not built)";
#endif
}

/// Empty when `b` can render in this process; otherwise why not (no GPU, no driver, built
/// without CUDA). Asked once per process; the first time it succeeds on the GPU it prints the
/// backend and the card, so a log says what ran.
inline std::string backendUnavailable(Backend b) {
    if (b == Backend::Cpu) return {};
#if VX_STRESS_HAS_CUDA
    static const std::string why = [] {
        const GpuInventory inv = listGpuDevices();
        if (inv.devices.empty()) return inv.note.empty() ? std::string("no CUDA device") : inv.note;
        std::printf("[ stress   ] backend %s on GPU 0: %s\n",
                    backendDescription(Backend::Cuda).c_str(), inv.devices.front().name.c_str());
        return std::string();
    }();
    return why;
#else
    return "this binary is built without the CUDA backend";
#endif
}

/// The first line of every rendering case: skips the case, with the reason, where the binary's
/// backend cannot run (the GPU binary on a machine without a GPU). Nothing on the CPU.
#define VX_STRESS_REQUIRE_BACKEND()                                                           \
    do {                                                                                      \
        const std::string vxWhy_ =                                                            \
            ::vx::stress::backendUnavailable(::vx::stress::defaultBackend());                 \
        if (!vxWhy_.empty())                                                                  \
            GTEST_SKIP() << "No GPU to run the stress suite on the CUDA backend: " << vxWhy_; \
    } while (0)

/// One renderer of either backend with CpuRenderer's render() signature.
class StressRenderer {
public:
    /// `threads` is the CPU backend's thread count (ignored by the CUDA backend).
    explicit StressRenderer(const Volume& volume, int threads = 2,
                            Backend backend = defaultBackend())
        : mBackend(backend) {
        if (backend == Backend::Cpu) {
            mCpu = std::make_unique<CpuRenderer>(volume, threads);
            return;
        }
#if VX_STRESS_HAS_CUDA
        mGpu = std::make_unique<CudaRenderer>(volume, 0);
        // Device output filled with NaN before every launch: an unwritten pixel fails imageSane
        // (the host-side poison of renderPoisoned is overwritten by the read-back).
        mGpu->setPoisonOutput(true);
        mGpu->setSkipScheme(stressSkipScheme());
        mGpu->setSampleBatching(stressSampleBatching());
        mGpu->setSkipPasses(stressSkipPasses());
#else
        throw std::runtime_error("the stress suite was built without the CUDA backend");
#endif
    }

    /// As CpuRenderer::render: validates the options (CudaRenderer through the host's
    /// prepareFrameGeometry, before any device work), so invalid options throw
    /// std::invalid_argument on both backends.
    void render(const RenderOptions& o, const TransferFunction& tf, std::vector<float>& rgba,
                RenderStats* stats = nullptr) {
        if (mCpu) {
            mCpu->render(o, tf, rgba, stats);
            return;
        }
#if VX_STRESS_HAS_CUDA
        mGpu->render(o, tf, rgba, mHardware ? GpuSampler::Hardware : GpuSampler::Software, nullptr,
                     stats);
#endif
    }

    /// CUDA backend only: later frames use the hardware (texture-unit) sampler, or again the
    /// software one (the default).
    void setHardwareSampler(bool on) {
        if (on && mBackend != Backend::Cuda)
            throw std::logic_error("the hardware sampler exists on the CUDA backend only");
        mHardware = on;
    }

    Backend backend() const { return mBackend; }

private:
    Backend mBackend;
    bool mHardware = false;
    std::unique_ptr<CpuRenderer> mCpu;
#if VX_STRESS_HAS_CUDA
    std::unique_ptr<CudaRenderer> mGpu;
#endif
};

}  // namespace vx::stress
