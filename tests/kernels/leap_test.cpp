// Leaps over free space (skip.h): the capped Chebyshev distance of the separable passes against a
// brute-force one, and the fused walk with leaps taking the samples of the walk brick by brick —
// the same image bit for bit, the sample counts but for samples on a leap's face — on a CT-like
// volume with every stand-in preset, shading, pre-integration, jitter and a clip plane.

#include <gtest/gtest.h>

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <random>

#include "render_test_util.h"
#include "vx/kernels/skip.h"

namespace vx {
namespace {

/// min over bricks that are not free of the Chebyshev distance, capped; 0 on those bricks.
std::vector<std::uint8_t> bruteForceDistances(const SkipLevelView& lv) {
    std::vector<std::uint8_t> out(std::size_t(lv.nbx) * lv.nby * lv.nbz);
    for (int z = 0; z < lv.nbz; ++z)
        for (int y = 0; y < lv.nby; ++y)
            for (int x = 0; x < lv.nbx; ++x) {
                int best = kMaxLeapDistance;
                for (int w = 0; w < lv.nbz; ++w)
                    for (int v = 0; v < lv.nby; ++v)
                        for (int u = 0; u < lv.nbx; ++u)
                            if (!isFreeBrick(lv, lv.index(u, v, w)))
                                best = std::min(best, std::max({std::abs(u - x), std::abs(v - y), std::abs(w - z)}));
                out[std::size_t(lv.index(x, y, z))] = std::uint8_t(best);
            }
    return out;
}

TEST(Leaps, SeparablePassesGiveTheCappedChebyshevDistance) {
    std::mt19937 rng(7);
    for (const double visibleShare : {0.002, 0.02, 0.2}) {
        SkipLevelView lv;
        lv.nbx = 37;
        lv.nby = 23;
        lv.nbz = 29;
        lv.brickSize = 8;
        const std::size_t n = std::size_t(lv.nbx) * lv.nby * lv.nbz;
        std::vector<std::uint8_t> occupancy(n);
        std::vector<float> minOpacity(n);
        std::uniform_real_distribution<double> u(0.0, 1.0);
        for (std::size_t i = 0; i < n; ++i) {
            const double p = u(rng);
            occupancy[i] = p < visibleShare ? kBrickVisible : kBrickTransparent;
            // Some transparent bricks cost skip budget (α bound > 0): not free either.
            minOpacity[i] = occupancy[i] == kBrickVisible ? 0.5f : (p > 0.995 ? 1e-4f : kZeroAlphaBound);
        }
        lv.occupancy = occupancy.data();
        lv.minOpacity = minOpacity.data();
        std::vector<std::uint8_t> got;
        computeLeapDistances(lv, got);
        const std::vector<std::uint8_t> want = bruteForceDistances(lv);
        ASSERT_EQ(got.size(), want.size());
        std::size_t differ = 0, leaps = 0;
        for (std::size_t i = 0; i < n; ++i) {
            differ += got[i] != want[i];
            leaps += got[i] > 1;
        }
        EXPECT_EQ(differ, 0u) << "visible share " << visibleShare;
        EXPECT_GT(leaps, 0u) << "visible share " << visibleShare;
    }
}

/// Renders `o` with the fused walk as prepareFrame sets it up (leaps at the finest level) and
/// again with the leaps taken away; the images must be the same to the bit.
void expectLeapsChangeNothing(CpuRenderer& r, const Volume& v, const RenderOptions& o, const TransferFunction& tf,
                              const std::string& what, std::uint64_t& leapBricks) {
    FrameParams fp = r.prepareFrame(o, tf);
    ASSERT_GT(fp.numSkipLevels, 0);
    SkipLevelView& fine = fp.skipLevels[fp.numSkipLevels - 1];
    ASSERT_NE(fine.leapDistance, nullptr) << "the finest level carries the leap distances";
    for (int i = 0; i < fine.nbx * fine.nby * fine.nbz; ++i) leapBricks += fine.leapDistance[i] > 1;
    std::vector<float> with, without;
    const RenderStats a = test::renderFused(v, fp, o.float64, with);
    fine.leapDistance = nullptr;
    const RenderStats b = test::renderFused(v, fp, o.float64, without);
    EXPECT_EQ(test::maxAbsDiff(with, without), 0.0f) << what;
    // A sample that lies on the face where a leap ends, within rounding, may fall on either side
    // (the leap's exit and the DDA's are computed differently); it is in free space, where α is
    // exactly 0, so the image cannot tell. A leap past a brick that is not free would change it.
    const auto near = [](std::uint64_t x, std::uint64_t y) {
        return double(x > y ? x - y : y - x) <= 1e-4 * double(std::max(x, y)) + 2.0;
    };
    EXPECT_TRUE(near(a.samplesTaken, b.samplesTaken)) << what << ": " << a.samplesTaken << " vs " << b.samplesTaken;
    EXPECT_TRUE(near(a.samplesSkipped, b.samplesSkipped)) << what;
}

TEST(Leaps, TheFusedWalkTakesTheSamplesOfTheWalkBrickByBrick) {
    const Volume v = test::makeCtLikeVolume({136, 128, 104});
    CpuRenderer r(v, 2);
    std::uint64_t leapBricks = 0;
    int cases = 0;
    for (const std::string& name : test::presetNames()) {
        if (!std::filesystem::exists(test::presetPath(name)))
            GTEST_SKIP() << "preset " << name << " not found at " << test::presetPath(name)
                         << "; set VOXCAST_SHARED_DIR to the shared/ folder";
        const TransferFunction tf = TransferFunction::load(test::presetPath(name));
        int view = 0;
        for (const NamedView& nv : {NamedView{0, 0, 1}, NamedView{60, 25, 1.3}, NamedView{170, -35, 2.5}}) {
            RenderOptions o;
            o.width = o.height = 48;
            o.projection = projectionForNamedView(nv, v.dims, v.indexToPatient, 48, 48);
            o.shade = view != 1;
            o.preintegrate = view != 0;
            o.jitter = view == 1;
            o.float64 = view == 2;
            if (view == 2) o.clipPlanes = {{0.3, -1, 0.2, 60}};
            expectLeapsChangeNothing(r, v, o, tf, name + " view " + std::to_string(view), leapBricks);
            ++view;
            ++cases;
        }
    }
    EXPECT_EQ(cases, 12);
    EXPECT_GT(leapBricks, 0u) << "a CT-like volume has room to leap";
}

}  // namespace
}  // namespace vx
