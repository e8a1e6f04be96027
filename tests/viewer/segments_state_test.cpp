// The viewer's segments without a window (issue 8): the script's segment commands, visibility
// (hide, show, solo, all) as hidden labels, opacity, colour and focus as segment TFs, and one-click
// navigation as navigate.h chooses it on the segments' boxes. No Qt, no server.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <functional>

#include "state/script.h"
#include "state/view_state.h"
#include "viewer_test_util.h"

namespace vx::viewer {
namespace {

VolumeGeometry volume() { return test::torsoLikeVolume("labelled"); }

SegmentStats segment(int label, const char* name, std::array<int, 3> lo, std::array<int, 3> hi) {
    SegmentStats s;
    s.label = label;
    s.name = name;
    s.colour = labelColour(label);
    s.boxMin = lo;
    s.boxMax = hi;
    s.voxels = 1;
    for (std::size_t a = 0; a < 3; ++a) s.voxels *= std::uint64_t(hi[a] - lo[a] + 1);
    return s;
}

/// A small organ (3) in front of (anterior to, lower y) a large one (7), and a third (12).
std::vector<SegmentStats> organs() {
    return {segment(3, "kidney", {20, 4, 6}, {30, 14, 12}),
            segment(7, "liver", {10, 18, 2}, {50, 40, 17}),
            segment(12, "spleen", {52, 20, 8}, {60, 30, 14})};
}

ViewState labelledState() {
    ViewState s;
    s.volume = volume();
    s.camera = namedViewCamera(NamedView{30, 20, 1}, s.volume, 80, 60);
    s.tf = TransferFunction(
        {{-1000, 0, 0, 0, 0}, {0, 0.2, 0.2, 0.1, 0.05}, {1000, 0.8, 0.7, 0.6, 0.5}}, 1.0, "frame");
    s.segments = segmentsOf(organs());
    return s;
}

std::string errorOf(const std::function<void()>& f) {
    try {
        f();
    } catch (const std::invalid_argument& e) {
        return e.what();
    }
    return "(no error)";
}

TEST(SegmentScript, ParsesTheSegmentCommands) {
    const auto cmds = parseScript(
        "open *\n"
        "segment hide 5   # the liver\n"
        "segment show 0\n"
        "segment solo 12\n"
        "segment all\n"
        "navigate 7\n"
        "segment colour on\n");
    using K = ScriptCommand::Kind;
    ASSERT_EQ(cmds.size(), 7u);
    EXPECT_EQ(cmds[1].kind, K::Segment);
    EXPECT_EQ(cmds[1].word, "hide");
    EXPECT_EQ(cmds[1].args, std::vector<double>{5});
    EXPECT_EQ(cmds[1].line, 2);
    EXPECT_EQ(cmds[2].word, "show");
    EXPECT_EQ(cmds[2].args, std::vector<double>{0});
    EXPECT_EQ(cmds[3].word, "solo");
    EXPECT_EQ(cmds[3].args, std::vector<double>{12});
    EXPECT_EQ(cmds[4].kind, K::Segment);
    EXPECT_EQ(cmds[4].word, "all");
    EXPECT_TRUE(cmds[4].args.empty());
    EXPECT_EQ(cmds[5].kind, K::Navigate);
    EXPECT_EQ(cmds[5].args, std::vector<double>{7});
    EXPECT_EQ(cmds[6].kind, K::Segment);
    EXPECT_EQ(cmds[6].word, "colour");
    EXPECT_TRUE(cmds[6].flag);
}

TEST(SegmentScript, BadSegmentLinesAreReportedWithTheirNumber) {
    using Bad = test::BadScriptLine;
    for (const Bad& c :
         {Bad{"open *\nsegment 5\n", 2, "usage: segment show|hide|solo ID, segment all, or"},
          Bad{"segment hide\n", 1, "usage: segment"},
          Bad{"segment hide 3 4\n", 1, "usage: segment"},
          Bad{"# c\nsegment blink 3\n", 2, "unknown segment action 'blink'"},
          Bad{"segment hide liver\n", 1, "'liver' is not a number"},
          Bad{"segment show 1.5\n", 1, "whole number in [0, 65535]"},
          Bad{"segment solo -2\n", 1, "whole number in [0, 65535]"},
          Bad{"segment show 70000\n", 1, "whole number in [0, 65535]"},
          Bad{"segment all 3\n", 1, "usage: segment all"},
          Bad{"segment colour\n", 1, "usage: segment colour on|off"},
          Bad{"segment colour red\n", 1, "expected on or off, not 'red'"},
          Bad{"navigate\n", 1, "usage: navigate ID"},
          Bad{"open *\n\nnavigate 0\n", 3, "not the background"},
          Bad{"navigate spleen\n", 1, "'spleen' is not a number"}}) {
        test::expectScriptError(c);
    }
}

TEST(SegmentState, HideShowSoloAndAllSetTheHiddenLabels) {
    SegmentsState s = segmentsOf(organs());
    ASSERT_EQ(s.looks.size(), 4u);
    EXPECT_EQ(s.looks[0].label, 0) << "the background comes first";
    EXPECT_EQ(s.looks[2].name, "liver");
    EXPECT_TRUE(hiddenLabels(s).empty()) << "everything shown at first";

    setSegmentVisible(s, 7, false);
    EXPECT_EQ(hiddenLabels(s), (std::vector<std::uint32_t>{7}));
    setSegmentVisible(s, 0, false);
    EXPECT_EQ(hiddenLabels(s), (std::vector<std::uint32_t>{0, 7}));
    setSegmentVisible(s, 7, true);
    EXPECT_EQ(hiddenLabels(s), (std::vector<std::uint32_t>{0}));

    // Solo hides every other label, the background too; showing 0 brings the background back.
    soloSegment(s, 12);
    EXPECT_EQ(hiddenLabels(s), (std::vector<std::uint32_t>{0, 3, 7}));
    setSegmentVisible(s, 0, true);
    EXPECT_EQ(hiddenLabels(s), (std::vector<std::uint32_t>{3, 7}));

    s.focus = 12;
    showAllSegments(s);
    EXPECT_TRUE(hiddenLabels(s).empty());
    EXPECT_EQ(s.focus, -1) << "all: nothing in focus";
}

TEST(SegmentState, UnknownLabelsAreAClearErrorAndChangeNothing) {
    SegmentsState s = segmentsOf(organs());
    setSegmentVisible(s, 3, false);
    const std::string e = errorOf([&] { setSegmentVisible(s, 99, false); });
    EXPECT_NE(e.find("no segment 99"), std::string::npos) << e;
    EXPECT_NE(e.find("its labels: 3, 7, 12; 0 is the background"), std::string::npos) << e;
    EXPECT_NE(errorOf([&] { soloSegment(s, 4); }).find("no segment 4"), std::string::npos);
    EXPECT_EQ(hiddenLabels(s), (std::vector<std::uint32_t>{3})) << "a bad solo hid nothing";

    // Runs of labels are given as ranges.
    std::vector<SegmentStats> many;
    for (int label = 1; label <= 31; ++label)
        many.push_back(segment(label, "o", {0, 0, 0}, {1, 1, 1}));
    many.push_back(segment(40, "o", {0, 0, 0}, {1, 1, 1}));
    SegmentsState m = segmentsOf(many);
    EXPECT_NE(errorOf([&] { segmentLook(m, 33); }).find("its labels: 1–31, 40;"), std::string::npos)
        << errorOf([&] { segmentLook(m, 33); });

    SegmentsState none = segmentsOf({});
    EXPECT_TRUE(none.empty());
    EXPECT_NE(errorOf([&] { setSegmentVisible(none, 1, false); }).find("no label map"),
              std::string::npos);
}

TEST(SegmentState, CompositeRequestsCarryTheSegmentsAndTheScalarModesNone) {
    ViewState s = labelledState();
    EXPECT_TRUE(toRenderRequest(s, {80, 60, false, 0.5f}, 1).hiddenLabels.empty());
    setSegmentVisible(s.segments, 3, false);
    segmentLook(s.segments, 12).opacity = 0.5;
    const net::RenderRequest q = toRenderRequest(s, {80, 60, false, 0.5f}, 1);
    EXPECT_EQ(q.hiddenLabels, (std::vector<std::uint32_t>{3}));
    ASSERT_EQ(q.segmentTfs.size(), 1u);
    EXPECT_EQ(q.segmentTfs[0].label, 12u);
    EXPECT_EQ(q.segmentTfs[0].tfId, kFirstSegmentTfId);
    s.mode = net::Mode::Maximum;  // the server refuses segments in the scalar modes
    const net::RenderRequest mip = toRenderRequest(s, {80, 60, false, 0.5f}, 1);
    EXPECT_TRUE(mip.hiddenLabels.empty());
    EXPECT_TRUE(mip.segmentTfs.empty());
}

TEST(SegmentState, OpacityColourAndFocusBecomeDistinctSegmentTfs) {
    const ViewState base = labelledState();
    const TransferFunction& frame = base.tf;
    EXPECT_TRUE(segmentTfPlan(base.segments, frame).labels.empty())
        << "every label on the frame TF";

    SegmentsState s = base.segments;
    segmentLook(s, 7).opacity = 0.4;
    SegmentTfPlan plan = segmentTfPlan(s, frame);
    ASSERT_EQ(plan.tfs.size(), 1u);
    EXPECT_EQ(plan.tfs[0], withOpacityScaled(frame, 0.4));
    ASSERT_EQ(plan.labels.size(), 1u);
    EXPECT_EQ(plan.labels[0].label, 7u);
    EXPECT_EQ(plan.labels[0].tfId, kFirstSegmentTfId);

    // Colour by segment: each segment its colour over the frame TF's opacities, the background not.
    s.colourBySegment = true;
    plan = segmentTfPlan(s, frame);
    ASSERT_EQ(plan.labels.size(), 3u);
    EXPECT_EQ(plan.tfs.size(), 3u);
    for (const net::SegmentTfId& l : plan.labels) {
        const TransferFunction& tf = plan.tfs[l.tfId - kFirstSegmentTfId];
        const Vec3d c = segmentLook(s, int(l.label)).colour;
        const double scale = l.label == 7 ? 0.4 : 1.0;
        ASSERT_EQ(tf.points().size(), frame.points().size());
        for (std::size_t i = 0; i < tf.points().size(); ++i) {
            const TfPoint& p = tf.points()[i];
            EXPECT_NEAR(p.a, frame.points()[i].a * scale, 1e-12);
            EXPECT_NEAR(p.r, c.x * p.a, 1e-12);
            EXPECT_NEAR(p.b, c.z * p.a, 1e-12);
        }
        EXPECT_EQ(tf.unitDistance(), frame.unitDistance()) << "the server requires the frame's";
    }

    // Focus (navigation): the target keeps its TF; the others, background included, fade and
    // share one TF; hidden labels stay hidden and get none.
    s = base.segments;
    setSegmentVisible(s, 12, false);
    s.focus = 3;
    plan = segmentTfPlan(s, frame);
    ASSERT_EQ(plan.tfs.size(), 1u);
    EXPECT_EQ(plan.tfs[0], withOpacityScaled(frame, kFocusFade));
    ASSERT_EQ(plan.labels.size(), 2u);
    EXPECT_EQ(plan.labels[0].label, 0u);
    EXPECT_EQ(plan.labels[1].label, 7u);
    EXPECT_EQ(plan.labels[0].tfId, plan.labels[1].tfId);
}

TEST(SegmentState, TheBoxLabelMapPaintsEachBoxTheTargetLastAndWhole) {
    const VolumeGeometry g = volume();
    const Volume map = boxLabelMap(g, organs(), 7);
    EXPECT_EQ(map.dims, g.dims);
    EXPECT_EQ(map.type(), ScalarType::UInt8);
    EXPECT_NEAR(map.spacing.z, 3.0, 1e-12);
    const auto& v = map.voxels<std::uint8_t>();
    auto at = [&](int x, int y, int z) {
        return v[(std::size_t(z) * 48 + std::size_t(y)) * 64 + std::size_t(x)];
    };
    EXPECT_EQ(at(25, 10, 8), 3);
    EXPECT_EQ(at(30, 30, 10), 7);
    EXPECT_EQ(at(56, 25, 10), 12);
    EXPECT_EQ(at(2, 2, 2), 0);
    // Where the kidney's box meets the liver's, the target (7) holds it whole.
    const Volume kidneyFirst = boxLabelMap(
        g, {segment(3, "a", {0, 0, 0}, {20, 20, 10}), segment(7, "b", {10, 10, 5}, {30, 30, 15})},
        3);
    EXPECT_EQ(kidneyFirst.voxels<std::uint8_t>()[(std::size_t(7) * 48 + 15) * 64 + 15], 3);
    const Volume wide = boxLabelMap(g, {segment(300, "c", {0, 0, 0}, {1, 1, 1})}, 300);
    EXPECT_EQ(wide.type(), ScalarType::UInt16);
}

TEST(SegmentState, ClipPlanesConvertBetweenVolumeAndPatientSpace) {
    const VolumeGeometry g = volume();
    const Vec4d plane{0.3, -0.6, 0.74, -12.5};
    const Vec3d near = patientCentre(g);
    const ClipPlane p = clipPlaneFromVolumeSpace(plane, g.indexToPatient, near);
    EXPECT_NEAR(length(p.normal), 1.0, 1e-12);
    EXPECT_LT(length(p.origin - near - p.normal * dot(p.normal, p.origin - near)), 1e-9)
        << "the origin is the plane's point nearest `near`";
    const Vec4d back = planeInVolumeSpace(p, g.indexToPatient);
    const double scale = back.x / plane.x;  // the same plane up to a positive factor
    EXPECT_GT(scale, 0);
    for (int i = 0; i < 4; ++i)
        EXPECT_NEAR(back[i], plane[i] * scale, 1e-9 * (1 + std::abs(plane[i])));
}

TEST(SegmentState, NavigateSetsCameraAndClipPlaneAsNavigateHChoosesThem) {
    ViewState s = labelledState();
    s.clipPlanes.push_back(quickPlane(QuickPlane::Sagittal, 0.1, s.volume));
    setSegmentVisible(s.segments, 3, false);
    const Navigation n = navigateTo(s, 3, 80, 60);

    NavigationOptions o;
    o.width = 80;
    o.height = 60;
    const SegmentStats kidney = organs()[0];
    const Navigation expected = navigateToSegment(boxLabelMap(s.volume, organs(), 3), kidney, o);
    EXPECT_LT(length(n.toCamera - expected.toCamera), 1e-12);
    EXPECT_LT(length(s.camera.position - expected.camera.position), 1e-9);
    EXPECT_LT(length(s.camera.focalPoint - expected.camera.focalPoint), 1e-9);
    EXPECT_LT(length(s.camera.viewUp - expected.camera.viewUp), 1e-12);
    EXPECT_EQ(s.camera.viewAngleDeg, 30.0);
    // The liver's box lies behind the kidney seen from the front, so the front view is clear.
    EXPECT_NEAR(n.azimuthDeg, 0.0, 1e-9);
    EXPECT_NEAR(n.elevationDeg, 0.0, 1e-9);

    // The clip planes are navigation's one plane (the sagittal one is gone), which keeps every
    // corner of the segment's box and cuts what lies in front of it.
    ASSERT_EQ(s.clipPlanes.size(), 1u);
    const Vec4d pi = planeInVolumeSpace(s.clipPlanes[0], s.volume.indexToPatient);
    const Vec4d& want = expected.clipPlanes.at(0);
    for (int i = 0; i < 4; ++i)
        EXPECT_NEAR(pi[i] / length(pi.xyz()), want[i] / length(want.xyz()), 1e-9);
    for (int c = 0; c < 8; ++c) {
        const Vec3d corner{double((c & 1) ? kidney.boxMax[0] : kidney.boxMin[0]),
                           double((c & 2) ? kidney.boxMax[1] : kidney.boxMin[1]),
                           double((c & 4) ? kidney.boxMax[2] : kidney.boxMin[2])};
        EXPECT_GT(dot(pi, Vec4d(corner, 1.0)), 0.0) << "corner " << c;
    }
    EXPECT_LT(dot(pi, Vec4d(Vec3d{25, 0, 9}, 1.0)), 0.0) << "the volume's front face is cut";

    // The segment is shown and in focus: the others fade in the request.
    EXPECT_EQ(s.segments.focus, 3);
    EXPECT_TRUE(hiddenLabels(s.segments).empty());
    const net::RenderRequest q = toRenderRequest(s, {80, 60, false, 0.5f}, kFrameTfId);
    EXPECT_EQ(q.clipPlanes.size(), 1u);
    ASSERT_EQ(q.segmentTfs.size(), 3u);
    for (const net::SegmentTfId& l : q.segmentTfs) EXPECT_NE(l.label, 3u);

    // Bad targets change nothing.
    const CameraParams before = s.camera;
    EXPECT_NE(errorOf([&] { navigateTo(s, 99, 80, 60); }).find("no segment 99"), std::string::npos);
    EXPECT_NE(errorOf([&] { navigateTo(s, 0, 80, 60); }).find("background"), std::string::npos);
    EXPECT_EQ(s.camera.position.x, before.position.x);
    ViewState closed;
    EXPECT_NE(errorOf([&] { navigateTo(closed, 3, 80, 60); }).find("no series is open"),
              std::string::npos);
}

TEST(SegmentState, TheServersNavigationIsUsedFromProtocol13AndAppliedAsTheLocalOne) {
    // 1.3 servers navigate (Navigate); older ones leave it to the viewer's boxes.
    EXPECT_FALSE(serverNavigates(-1));
    EXPECT_FALSE(serverNavigates(2));
    EXPECT_TRUE(serverNavigates(3));
    EXPECT_TRUE(serverNavigates(4));

    // A server's answer (here the boxes' navigation, sent as the server sends it) applied to the
    // state sets what navigateTo sets.
    ViewState local = labelledState();
    const Navigation n = navigateTo(local, 7, 80, 60);
    net::NavigationResult r;
    r.label = 7;
    r.projection = n.projection;
    r.clipPlanes = n.clipPlanes;
    r.camera = n.camera;
    r.azimuthDeg = n.azimuthDeg;
    r.elevationDeg = n.elevationDeg;
    r.occlusionMm = n.chosen.occlusion;
    ViewState served = labelledState();
    served.clipPlanes.push_back(quickPlane(QuickPlane::Axial, 0.3, served.volume));
    setSegmentVisible(served.segments, 7, false);
    const Navigation fromServer = navigationFromServer(r);
    EXPECT_LT(length(fromServer.toCamera - n.toCamera), 1e-12);
    EXPECT_DOUBLE_EQ(fromServer.chosen.occlusion, n.chosen.occlusion);
    applyNavigation(served, fromServer);
    EXPECT_EQ(served.camera.position.x, local.camera.position.x);
    EXPECT_EQ(served.camera.position.y, local.camera.position.y);
    EXPECT_EQ(served.camera.position.z, local.camera.position.z);
    EXPECT_EQ(served.clipPlanes, local.clipPlanes) << "the server's planes replace the axial one";
    EXPECT_EQ(served.segments.focus, 7);
    EXPECT_TRUE(segmentLook(served.segments, 7).visible) << "navigating shows the segment";

    // The target is checked before anything is asked of a server.
    EXPECT_NE(errorOf([&] { navigationTarget(served, 0); }).find("background"), std::string::npos);
    EXPECT_NE(errorOf([&] { navigationTarget(served, 99); }).find("99"), std::string::npos);
    r.label = 99;
    EXPECT_NE(errorOf([&] { applyNavigation(served, navigationFromServer(r)); }).find("99"), std::string::npos);
}

}  // namespace
}  // namespace vx::viewer
