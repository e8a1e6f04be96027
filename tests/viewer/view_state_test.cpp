// The viewer's state layer (ViewState → RenderRequest, clip planes, cameras, the script language)
// and the logic layer's plain policies (interactive size/step, stale frames, statistics). No Qt.
#include "state/view_state.h"

#include <gtest/gtest.h>

#include <cmath>

#include "logic/frame_policy.h"
#include "state/script.h"
#include "viewer_test_util.h"

namespace vx::viewer {
namespace {

using test::torsoLikeVolume;

ViewState stateOf(const VolumeGeometry& g, int w, int h) {
    ViewState s;
    s.volume = g;
    s.camera = namedViewCamera(NamedView{30, 20, 1}, g, w, h);
    return s;
}

TEST(ViewState, StillRequestCarriesTheNamedViewsProjection) {
    const VolumeGeometry g = torsoLikeVolume();
    ViewState s = stateOf(g, 200, 150);
    s.quality.stillStep = 0.25f;
    const net::RenderRequest q = toRenderRequest(s, {200, 150, false, 0.25f}, 7);
    const Mat4d expected = projectionForNamedView(NamedView{30, 20, 1}, g.dims, g.indexToPatient, 200, 150);
    // The viewer fits near/far to the box itself, which changes only P's z row: x, y and w agree.
    for (int row : {0, 1, 3})
        for (int col = 0; col < 4; ++col) EXPECT_NEAR(q.projection.m[row][col], expected.m[row][col], 1e-9 * (1 + std::abs(expected.m[row][col])));
    EXPECT_EQ(q.seriesId, "test-series");
    EXPECT_EQ(q.width, 200);
    EXPECT_EQ(q.height, 150);
    EXPECT_FALSE(q.interactive);
    EXPECT_EQ(q.codec, net::Codec::Png);  // stills travel losslessly
    EXPECT_FLOAT_EQ(q.step, 0.25f);
    EXPECT_TRUE(q.shade);
    EXPECT_EQ(q.tfId, 7u);
    EXPECT_TRUE(q.clipPlanes.empty());
}

TEST(ViewState, InteractiveRequestIsJpegAtTheGivenSizeAndStep) {
    ViewState s = stateOf(torsoLikeVolume(), 200, 150);
    s.quality.jpegQuality = 70;
    const net::RenderRequest q = toRenderRequest(s, {50, 38, true, 2.0f}, 1);
    EXPECT_TRUE(q.interactive);
    EXPECT_EQ(q.codec, net::Codec::Jpeg);
    EXPECT_EQ(q.quality, 70);
    EXPECT_EQ(q.width, 50);
    EXPECT_FLOAT_EQ(q.step, 2.0f);
}

TEST(ViewState, ScalarModesAreNeverShaded) {
    ViewState s = stateOf(torsoLikeVolume(), 64, 64);
    s.quality.shade = s.quality.preintegrate = true;
    for (net::Mode m : {net::Mode::Maximum, net::Mode::Minimum, net::Mode::Average}) {
        s.mode = m;
        const net::RenderRequest q = toRenderRequest(s, {64, 64, false, 0.5f}, 0);
        EXPECT_EQ(q.mode, m);
        EXPECT_FALSE(q.shade);
        EXPECT_FALSE(q.preintegrate);
    }
}

TEST(ViewState, NearAndFarEncloseTheVolumeEvenFromInside) {
    const VolumeGeometry g = torsoLikeVolume();
    for (double zoom : {1.0, 4.0, 20.0}) {
        const CameraParams c = withVolumeClippingRange(namedViewCamera(NamedView{10, 5, zoom}, g, 100, 100), g);
        const Vec3d dir = normalize(c.focalPoint - c.position);
        EXPECT_GT(c.clippingNear, 0.0);
        for (const Vec3d& p : patientCorners(g)) {
            const double d = dot(p - c.position, dir);
            EXPECT_LE(d, c.clippingFar);
            if (zoom == 1.0) {
                EXPECT_GE(d, c.clippingNear);  // outside the box: nothing cut at the front
            }
        }
    }
}

TEST(ViewState, ClipPlaneInVolumeSpaceKeepsTheSamePoints) {
    const VolumeGeometry g = torsoLikeVolume();
    ClipPlane p;
    p.origin = patientCentre(g);
    p.normal = normalize(Vec3d{0.3, -0.5, 0.8});
    const Vec4d pi = planeInVolumeSpace(p, g.indexToPatient);
    int kept = 0;
    for (int i = 0; i < 200; ++i) {
        const Vec3d idx{double(i % 64), double((i * 7) % 48), double((i * 13) % 20)};
        const Vec3d patient = transformPoint(g.indexToPatient, idx);
        const double inPatient = dot(p.normal, patient - p.origin);
        const double inIndex = dot(pi, Vec4d(idx, 1.0));
        EXPECT_NEAR(inIndex, inPatient, 1e-9);
        kept += inIndex > 0;
    }
    EXPECT_GT(kept, 20);
    EXPECT_LT(kept, 180);
}

TEST(ViewState, OnlyEnabledPlanesAreSent) {
    ViewState s = stateOf(torsoLikeVolume(), 64, 64);
    s.clipPlanes.push_back(quickPlane(QuickPlane::Axial, 0.5, s.volume));
    s.clipPlanes.push_back(quickPlane(QuickPlane::Sagittal, 0.3, s.volume));
    s.clipPlanes.back().enabled = false;
    EXPECT_EQ(toRenderRequest(s, {64, 64, false, 0.5f}, 0).clipPlanes.size(), 1u);
}

TEST(ViewState, QuickPlanesKeepSuperiorAnteriorAndLeft) {
    const VolumeGeometry g = torsoLikeVolume();
    const auto b = patientBounds(g);
    const Vec3d c = patientCentre(g);
    const double shift = 5.0;
    struct Case {
        QuickPlane axis;
        int patientAxis;
        double keptDirection;  // + : the kept side has larger LPS coordinate
    };
    for (const Case& k : {Case{QuickPlane::Axial, 2, +1}, Case{QuickPlane::Coronal, 1, -1}, Case{QuickPlane::Sagittal, 0, +1}}) {
        const ClipPlane p = quickPlane(k.axis, 0.25, g);
        const double at = b[std::size_t(2 * k.patientAxis)] + 0.25 * (b[std::size_t(2 * k.patientAxis + 1)] - b[std::size_t(2 * k.patientAxis)]);
        EXPECT_NEAR(p.origin[k.patientAxis], at, 1e-9);
        Vec3d kept = c, cut = c;
        kept[k.patientAxis] = at + k.keptDirection * shift;
        cut[k.patientAxis] = at - k.keptDirection * shift;
        EXPECT_GT(dot(p.normal, kept - p.origin), 0);
        EXPECT_LT(dot(p.normal, cut - p.origin), 0);
    }
    EXPECT_THROW(quickPlane(QuickPlane::Axial, 1.5, g), std::invalid_argument);
    EXPECT_EQ(parseQuickPlane("coronal"), QuickPlane::Coronal);
    EXPECT_THROW(parseQuickPlane("oblique"), std::invalid_argument);
}

TEST(ViewState, RotateMatchesTheNamedViewsAngles) {
    const VolumeGeometry g = torsoLikeVolume();
    const CameraParams start = namedViewCamera(NamedView{0, 0, 1}, g, 100, 100);
    const CameraParams turned = rotateCamera(start, 30, 20);
    const CameraParams named = namedViewCamera(NamedView{30, 20, 1}, g, 100, 100);
    EXPECT_LT(length(turned.position - named.position), 1e-6 * length(named.position - named.focalPoint));
    EXPECT_LT(length(turned.viewUp - named.viewUp), 1e-9);
    EXPECT_LT(length(turned.focalPoint - named.focalPoint), 1e-9);
    // Turning back returns to the start.
    const CameraParams back = rotateCamera(rotateCamera(turned, 0, -20), -30, 0);
    EXPECT_LT(length(back.position - start.position), 1e-6 * length(start.position - start.focalPoint));
}

TEST(Script, ParsesEveryCommand) {
    const auto cmds = parseScript(
        "# a demo\n"
        "open *\n"
        "\n"
        "view 30 20\n"
        "view 0 0 2   # zoomed\n"
        "rotate 15 -5\n"
        "clip sagittal 0.5\n"
        "wheel 0.5 0.5 -3\n"
        "clip off\n"
        "preset ct-bone\n"
        "mode mip\n"
        "set shade off\n"
        "set step 1\n"
        "wait 100\n"
        "screenshot out/a.png\n"
        "quit\n");
    using K = ScriptCommand::Kind;
    const std::vector<K> kinds{K::Open, K::View, K::View, K::Rotate, K::Clip, K::Wheel, K::ClipOff, K::Preset,
                               K::Mode, K::Set, K::Set, K::Wait, K::Screenshot, K::Quit};
    ASSERT_EQ(cmds.size(), kinds.size());
    for (std::size_t i = 0; i < kinds.size(); ++i) EXPECT_EQ(cmds[i].kind, kinds[i]) << "command " << i;
    EXPECT_EQ(cmds[0].word, "*");
    EXPECT_EQ(cmds[1].line, 4);
    EXPECT_EQ(cmds[2].args, (std::vector<double>{0, 0, 2}));
    EXPECT_EQ(cmds[4].word, "sagittal");
    EXPECT_DOUBLE_EQ(cmds[4].args[0], 0.5);
    EXPECT_DOUBLE_EQ(cmds[5].args[2], -3);
    EXPECT_EQ(cmds[8].mode, net::Mode::Maximum);
    EXPECT_FALSE(cmds[9].flag);
    EXPECT_EQ(cmds[12].word, "out/a.png");
}

TEST(Script, BadLinesAreReportedWithTheirNumber) {
    using Bad = test::BadScriptLine;
    for (const Bad& c :
         {Bad{"open *\nfly away\n", 2, "unknown command 'fly'"},
          Bad{"# c\n\nview 30\n", 3, "usage: view"}, Bad{"rotate 1 x\n", 1, "'x' is not a number"},
          Bad{"open a\nclip axial 1.5\n", 2, "[0, 1]"},
          Bad{"clip diagonal 0.5\n", 1, "unknown plane"}, Bad{"mode xray\n", 1, "unknown mode"},
          Bad{"set shade maybe\n", 1, "on or off"}, Bad{"wait -5\n", 1, "negative"},
          Bad{"view 0 0 0\n", 1, "ZOOM"}, Bad{"quit now\n", 1, "usage: quit"}}) {
        test::expectScriptError(c);
    }
}

TEST(InteractivePolicy, StartsAtHalfSizeAndConvergesUnderTheBudget) {
    InteractivePolicy policy;
    const InteractiveChoice first = policy.choose(800, 600);
    EXPECT_EQ(first.width, 400);
    EXPECT_EQ(first.height, 300);
    EXPECT_FLOAT_EQ(first.step, 1.0f);
    // A renderer of 1.2e-3 ms per sample, ±10 %: full size would take 0.58 s per frame.
    const double k = 1.2e-3;
    for (int i = 0; i < 30; ++i) {
        const InteractiveChoice c = policy.choose(800, 600);
        policy.record(c, k * c.width * c.height / c.step * (i % 2 ? 1.1 : 0.9));
    }
    const InteractiveChoice c = policy.choose(800, 600);
    const double predicted = k * c.width * c.height / c.step;
    EXPECT_LT(predicted, kGoldMs);
    EXPECT_GT(predicted, 0.5 * kGoldMs);  // not needlessly small
    EXPECT_LT(c.width, 800);
}

TEST(InteractivePolicy, FastServersGetFullSizeSlowOnesALongerStep) {
    InteractivePolicy fast;
    fast.record({400, 300, 1.0f}, 1.0);
    EXPECT_EQ(fast.choose(800, 600).width, 800);
    InteractivePolicy slow;  // ~ this 2-core CI machine's CPU device: seconds per frame
    slow.record({400, 300, 1.0f}, 6000.0);
    const InteractiveChoice c = slow.choose(800, 600);
    EXPECT_EQ(c.width, 100);  // the smallest scale, 1/8
    EXPECT_FLOAT_EQ(c.step, InteractivePolicy::kMaxStep);
}

TEST(FrameSequencer, StaleFramesAreNotShown) {
    FrameSequencer seq;
    const auto a = seq.next(), b = seq.next(), c = seq.next();
    EXPECT_TRUE(seq.accept(b));
    EXPECT_FALSE(seq.accept(a));  // arrived after a newer frame was shown
    EXPECT_FALSE(seq.accept(b));  // twice
    EXPECT_TRUE(seq.accept(c));
    EXPECT_EQ(seq.lastShown(), c);
    EXPECT_EQ(seq.lastIssued(), c);
}

TEST(FrameStats, SharesAndRate) {
    FrameStats s;
    const auto t0 = FrameStats::Clock::now();
    const double latencies[] = {40, 60, 80, 120, 50};
    for (int i = 0; i < 5; ++i) s.record(latencies[i], t0 + std::chrono::milliseconds(100 * i));
    EXPECT_DOUBLE_EQ(s.shareUnder(kGoldMs), 0.6);
    EXPECT_DOUBLE_EQ(s.shareUnder(kSilverMs), 0.8);
    EXPECT_DOUBLE_EQ(s.lastLatencyMs(), 50);
    EXPECT_NEAR(s.framesPerSecond(t0 + std::chrono::milliseconds(400)), 10.0, 1e-6);
}

}  // namespace
}  // namespace vx::viewer
