// The TR's breadth-first skipping (breadth_first.h) against skipping off, on the host: the same
// shared passes the CUDA backend launches one by one, run back to back per pixel. Skipping on ≡ off
// within 1/255, for the composite cases of skip_test.cpp and the stand-in presets.

#include <gtest/gtest.h>

#include <filesystem>

#include "render_test_util.h"

namespace vx {
namespace {

constexpr float kSkipTolerance = 1.0f / 255.0f;

struct Case {
    const char* name;
    bool preintegrate;
    bool shade;
    bool float64;
};

const Case kCases[] = {
    {"composite", false, false, false}, {"preintegrated", true, false, false},
    {"shaded", false, true, false},     {"shadedPreintegrated", true, true, false},
    {"composite64", false, false, true},
};

/// The case's three 40² views of `v`: head-on, oblique with jitter, far with an oblique clip plane.
std::vector<RenderOptions> caseViews(const Case& c, const Volume& v) {
    std::vector<RenderOptions> views;
    for (const NamedView& nv : {NamedView{0, 0, 1}, NamedView{60, 25, 1.3}, NamedView{170, -35, 2.5}}) {
        RenderOptions o;
        o.width = o.height = 40;
        o.projection = projectionForNamedView(nv, v.dims, v.indexToPatient, 40, 40);
        o.preintegrate = c.preintegrate;
        o.shade = c.shade;
        o.float64 = c.float64;
        o.jitter = views.size() == 1;
        if (views.size() == 2) o.clipPlanes = {{0.3, -1, 0.2, 40}};
        views.push_back(o);
    }
    return views;
}

/// A stand-in preset (skipped where shared/ is absent) and a case of kCases, on the CT-like volume.
class BreadthFirstTest : public ::testing::TestWithParam<std::tuple<std::string, int>> {
protected:
    void SetUp() override {
        if (!std::filesystem::exists(test::presetPath(tfName)))
            GTEST_SKIP() << "Preset " << tfName << " not found at " << test::presetPath(tfName)
                         << "; set VOXCAST_SHARED_DIR to the shared/ folder.";
    }
    static const Volume& volume() {
        static const Volume v = test::makeCtLikeVolume({72, 76, 60});
        return v;
    }
    const std::string tfName = std::get<0>(GetParam());
    const Case& c = kCases[std::get<1>(GetParam())];
};

TEST_P(BreadthFirstTest, SkipOnEqualsOff) {
    const TransferFunction tf = TransferFunction::load(test::presetPath(tfName));
    const Volume& v = volume();
    CpuRenderer r(v, 2);
    std::uint64_t skippedTotal = 0, takenTotal = 0, offTotal = 0;
    int view = 0;
    for (RenderOptions o : caseViews(c, v)) {
        std::vector<float> off, bf;
        RenderStats sOff;
        o.skip = false;
        r.render(o, tf, off, &sOff);
        o.skip = true;
        const FrameParams fp = r.prepareFrame(o, tf);
        ASSERT_EQ(fp.numSkipLevels, 2);
        const RenderStats sBf = test::renderBreadthFirst(v, fp, c.float64, bf);
        for (float f : bf) ASSERT_GE(f, 0.0f) << "a pixel was not written";
        EXPECT_LE(test::maxAbsDiff(bf, off), kSkipTolerance) << tfName << " " << c.name << " view " << view;
        // Skipping only leaves samples out; a pre-integrated ray resuming after a skipped run
        // fetches the sample before it once more (at most one per ray here: one run per ray).
        EXPECT_LE(sBf.samplesTaken, sOff.samplesTaken + std::uint64_t(o.width) * o.height);
        skippedTotal += sBf.samplesSkipped;
        takenTotal += sBf.samplesTaken;
        offTotal += sOff.samplesTaken;
        ++view;
    }
    EXPECT_GT(skippedTotal, 0u) << "breadth-first skipping should find empty space on a torso";
    EXPECT_LE(takenTotal, offTotal);
}

INSTANTIATE_TEST_SUITE_P(
    Presets, BreadthFirstTest,
    ::testing::Combine(::testing::Values("internal", "muscle", "bones", "native"),
                       ::testing::Range(0, int(std::size(kCases)))),
    [](const auto& p) { return std::get<0>(p.param) + "_" + kCases[std::get<1>(p.param)].name; });

// Rays cut into pieces (RunPiece, integratePieces: the CUDA backend's setRaySegments), over the
// TR's one interval a ray or over the runs scheme's runs (`runs`), for the stand-in presets
// `names`: with early ray termination off, the pieces composited front to back are the whole ray
// up to rounding (the same samples, another order of sums); with it on, a piece behind an opaque
// front integrates until it stops (or to its end, with FrameParams::pieceRound 0), which moves a
// channel by at most 1 − ert; stopping takes fewer samples, never more.
void expectPiecesComposeToTheWholeRay(const std::vector<std::string>& names, bool runs) {
    static const Volume v = test::makeCtLikeVolume({72, 76, 60});
    CpuRenderer r(v, 2);
    for (const std::string& name : names) {
        if (!std::filesystem::exists(test::presetPath(name)))
            GTEST_SKIP() << "Preset " << name << " not found at " << test::presetPath(name)
                         << "; set VOXCAST_SHARED_DIR to the shared/ folder.";
        const TransferFunction tf = TransferFunction::load(test::presetPath(name));
        for (const bool float64 : {false, true}) {
            for (const float ert : {1.0f, 0.99f}) {
                RenderOptions o;
                o.width = o.height = 40;
                o.projection = projectionForNamedView({60, 25, 1.3}, v.dims, v.indexToPatient, 40, 40);
                o.preintegrate = true;
                o.shade = true;
                o.float64 = float64;
                o.ertThreshold = ert;
                const FrameParams fp = r.prepareFrame(o, tf);
                ASSERT_EQ(fp.numSkipLevels, 2);
                std::vector<float> whole;
                const RenderStats sWhole = test::renderBreadthFirst(v, fp, float64, whole, 1, runs);
                FrameParams fpRunOn = fp;
                fpRunOn.pieceRound = 0;
                for (const int segments : {2, 4, 8}) {
                    std::vector<float> pieces, runOn;
                    const RenderStats sPieces = test::renderBreadthFirst(v, fp, float64, pieces, segments, runs);
                    const RenderStats sRunOn = test::renderBreadthFirst(v, fpRunOn, float64, runOn, segments, runs);
                    for (float f : pieces) ASSERT_GE(f, 0.0f) << "a pixel was not written";
                    const float rounding = float64 ? 1e-12f : 1e-5f;
                    const float bound = (ert < 1.0f ? 1.0f - ert : 0.0f) + rounding;
                    SCOPED_TRACE(name + (runs ? " runs" : "") + (float64 ? " float64" : " float32") + " ert " +
                                 std::to_string(ert) + " segments " + std::to_string(segments));
                    EXPECT_LE(test::maxAbsDiff(pieces, whole), bound);
                    EXPECT_LE(test::maxAbsDiff(runOn, whole), bound);
                    EXPECT_LE(sPieces.samplesTaken, sRunOn.samplesTaken);
                    if (ert >= 1.0f) {
                        EXPECT_EQ(sPieces.samplesTaken, sRunOn.samplesTaken) << "nothing terminates, nothing stops";
                        EXPECT_EQ(pieces, runOn);
                    }
                    // A piece stops no earlier than the whole ray within its run (its own α is the
                    // smaller); each piece after the first fetches pre-integration's previous
                    // sample anew.
                    EXPECT_GE(sPieces.samplesTaken, sWhole.samplesTaken);
                    const std::uint64_t extra = std::uint64_t(segments - 1) * std::uint64_t(o.width * o.height);
                    if (ert >= 1.0f) {
                        EXPECT_LE(sPieces.samplesTaken, sWhole.samplesTaken + extra);
                    }
                }
            }
        }
    }
}

TEST(BreadthFirst, RayPiecesComposeToTheWholeRay) { expectPiecesComposeToTheWholeRay({"internal", "bones"}, false); }

// An opaque slab in front of a long translucent stretch, seen head-on: the first piece of each ray
// terminates at its first sample, so every piece behind it stops after exactly one round of
// FrameParams::pieceRound samples (with no rounds it integrates all of its own), and the image is nearer
// the whole ray's than with pieces that run on (the table's largest opacity is a hair below 1, so
// a little of what lies behind still shows through the slab).
TEST(BreadthFirst, PiecesBehindATerminatedPieceStopAfterOneRound) {
    const std::array<int, 3> dims{16, 16, 128};
    const Volume v = test::makeInt16Volume(dims, {1, 1, 1}, [](int, int, int z) { return z < 8 ? 1000 : 0; });
    const TransferFunction tf({{0, 0.01, 0.005, 0.005, 0.005}, {1000, 1, 0.5, 0.5, 0.5}});
    CpuRenderer r(v, 1);
    RenderOptions o;
    o.width = o.height = 8;
    o.projection = test::axisAlignedProjection(dims, 8, 8);
    o.preintegrate = false;
    o.shade = false;
    FrameParams fp = r.prepareFrame(o, tf);
    ASSERT_GE(fp.numSkipLevels, 1);
    fp.pieceRound = 8;  // shorter than every piece (a ray's 256 samples in up to 8 pieces)
    FrameParams runOn = fp;
    runOn.pieceRound = 0;
    std::vector<float> whole;
    const RenderStats sWhole = test::renderBreadthFirst(v, fp, false, whole, 1);
    const std::uint64_t pixels = 64;
    ASSERT_EQ(sWhole.samplesTaken, pixels) << "each whole ray ends at its first sample";
    for (const int segments : {2, 4, 8}) {
        std::vector<float> stopped, ran;
        const RenderStats sStopped = test::renderBreadthFirst(v, fp, false, stopped, segments);
        const RenderStats sRan = test::renderBreadthFirst(v, runOn, false, ran, segments);
        SCOPED_TRACE("segments " + std::to_string(segments));
        EXPECT_EQ(sStopped.samplesTaken, pixels * std::uint64_t(1 + (segments - 1) * fp.pieceRound));
        EXPECT_GT(sRan.samplesTaken, sStopped.samplesTaken + pixels * std::uint64_t(segments - 1));
        EXPECT_LE(test::maxAbsDiff(stopped, whole), test::maxAbsDiff(ran, whole));
        EXPECT_LE(test::maxAbsDiff(ran, whole), 1.0f - o.ertThreshold);
    }
}

// The runs scheme (breadth_first.h: coarse passes, runsPass, RunPiece) takes the fused walk's
// samples: every ray with fewer than kMaxSampleRuns runs renders the fused walk's pixel to the bit
// (the same samples in the same order, the same arithmetic); a ray with more has its last gaps
// filled, which keeps it within skipping's tolerance of skipping off. Over a frame whose rays all
// kept their gaps the sample counts are the fused walk's too.
TEST_P(BreadthFirstTest, RunsTakeTheFusedWalksSamples) {
    const TransferFunction tf = TransferFunction::load(test::presetPath(tfName));
    const Volume& v = volume();
    CpuRenderer r(v, 2);
    int view = 0, withGaps = 0, full = 0;
    for (RenderOptions o : caseViews(c, v)) {
        std::vector<float> off, fused, runs;
        o.skip = false;
        r.render(o, tf, off);
        o.skip = true;
        RenderStats sFused;
        r.render(o, tf, fused, &sFused);
        const FrameParams fp = r.prepareFrame(o, tf);
        std::vector<int> runCounts;
        const RenderStats sRuns = test::renderBreadthFirst(v, fp, c.float64, runs, 1, true, &runCounts);
        SCOPED_TRACE(tfName + " " + c.name + " view " + std::to_string(view));
        bool anyFull = false;
        for (std::size_t p = 0; p < runCounts.size(); ++p) {
            ASSERT_GE(runCounts[p], 0) << "pixel " << p << " did not go through the runs pass";
            for (int ch = 0; ch < 4; ++ch) ASSERT_GE(runs[4 * p + ch], 0.0f) << "a pixel was not written";
            withGaps += runCounts[p] > 1;
            if (runCounts[p] == kMaxSampleRuns) {
                anyFull = true;
                ++full;
                for (int ch = 0; ch < 4; ++ch)
                    ASSERT_LE(std::abs(runs[4 * p + ch] - off[4 * p + ch]), kSkipTolerance) << "pixel " << p;
            } else {
                for (int ch = 0; ch < 4; ++ch)
                    ASSERT_EQ(runs[4 * p + ch], fused[4 * p + ch]) << "pixel " << p << " channel " << ch;
            }
        }
        if (!anyFull) {
            EXPECT_EQ(sRuns.samplesTaken, sFused.samplesTaken);
            EXPECT_EQ(sRuns.samplesSkipped, sFused.samplesSkipped);
        } else {
            EXPECT_GE(sRuns.samplesTaken, sFused.samplesTaken);
        }
        ++view;
    }
    // The case is only worth its name where some rays cross a gap (air between couch and body).
    EXPECT_GT(withGaps, 0) << "no ray had a gap between its runs";
    RecordProperty("raysWithGaps", withGaps);
    RecordProperty("raysWithEveryRun", full);
}

// More gaps than runs: five thin faint plates in air, 32 voxels apart (each in one 8³ brick with
// its apron), seen along their normal; plate k covers x > 6k + 4, so rays cross one to five plates
// and those that cross five have more gaps than runs. Its last gaps are filled (their samples taken), which
// keeps the image within skipping's tolerance of skipping off; a ray with fewer runs is still the
// fused walk's to the bit.
TEST(BreadthFirst, RaysWithMoreGapsThanRunsFillTheirLastGaps) {
    const Volume v = test::makeInt16Volume({40, 40, 160}, {1, 1, 1}, [](int x, int, int z) {
        return z % 32 == 12 && x > 6 * (z / 32) + 4 ? 200 : -1000;
    });
    CpuRenderer r(v, 2);
    const TransferFunction tf({{-1000, 0, 0, 0, 0}, {0, 0, 0, 0, 0}, {200, 0.2, 0.2, 0.1, 0.1}});
    for (const bool preintegrate : {false, true}) {
        RenderOptions o;
        o.width = o.height = 32;
        o.projection = test::axisAlignedProjection(v.dims, 32, 32);
        o.preintegrate = preintegrate;
        o.ertThreshold = 1.0f;
        std::vector<float> off, fused, runs;
        o.skip = false;
        r.render(o, tf, off);
        o.skip = true;
        RenderStats sFused;
        r.render(o, tf, fused, &sFused);
        std::vector<int> runCounts;
        const RenderStats sRuns =
            test::renderBreadthFirst(v, r.prepareFrame(o, tf), false, runs, 1, true, &runCounts);
        SCOPED_TRACE(preintegrate ? "pre-integrated" : "plain");
        int full = 0, fewer = 0;
        for (std::size_t p = 0; p < runCounts.size(); ++p) {
            const bool isFull = runCounts[p] == kMaxSampleRuns;
            full += isFull;
            fewer += !isFull;
            for (int ch = 0; ch < 4; ++ch) {
                ASSERT_LE(std::abs(runs[4 * p + ch] - off[4 * p + ch]), kSkipTolerance) << "pixel " << p;
                if (!isFull) {
                    ASSERT_EQ(runs[4 * p + ch], fused[4 * p + ch]) << "pixel " << p;
                }
            }
        }
        EXPECT_GT(full, 0) << "the plates should leave rays with more gaps than runs";
        EXPECT_GT(fewer, 0) << "the rays at small x cross fewer plates";
        EXPECT_GT(sRuns.samplesTaken, sFused.samplesTaken) << "filled gaps are sampled";
        EXPECT_LT(sRuns.samplesTaken, std::uint64_t(o.width * o.height) * 160) << "the first gaps stay skipped";
        EXPECT_GT(test::meanAlpha(off), 0.05) << "the plates should show";
    }
}

TEST(BreadthFirst, RunsInPiecesComposeToTheWholeRay) { expectPiecesComposeToTheWholeRay({"internal", "native"}, true); }

TEST(BreadthFirst, ScalarModesFallBackToTheFusedWalk) {
    static const Volume v = test::makeCtLikeVolume({40, 44, 36});
    CpuRenderer r(v, 2);
    const TransferFunction tf({{-1024, 0, 0, 0, 0}, {300, 0.5, 0.5, 0.5, 0.5}, {1500, 1, 1, 1, 1}});
    RenderOptions o;
    o.width = o.height = 24;
    o.projection = projectionForNamedView({30, 10, 1.1}, v.dims, v.indexToPatient, 24, 24);
    o.mode = IntegrationMode::MaximumIntensity;
    std::vector<float> fused, bf;
    r.render(o, tf, fused);
    test::renderBreadthFirst(v, r.prepareFrame(o, tf), false, bf);
    EXPECT_EQ(test::maxAbsDiff(bf, fused), 0.0f);
}

}  // namespace
}  // namespace vx
