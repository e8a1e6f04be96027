#pragma once
/// @file dispatch.h
/// THE one place that turns a frame's runtime options into template arguments (STYLE.md G4).
///
/// Instantiated combinations, per sampler (one per volume ScalarType):
///
/// | mode             | TF kind                                   | shading                 | Real          | n  |
/// |------------------|-------------------------------------------|-------------------------|---------------|----|
/// | Composite        | Tf1D, TfPreintegrated,                    | NoShading, BlinnPhongHL | float, double | 16 |
/// |                  | TfSegmented<Tf1D>, TfSegmented<TfPreint.> |                         |               |    |
/// | MaximumIntensity | Tf1D                                      | NoShading               | float, double | 2  |
/// | MinimumIntensity | Tf1D                                      | NoShading               | float, double | 2  |
/// | AverageIntensity | Tf1D                                      | NoShading               | float, double | 2  |
///
/// (BlinnPhongHL = BlinnPhongHeadlight.) The sampler is TrilinearSampler<T, Real> for each volume
/// ScalarType T (uint8, int16, uint16, float): 4 × 22 = 88 instantiations per backend.
///
/// 22 kernels per sampler. The segmented kinds are chosen when the frame carries a label volume
/// (fp.segments.index); a frame without one takes exactly the kernels it took before. The scalar
/// modes ignore `preintegrate`, `shade` and segments: their integrated value goes through the 1D
/// table once and is never shaded (DESIGN.md §3).

#include "vx/kernels/frame_params.h"
#include "vx/kernels/integrators.h"
#include "vx/kernels/shading.h"

namespace vx {

/// The template arguments of one kernel, carried as a type.
template <class TfT, class ModeT, class ShadeT, class RealT>
struct KernelConfig {
    using Tf = TfT;
    using Mode = ModeT;
    using Shade = ShadeT;
    using Real = RealT;
};

/// Calls `f(KernelConfig<…>{})` for the configuration that `fp` (mode, preintegrate, shade) and
/// `float64` select. `f` is typically a generic lambda that launches renderPixel for that config.
template <class F>
inline void dispatchKernel(const FrameParams& fp, bool float64, F&& f) {
    auto withReal = [&](auto realTag) {
        using Real = decltype(realTag);
        switch (fp.mode) {
            case IntegrationMode::Composite: {
                auto withTf = [&](auto tfTag) {
                    using Tf = decltype(tfTag);
                    if (fp.shade) {
                        f(KernelConfig<Tf, Composite, BlinnPhongHeadlight, Real>{});
                    } else {
                        f(KernelConfig<Tf, Composite, NoShading, Real>{});
                    }
                };
                const bool segmented = fp.segments.index != nullptr;
                if (fp.preintegrate) {
                    if (segmented) {
                        withTf(TfSegmented<TfPreintegrated>{});
                    } else {
                        withTf(TfPreintegrated{});
                    }
                } else {
                    if (segmented) {
                        withTf(TfSegmented<Tf1D>{});
                    } else {
                        withTf(Tf1D{});
                    }
                }
                break;
            }
            case IntegrationMode::MaximumIntensity:
                f(KernelConfig<Tf1D, MaximumIntensity, NoShading, Real>{});
                break;
            case IntegrationMode::MinimumIntensity:
                f(KernelConfig<Tf1D, MinimumIntensity, NoShading, Real>{});
                break;
            case IntegrationMode::AverageIntensity:
                f(KernelConfig<Tf1D, AverageIntensity, NoShading, Real>{});
                break;
        }
    };
    if (float64) {
        withReal(double{});
    } else {
        withReal(float{});
    }
}

}  // namespace vx
