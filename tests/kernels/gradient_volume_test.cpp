// The CPU gradient volume (kernels/cpu/gradient_volume.h): its sampler's central differences
// against the on-the-fly ones of TrilinearSampler (bit for bit), its data against the exact central
// differences (faces included), and shaded frames with it against frames without it.

#include "gradient_volume.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <random>

#include "render_test_util.h"

namespace vx {
namespace {

// The gradient volume's lanes, interpolated trilinearly in double, against the double on-the-fly
// central differences (clamped taps): equal in exact arithmetic everywhere in the box (the file
// note of gradient_volume.h), so only double rounding remains: 1e-9 of the value span.
double lanesBound(double span) { return 1e-9 * std::max(span, 1.0); }

/// ½·trilinear(D_a) of the gradient volume at p (in the box), double.
Vec3<double> lanesAt(const CpuGradientVolume& gv, const Vec3<double>& p) {
    const int n[3] = {gv.nx, gv.ny, gv.nz};
    int i0[3], i1[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
        i0[a] = std::min(int(p[a]), std::max(n[a] - 2, 0));
        i1[a] = std::min(i0[a] + 1, n[a] - 1);
        f[a] = p[a] - i0[a];
    }
    auto at = [&](int x, int y, int z, int lane) {
        return double(gv.data()[4 * ((std::size_t(z) * gv.ny + y) * gv.nx + x) + lane]);
    };
    Vec3<double> g;
    for (int lane = 0; lane < 3; ++lane) {
        double s = 0;
        for (int k = 0; k < 8; ++k) {
            const int x = k & 1 ? i1[0] : i0[0], y = k & 2 ? i1[1] : i0[1],
                      z = k & 4 ? i1[2] : i0[2];
            const double w =
                (k & 1 ? f[0] : 1 - f[0]) * (k & 2 ? f[1] : 1 - f[1]) * (k & 4 ? f[2] : 1 - f[2]);
            s += w * at(x, y, z, lane);
        }
        g[lane] = 0.5 * s;
    }
    return g;
}

/// A CT-like int16 volume of the given dims: noise over a range of 4095 HU (so every voxel
/// difference is large and random).
Volume noiseVolume(std::array<int, 3> dims, std::uint32_t seed) {
    return test::makeInt16Volume(dims, {0.8, 0.9, 1.7}, [&](int x, int y, int z) {
        return int(std::lround(1023.5 + 2047.5 * test::hashNoise(x, y, z, seed)));
    });
}

void expectSameDifferences(const Volume& v, int points, std::uint32_t seed) {
    const VolumeView<std::int16_t> view = v.view<std::int16_t>();
    const CpuGradientVolume gv(view, nullptr);
    const CpuGradientSampler<float> fast{{view}, gv.data()};
    const TrilinearSampler<std::int16_t, float> onTheFly{view};
    const TrilinearSampler<std::int16_t, double> exact{view};
    const auto range = v.valueRange();
    const double bound = lanesBound(range[1] - range[0]);
    std::mt19937 rng(seed);
    // Inside the box, on its faces and edges (where the six-tap path clamps), and in the first and
    // last cells.
    auto coordinate = [&](int n) {
        const double hi = double(n - 1);
        switch (rng() % 6) {
            case 0:
                return 0.0;
            case 1:
                return hi;
            case 2:
                return std::uniform_real_distribution<double>(0.0, std::min(1.0, hi))(rng);
            case 3:
                return std::uniform_real_distribution<double>(std::max(0.0, hi - 1.0), hi)(rng);
            default:
                return std::uniform_real_distribution<double>(0.0, hi)(rng);
        }
    };
    double worst = 0;
    for (int k = 0; k < points; ++k) {
        const Vec3<float> p(float(coordinate(v.dims[0])), float(coordinate(v.dims[1])),
                            float(coordinate(v.dims[2])));
        const Vec3<float> a = fast.centralDifference(p);
        const Vec3<float> b = onTheFly.centralDifference(p);
        const Vec3<double> e = exact.centralDifference(Vec3<double>(p));
        const Vec3<double> l = lanesAt(gv, Vec3<double>(p));
        for (int c = 0; c < 3; ++c) {
            // The sampler: the on-the-fly float differences bit for bit.
            ASSERT_EQ(a[c], b[c]) << "axis " << c << " at " << p.x << ", " << p.y << ", " << p.z;
            // The data: its interpolated lanes are the central differences, faces included.
            worst = std::max(worst, std::abs(l[c] - e[c]));
            ASSERT_LE(std::abs(l[c] - e[c]), bound)
                << "axis " << c << " at " << p.x << ", " << p.y << ", " << p.z;
        }
        ASSERT_EQ(fast(p), onTheFly(p));  // values are the base sampler's (the same code)
    }
    // The fourth lane holds the voxel value.
    for (std::size_t i = 0; i < v.voxelCount(); ++i)
        ASSERT_EQ(gv.data()[4 * i + 3], view.voxels[i]);
    ::testing::Test::RecordProperty("worstAbsError", std::to_string(worst));
    std::printf("[ gradient volume lanes: worst |error| %.3g, bound %.3g ]\n", worst, bound);
}

TEST(CpuGradientVolume, EqualsTheOnTheFlyCentralDifferences) {
    expectSameDifferences(noiseVolume({23, 17, 19}, 3), 20000, 1);
}

TEST(CpuGradientVolume, EqualsTheOnTheFlyCentralDifferencesOnThinVolumes) {
    // Axes of 1, 2 and 3 voxels: no interior at all, so every point takes the clamped taps.
    for (const std::array<int, 3> dims :
         {std::array<int, 3>{1, 9, 7}, std::array<int, 3>{2, 3, 5}, std::array<int, 3>{6, 1, 2},
          std::array<int, 3>{3, 4, 1}, std::array<int, 3>{1, 1, 1}}) {
        SCOPED_TRACE(testing::Message() << dims[0] << "×" << dims[1] << "×" << dims[2]);
        expectSameDifferences(noiseVolume(dims, 7), 2000, 2);
    }
}

TEST(CpuGradientVolume, ExtremeValuesWithinTheSpanLimit) {
    // A span of exactly 32767 (the limit of fits()): differences reach ±32767 without wrapping.
    EXPECT_TRUE(CpuGradientVolume::fits(-1024, 31743));
    EXPECT_FALSE(CpuGradientVolume::fits(-1024, 31744));
    const Volume v = test::makeInt16Volume({9, 8, 7}, {1, 1, 1}, [](int x, int y, int z) {
        return ((x + y + z) % 2) ? 31743 : -1024;
    });
    expectSameDifferences(v, 5000, 3);
}

// Shaded frames with the gradient volume against frames without it, on the CT-like volume: the
// same samples and, by the sampler's bit-equality above, the same image bit for bit.
TEST(CpuGradientVolume, ShadedFramesMatchTheOnTheFlyGradient) {
    const Volume v = test::makeCtLikeVolume();
    const TransferFunction tf = test::layeredCtTf();
    CpuRenderer r(v, 2);
    for (const bool pre : {false, true}) {
        for (const NamedView& view :
             {NamedView{0, 0, 1}, NamedView{35, 20, 1.4}, NamedView{200, -40, 2}}) {
            RenderOptions o;
            o.width = o.height = 48;
            o.projection = projectionForNamedView(view, v.dims, v.indexToPatient, 48, 48);
            o.shade = true;
            o.preintegrate = pre;
            o.ertThreshold = 1.0f;
            std::vector<float> with, without;
            RenderStats sw, so;
            r.render(o, tf, with, &sw);
            o.gradientVolume = false;
            r.render(o, tf, without, &so);
            std::printf("[ shaded frame, pre %d: max |with - without| %.3g, mean %.3g ]\n",
                        int(pre), double(test::maxAbsDiff(with, without)),
                        test::meanAbsDiff(with, without));
            EXPECT_EQ(test::maxAbsDiff(with, without), 0.0f) << "pre " << pre;
            EXPECT_EQ(sw.samplesTaken, so.samplesTaken);
            EXPECT_GT(test::meanAlpha(with), 0.05);  // the frame shows something
        }
    }
}

TEST(CpuGradientVolume, VolumesBeyondTheSpanRenderWithoutIt) {
    // Values spanning more than 32767: the renderer falls back to the on-the-fly differences, so
    // the frames with and without the option are bit-identical.
    const Volume v = test::makeInt16Volume({20, 18, 16}, {1, 1, 1}, [](int x, int y, int z) {
        return (x * 7 + y * 3 + z) % 11 == 0 ? 32000 : -20000 + 300 * x;
    });
    const TransferFunction tf({{-20000, 0, 0, 0, 0}, {32000, 0.4, 0.4, 0.3, 0.2}});
    CpuRenderer r(v, 2);
    RenderOptions o;
    o.width = o.height = 32;
    o.projection = projectionForNamedView({20, 10, 1}, v.dims, v.indexToPatient, 32, 32);
    o.shade = true;
    std::vector<float> with, without;
    r.render(o, tf, with);
    o.gradientVolume = false;
    r.render(o, tf, without);
    EXPECT_EQ(test::maxAbsDiff(with, without), 0.0f);
}

}  // namespace
}  // namespace vx
