// Culling transparent values (RenderOptions::cullTransparentValues, FrameParams::transparentBelow /
// transparentAbove): a sample, or a pre-integrated segment, whose values lie where the TF's α is 0
// is classified transparent without reading the tables. The claim is exactness: every table entry
// such a lookup would interpolate is 0, so classification, and so every image, keeps its bits.
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "render_test_util.h"
#include "vx/kernels/integrators.h"

namespace vx {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

TEST(TransferFunction, ZeroOpacityBounds) {
    // α = 0 below −200 (the point before the first visible one) and nowhere above.
    auto b = test::layeredCtTf().zeroOpacityBounds();
    EXPECT_EQ(b[0], -200.0);
    EXPECT_EQ(b[1], kInf);
    // A band: zero below 100 and above 400, steps at both ends (two points at one x).
    b = TransferFunction({{0, 0, 0, 0, 0}, {100, 0, 0, 0, 0}, {100, 0.5, 0.5, 0.5, 0.5}, {400, 0.5, 0.5, 0.5, 0.5},
                          {400, 0, 0, 0, 0}, {900, 0, 0, 0, 0}})
            .zeroOpacityBounds();
    EXPECT_EQ(b[0], 100.0);
    EXPECT_EQ(b[1], 400.0);
    // Visible at both ends (constant outside them): no zero range.
    b = test::constantTf(0.1).zeroOpacityBounds();
    EXPECT_EQ(b[0], -kInf);
    EXPECT_EQ(b[1], kInf);
    // Transparent everywhere.
    b = TransferFunction().zeroOpacityBounds();
    EXPECT_EQ(b[0], kInf);
    EXPECT_EQ(b[1], -kInf);
    // Zero only at an interior point is no range (α > 0 on both sides of it).
    b = TransferFunction({{0, 0.2, 0.1, 0.1, 0.1}, {50, 0, 0, 0, 0}, {100, 0.2, 0.1, 0.1, 0.1}}).zeroOpacityBounds();
    EXPECT_EQ(b[0], -kInf);
    EXPECT_EQ(b[1], kInf);
    // The stand-in presets, where present: Bones is 0 up to its first point below 151 HU.
    if (std::filesystem::exists(test::presetPath("bones"))) {
        b = TransferFunction::load(test::presetPath("bones")).zeroOpacityBounds();
        EXPECT_LE(b[0], 151.0);
        EXPECT_GT(b[0], 0.0);
    }
}

/// The TFs the classification test sweeps: the tests' layered CT TF, bands with steps and
/// ramps, a spike narrower than a table entry, visible ends, α = 0 everywhere, and the stand-in
/// presets where shared/ is present.
std::vector<TransferFunction> sweptTfs() {
    std::vector<TransferFunction> tfs{
        test::layeredCtTf(),
        TransferFunction({{-1000, 0, 0, 0, 0}, {100, 0, 0, 0, 0}, {100, 0.5, 0.4, 0.3, 0.2}, {400, 0.5, 0.4, 0.3, 0.2},
                          {400, 0, 0, 0, 0}, {3000, 0, 0, 0, 0}}),
        TransferFunction({{-300, 0, 0, 0, 0}, {-250, 0.3, 0.2, 0.2, 0.2}, {-249, 0, 0, 0, 0}}),  // a spike
        TransferFunction({{-1024, 0.2, 0.1, 0.1, 0.1}, {0, 0, 0, 0, 0}, {500, 0, 0, 0, 0}, {3071, 0.9, 0.9, 0.9, 0.9}}),
        test::constantTf(0.05),
        TransferFunction(),
    };
    for (TransferFunction& tf : test::presentPresets()) tfs.push_back(std::move(tf));
    return tfs;
}

template <class Real>
bool sameBits(const Vec4<Real>& a, const Vec4<Real>& b) {
    return std::memcmp(&a, &b, sizeof a) == 0;
}

/// Classification with culling equals classification without, bit for bit, over a dense set of
/// values and value pairs (the thresholds and their neighbours included), with the production
/// table sizes and with coarse tables (where one entry is wide and the margin matters), in float
/// and double; and culling does happen wherever the TF has a zero range.
TEST(TransparentValues, ClassificationKeepsItsBitsWhereTheTablesAreZero) {
    const double volumeLo = -1024.0, volumeHi = 3071.0;  // a CT's range
    for (const TransferFunction& tf : sweptTfs()) {
        for (const auto& [n1, n2] : {std::pair{4096, 512}, std::pair{16, 8}}) {
            const double lo = std::min(tf.xMin(), volumeLo), hi = std::max(tf.xMax(), volumeHi);
            const TfLut1D lut1 = buildLut1D(tf, lo, hi, n1);
            const TfLut2D lut2 = buildLut2D(tf, lo, hi, n2);
            for (const bool pre : {false, true}) {
                FrameParams plain;
                plain.mode = IntegrationMode::Composite;
                plain.preintegrate = pre;
                plain.tf1d = lut1.view();
                if (pre) plain.tf2d = lut2.view();
                FrameParams culled = plain;
                RenderOptions o;
                setTransparentValues(culled, tf, o);
                const auto bounds = tf.zeroOpacityBounds();
                if (std::isfinite(bounds[0]) || std::isfinite(bounds[1])) {
                    EXPECT_TRUE(culled.transparentBelow > plain.transparentBelow ||
                                culled.transparentAbove < plain.transparentAbove)
                        << tf.name() << ": a zero range and no culling";
                }
                // Values: a grid over the range and beyond, and the thresholds ± a few ulps and ± parts of an entry.
                std::vector<double> values;
                for (int k = 0; k <= 300; ++k) values.push_back(lo - 50 + (hi - lo + 100) * k / 300.0);
                for (const float t : {culled.transparentBelow, culled.transparentAbove}) {
                    if (!std::isfinite(t)) continue;
                    for (const double d : {-3.0, -1.0, -0.5, -0.01, 0.0, 0.01, 0.5, 1.0, 3.0})
                        values.push_back(double(t) + d / plain.tf1d.scale);
                    float u = t;
                    for (int k = 0; k < 3; ++k) u = std::nextafter(u, -INFINITY);
                    for (int k = 0; k < 7; ++k, u = std::nextafter(u, INFINITY)) values.push_back(double(u));
                }
                for (const double b : bounds)
                    if (std::isfinite(b))
                        for (const double d : {-2.0, -1.0, 0.0, 1.0, 2.0}) values.push_back(b + d);
                std::size_t culledCount = 0;
                auto check = [&](auto prevIn, auto curIn) {
                    using Real = decltype(prevIn);
                    Vec4<Real> a, b;
                    if (pre) {
                        a = TfPreintegrated::classify(plain, prevIn, curIn);
                        b = TfPreintegrated::classify(culled, prevIn, curIn);
                    } else {
                        a = Tf1D::classify(plain, prevIn, curIn);
                        b = Tf1D::classify(culled, prevIn, curIn);
                    }
                    const bool wasCulled = pre ? (vxMax(prevIn, curIn) < Real(culled.transparentBelow) ||
                                                  vxMin(prevIn, curIn) > Real(culled.transparentAbove))
                                               : (curIn < Real(culled.transparentBelow) ||
                                                  curIn > Real(culled.transparentAbove));
                    culledCount += wasCulled;
                    // Culled or not, the same bits; where culled the table said transparent.
                    EXPECT_TRUE(sameBits(a, b)) << tf.name() << " n " << n1 << "/" << n2 << " pre " << pre << " values "
                                                << double(prevIn) << ", " << double(curIn) << ": " << double(a.w)
                                                << " against " << double(b.w);
                    if (wasCulled) {
                        EXPECT_FALSE(a.w > Real(0));
                    }
                };
                for (const double p : pre ? values : std::vector<double>{0.0})
                    for (const double c : values) {
                        check(float(p), float(c));
                        check(p, c);
                    }
                if (std::isfinite(bounds[0]) || std::isfinite(bounds[1])) {
                    EXPECT_GT(culledCount, 0u) << tf.name();
                }
            }
        }
    }
}

/// The frame tests' TFs: the tests' layered CT TF and every stand-in preset present.
std::vector<TransferFunction> frameTestTfs() {
    std::vector<TransferFunction> tfs = test::presentPresets();
    tfs.insert(tfs.begin(), test::layeredCtTf());
    return tfs;
}

/// The frame tests' options: w × h pixels of the phantom `v` seen from 35°, 20°, jittered where
/// pre-integrated (so that pre-integration's previous sample comes from a jittered grid too).
RenderOptions frameOptions(const Volume& v, int w, int h, bool pre, bool shade, bool float64) {
    RenderOptions o;
    o.width = w;
    o.height = h;
    o.projection = projectionForNamedView({35, 20, 1.2}, v.dims, v.indexToPatient, w, h);
    o.preintegrate = pre;
    o.shade = shade;
    o.float64 = float64;
    o.jitter = pre;
    return o;
}

/// Whole frames on the CPU backend: culling on and off give the same bytes and take the same
/// samples, for plain, pre-integrated and shaded composite, with skipping on and off, float32
/// and float64, on the CT-like phantom (every stand-in preset where present, and the tests' TF).
TEST(TransparentValues, CpuFramesAreBitIdentical) {
    const Volume v = test::makeCtLikeVolume({64, 60, 48});
    CpuRenderer cpu(v, 0);
    for (const TransferFunction& tf : frameTestTfs()) {
        for (const bool pre : {false, true})
            for (const bool shade : {false, true})
                for (const bool skip : {true, false})
                    for (const bool float64 : {false, true}) {
                        RenderOptions o = frameOptions(v, 72, 64, pre, shade, float64);
                        o.skip = skip;
                        std::vector<float> with, without;
                        RenderStats sw, so;
                        cpu.render(o, tf, with, &sw);
                        o.cullTransparentValues = false;
                        cpu.render(o, tf, without, &so);
                        ASSERT_EQ(with.size(), without.size());
                        EXPECT_EQ(std::memcmp(with.data(), without.data(), with.size() * sizeof(float)), 0)
                            << tf.name() << " pre " << pre << " shade " << shade << " skip " << skip << " float64 "
                            << float64 << ": max diff " << test::maxAbsDiff(with, without);
                        EXPECT_EQ(sw.samplesTaken, so.samplesTaken);
                        EXPECT_GT(test::meanAlpha(with), 0.0) << tf.name() << ": an empty image proves nothing";
                    }
    }
}

/// Both ways of evaluating composite samples (FrameParams::sampleBatching: one at a time, in
/// batches) take the same samples and give the same bits, with culling transparent values on, in
/// every walk (the fused walk with skipping on and off, the TR's breadth-first passes whole and in
/// 4 pieces, the runs scheme), for plain, pre-integrated and shaded composite, with early ray
/// termination, float32 and float64. The host runs the kernels' code for each, so a batch that
/// lost pre-integration's previous value after a skipped run, or ran past termination, shows here.
TEST(TransparentValues, SampleBatchingKeepsEveryBit) {
    const Volume v = test::makeCtLikeVolume({64, 60, 48});
    CpuRenderer cpu(v, 0);
    enum class Walk { FusedNoSkip, Fused, BreadthFirst, BreadthFirstPieces, Runs };
    for (const TransferFunction& tf : frameTestTfs())
        for (const bool pre : {false, true})
            for (const bool shade : {false, true})
                for (const bool float64 : {false, true})
                    for (const Walk walk : {Walk::FusedNoSkip, Walk::Fused, Walk::BreadthFirst,
                                            Walk::BreadthFirstPieces, Walk::Runs}) {
                        RenderOptions o = frameOptions(v, 60, 52, pre, shade, float64);
                        o.ertThreshold = shade ? 0.95f : 1.0f;
                        o.skip = walk != Walk::FusedNoSkip;
                        FrameParams fp = cpu.prepareFrame(o, tf);
                        constexpr float kAll = std::numeric_limits<float>::max();
                        ASSERT_TRUE(fp.transparentBelow > -kAll || fp.transparentAbove < kAll)
                            << tf.name() << ": nothing culled proves nothing about batches with culling";
                        auto render = [&](SampleBatching b, std::vector<float>& rgba) {
                            fp.sampleBatching = b;
                            switch (walk) {
                                case Walk::FusedNoSkip:
                                case Walk::Fused: return test::renderFused(v, fp, float64, rgba);
                                case Walk::BreadthFirst: return test::renderBreadthFirst(v, fp, float64, rgba);
                                case Walk::BreadthFirstPieces: return test::renderBreadthFirst(v, fp, float64, rgba, 4);
                                case Walk::Runs: return test::renderBreadthFirst(v, fp, float64, rgba, 1, true);
                            }
                            return RenderStats{};
                        };
                        std::vector<float> single;
                        const RenderStats ss = render(SampleBatching::Single, single);
                        EXPECT_GT(test::meanAlpha(single), 0.0) << tf.name() << ": an empty image proves nothing";
                        std::vector<float> batched;
                        const RenderStats sb = render(SampleBatching::Batched, batched);
                        ASSERT_EQ(single.size(), batched.size());
                        EXPECT_EQ(std::memcmp(single.data(), batched.data(), single.size() * sizeof(float)), 0)
                            << tf.name() << " walk " << int(walk) << " pre " << pre << " shade " << shade
                            << " float64 " << float64 << ": max diff " << test::maxAbsDiff(single, batched);
                        EXPECT_EQ(ss.samplesTaken, sb.samplesTaken) << tf.name() << " walk " << int(walk) << " pre " << pre;
                        EXPECT_EQ(ss.samplesSkipped, sb.samplesSkipped) << tf.name() << " walk " << int(walk);
                    }
}

}  // namespace
}  // namespace vx
