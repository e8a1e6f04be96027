// Measured convergence order of the composite integral on a smooth analytic volume with a
// transfer function that has a step: plain per-sample classification converges to first order in
// the step (a sample either sees the step or not), pre-integration to second order (each segment
// integrates the TF exactly, up to self-attenuation inside it). A pre-integrated table that
// averaged α instead of the extinction −ln(1 − α) would fall back to first order: the segment that
// straddles the step gets the wrong opacity whatever the step. Shaded, the same holds only if a
// segment is shaded where it emits — at its midpoint; shaded at its far end, its colour is lit as
// if it lay Δ/2 deeper, a first-order error.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>

#include "render_test_util.h"

namespace vx {
namespace {

struct Orders {
    double plain = 0, pre = 0;
    double plainErr = 0, preErr = 0;  // at the finest step
};

double rmse(const std::vector<float>& a, const std::vector<float>& b) {
    double s = 0;
    for (std::size_t i = 0; i < a.size(); ++i) s += (double(a[i]) - b[i]) * (double(a[i]) - b[i]);
    return std::sqrt(s / double(a.size()));
}

Orders measureOrders(bool float64, bool shade) {
    // A Gaussian blob, 2000 HU at the centre: the TF's step at 600 HU is a smooth closed surface.
    constexpr int kN = 40;
    const Volume v = test::makeInt16Volume({kN, kN, kN}, {1, 1, 1}, [](int x, int y, int z) {
        const double c = 0.5 * (kN - 1), s = 7.0;
        const double r2 = (x - c) * (x - c) + (y - c) * (y - c) + (z - c) * (z - c);
        return int(std::lround(2000.0 * std::exp(-r2 / (2 * s * s))));
    });
    const TransferFunction tf({{0, 0, 0, 0, 0},
                               {600, 0, 0, 0, 0},
                               {600, 0.08, 0.08, 0.016, 0.0},
                               {2000, 0.6, 0.12, 0.54, 0.3}});
    RenderOptions o;
    o.width = o.height = 48;
    o.projection = projectionForNamedView({25, 15, 1.2}, v.dims, v.indexToPatient, 48, 48);
    o.ertThreshold = 1.0f;
    o.skip = false;
    o.shade = shade;
    o.float64 = true;
    // ~1 HU per entry: bilinear T2D lookups smear the TF's step over one entry, an error floor
    // that does not shrink with the step (at 512 entries it is reached by Δ = 0.25 already).
    o.lut2DSize = 2048;
    CpuRenderer r(v, 2);
    std::vector<float> ref;
    o.preintegrate = true;
    o.step = 1.0f / 64;
    r.render(o, tf, ref);
    o.float64 = float64;
    Orders out;
    for (bool pre : {false, true}) {
        o.preintegrate = pre;
        std::vector<double> err;
        for (float step : {1.0f, 0.5f, 0.25f}) {
            o.step = step;
            std::vector<float> img;
            r.render(o, tf, img);
            err.push_back(rmse(img, ref));
        }
        // Least-squares slope of log(err) against log(step) over the three steps.
        double sx = 0, sy = 0, sxx = 0, sxy = 0;
        for (std::size_t k = 0; k < err.size(); ++k) {
            const double x = std::log(1.0 / double(1 << k)), y = std::log(err[k]);
            sx += x, sy += y, sxx += x * x, sxy += x * y;
        }
        const double n = double(err.size());
        const double slope = (n * sxy - sx * sy) / (n * sxx - sx * sx);
        std::printf("%s %s%s: rmse %.3g %.3g %.3g, order %.2f\n", float64 ? "float64" : "float32",
                    shade ? "shaded " : "", pre ? "pre-integrated" : "plain", err[0], err[1], err[2], slope);
        (pre ? out.pre : out.plain) = slope;
        (pre ? out.preErr : out.plainErr) = err.back();
    }
    return out;
}

/// Plain sampling converges about to first order, pre-integration about to second and is the
/// more accurate at the finest step, in float64 and float32 alike.
void expectOrders(bool shade) {
    const char* what = shade ? "shaded " : "";
    for (bool float64 : {true, false}) {
        const Orders o = measureOrders(float64, shade);
        EXPECT_GT(o.plain, 0.7) << what << "plain sampling should converge about to first order";
        EXPECT_LT(o.plain, 1.4) << what << "plain sampling";
        EXPECT_GT(o.pre, 1.5) << what << "pre-integration should converge about to second order";
        EXPECT_LT(o.preErr, o.plainErr) << what << "pre-integration at the finest step";
    }
}

// Measured: 0.95 and 1.77 (float64 and float32 alike); averaging α in the table gave 0.8.
TEST(Convergence, PlainIsFirstOrderPreintegratedSecondOrder) { expectOrders(false); }

/// Shaded (Blinn–Phong headlight, the gradient by central differences): the lighting varies
/// smoothly over the blob, so shading each pre-integrated segment at its midpoint keeps the second
/// order; at its far end the order falls to about 1 (measured: 1.03 at the far end, 1.81 at the
/// midpoint, float64 and float32 alike).
TEST(Convergence, ShadedPreintegrationStaysSecondOrder) { expectOrders(true); }

}  // namespace
}  // namespace vx
