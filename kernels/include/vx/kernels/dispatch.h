#pragma once
/// @file dispatch.h
/// THE one place that turns a frame's runtime options into template arguments (STYLE.md G4).
///
/// Instantiated combinations, per sampler (one per volume ScalarType):
///
/// | mode             | TF kind               | shading                  | Real          | n |
/// |------------------|-----------------------|--------------------------|---------------|---|
/// | Composite        | Tf1D, TfPreintegrated | NoShading, BlinnPhongHL  | float, double | 8 |
/// | MaximumIntensity | Tf1D                  | NoShading                | float, double | 2 |
/// | MinimumIntensity | Tf1D                  | NoShading                | float, double | 2 |
/// | AverageIntensity | Tf1D                  | NoShading                | float, double | 2 |
///
/// (BlinnPhongHL = BlinnPhongHeadlight.) The sampler is TrilinearSampler<T, Real> for each volume
/// ScalarType T (uint8, int16, uint16, float): 4 × 14 = 56 instantiations per backend.
///
/// 14 kernels per sampler. The scalar modes ignore `preintegrate` and `shade`: their integrated
/// value goes through the 1D table once and is never shaded (DESIGN.md §3).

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
            case IntegrationMode::Composite:
                if (fp.preintegrate) {
                    if (fp.shade) {
                        f(KernelConfig<TfPreintegrated, Composite, BlinnPhongHeadlight, Real>{});
                    } else {
                        f(KernelConfig<TfPreintegrated, Composite, NoShading, Real>{});
                    }
                } else {
                    if (fp.shade) {
                        f(KernelConfig<Tf1D, Composite, BlinnPhongHeadlight, Real>{});
                    } else {
                        f(KernelConfig<Tf1D, Composite, NoShading, Real>{});
                    }
                }
                break;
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
