// One-click navigation (TR §7, fig. 12; navigate.h): the direction, the framing, the clip plane and
// the emphasis, on a synthetic box behind a slab and on the real abdomen CT with its label map.
#include "vx/geometry/navigate.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "render_test_util.h"
#include "support/test_data.h"
#include "vx/io/presets.h"
#include "vx/io/volume_io.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/kernels/segments.h"
#include "vx/volume/segment_stats.h"

namespace vx {
namespace {

constexpr int kBox = 3, kSlab = 7;

Volume makeLabels(const Volume& v, const std::function<int(int, int, int)>& f) {
    Volume l(v.dims, ScalarType::UInt8);
    l.indexToPatient = v.indexToPatient;
    l.spacing = v.spacing;
    auto& vox = l.voxels<std::uint8_t>();
    for (int z = 0; z < v.dims[2]; ++z)
        for (int y = 0; y < v.dims[1]; ++y)
            for (int x = 0; x < v.dims[0]; ++x)
                vox[(std::size_t(z) * v.dims[1] + y) * v.dims[0] + x] = std::uint8_t(f(x, y, z));
    return l;
}

/// A box (label 3) behind a slab (label 7) on its anterior side (−y in LPS, smaller index y): the
/// slab spans the whole volume in x and z, so every view with an anterior component meets it.
struct BoxBehindSlab {
    Volume ct =
        test::makeInt16Volume({40, 40, 24}, {1.0, 1.0, 1.5}, [](int, int, int) { return 40; });
    Volume labels = makeLabels(ct, [](int x, int y, int z) {
        if (x >= 16 && x < 24 && y >= 18 && y < 26 && z >= 8 && z < 16) return kBox;
        return (y >= 8 && y < 11) ? kSlab : 0;
    });
    SegmentStats box() const {
        for (const SegmentStats& s : segmentStatistics(labels))
            if (s.label == kBox) return s;
        return {};
    }
};

int labelAt(const Volume& l, int x, int y, int z) { return int(l.at(x, y, z)); }

double planeAt(const Vec4d& p, const Vec3d& x) { return p.x * x.x + p.y * x.y + p.z * x.z + p.w; }

bool visible(const Navigation& n, const Vec3d& x) {
    for (const Vec4d& p : n.clipPlanes)
        if (!(planeAt(p, x) > 0.0)) return false;
    return true;
}

/// Voxels of `label` met on straight lines from the voxels of `from` to the camera, sampled every
/// 0.25 voxel (an independent check of the occlusion the navigation measured).
int occludersOnTheWay(const Volume& labels, int from, int label, const Navigation& n,
                      bool afterClipping) {
    Mat4d inv;
    EXPECT_TRUE(invert(labels.indexToPatient, inv));
    const Vec3d eye = transformPoint(inv, n.camera.position);
    const auto& d = labels.dims;
    int hits = 0;
    for (int z = 0; z < d[2]; ++z)
        for (int y = 0; y < d[1]; ++y)
            for (int x = 0; x < d[0]; ++x) {
                if (labelAt(labels, x, y, z) != from) continue;
                const Vec3d p0{double(x), double(y), double(z)};
                const Vec3d dir = eye - p0;
                const int steps = int(length(dir) * 4.0);
                for (int k = 1; k < steps; ++k) {
                    const Vec3d p = p0 + dir * (double(k) / steps);
                    const long i = std::lround(p.x), j = std::lround(p.y), m = std::lround(p.z);
                    if (i < 0 || j < 0 || m < 0 || i >= d[0] || j >= d[1] || m >= d[2]) break;
                    if (labelAt(labels, int(i), int(j), int(m)) != label) continue;
                    if (afterClipping && !visible(n, Vec3d{double(i), double(j), double(m)}))
                        continue;
                    ++hits;
                    break;
                }
            }
    return hits;
}

/// No voxel of `label`, nor any point within one voxel of one (its smooth boundary), is clipped.
int clippedVoxelsOf(const Volume& labels, int label, const Navigation& n) {
    int clipped = 0;
    const auto& d = labels.dims;
    for (int z = 0; z < d[2]; ++z)
        for (int y = 0; y < d[1]; ++y)
            for (int x = 0; x < d[0]; ++x) {
                if (labelAt(labels, x, y, z) != label) continue;
                bool ok = true;
                for (int c = 0; c < 27; ++c)
                    ok = ok && visible(n, Vec3d{x + double(c % 3 - 1), y + double(c / 3 % 3 - 1),
                                                z + double(c / 9 - 1)});
                clipped += !ok;
            }
    return clipped;
}

/// The projected extents (pixels) of the box's voxel-centre corners; false if one falls outside.
bool projectBox(const SegmentStats& s, const Mat4d& P, int w, int h, double& extentX,
                double& extentY) {
    double xLo = 1e300, xHi = -1e300, yLo = 1e300, yHi = -1e300;
    bool inside = true;
    for (int c = 0; c < 8; ++c) {
        const Vec3d corner{double((c & 1) ? s.boxMax[0] : s.boxMin[0]),
                           double((c & 2) ? s.boxMax[1] : s.boxMin[1]),
                           double((c & 4) ? s.boxMax[2] : s.boxMin[2])};
        const Vec3d q = projectPoint(P, corner);
        inside = inside && q.x >= 0 && q.x <= w && q.y >= 0 && q.y <= h && q.z > 0 && q.z < 1;
        xLo = std::min(xLo, q.x), xHi = std::max(xHi, q.x), yLo = std::min(yLo, q.y),
        yHi = std::max(yHi, q.y);
    }
    extentX = xHi - xLo;
    extentY = yHi - yLo;
    return inside;
}

TEST(Navigation, CandidatesCoverTheSphereAnteriorFirst) {
    const std::vector<Vec3d> dirs = navigationDirections();
    ASSERT_GE(dirs.size(), 26u);
    EXPECT_NEAR(dirs[0].y, -1.0, 1e-12) << "the first candidate looks from anterior";
    for (std::size_t i = 0; i < dirs.size(); ++i) {
        EXPECT_NEAR(length(dirs[i]), 1.0, 1e-12);
        for (std::size_t j = 0; j < i; ++j)
            EXPECT_GT(length(dirs[i] - dirs[j]), 0.1) << i << " " << j;
    }
    // Every direction on the sphere lies within 35° of a candidate (30° rings, 30° apart).
    for (int k = 0; k < 500; ++k) {
        const double u = test::hashNoise(k, 1, 2), v = test::hashNoise(k, 3, 4) * 3.14159265358979;
        const Vec3d t{std::sqrt(1 - u * u) * std::cos(v), std::sqrt(1 - u * u) * std::sin(v), u};
        double best = -1;
        for (const Vec3d& d : dirs) best = std::max(best, dot(d, t));
        EXPECT_GT(best, std::cos(35.0 * 3.14159265358979 / 180.0)) << k;
    }
    EXPECT_EQ(navigationPrior({0, -1, 0}), 0.0);
    EXPECT_LT(navigationPrior({1, 0, 0}), navigationPrior({0, 1, 0})) << "lateral before posterior";
    EXPECT_LT(navigationPrior({0, 1, 0}), navigationPrior({0, 0, 1}))
        << "posterior before superior";
}

TEST(Navigation, TheChosenDirectionAvoidsTheSlab) {
    const BoxBehindSlab sc;
    const NavigationOptions o{160, 120};
    const Navigation n = navigateToSegment(sc.labels, sc.box(), o, &sc.ct);
    ASSERT_EQ(n.candidates.size(), navigationDirections().size());
    // The anterior view meets the slab; the chosen one does not.
    const Navigation front = navigateFromDirection(sc.labels, sc.box(), {0, -1, 0}, o, &sc.ct);
    EXPECT_GT(occludersOnTheWay(sc.labels, kBox, kSlab, front, false), 400)
        << "the slab hides the box from the front";
    EXPECT_EQ(occludersOnTheWay(sc.labels, kBox, kSlab, n, false), 0)
        << "chosen az " << n.azimuthDeg << " el " << n.elevationDeg;
    EXPECT_GT(front.chosen.occlusion, 1.0);
    EXPECT_LT(n.chosen.cost, front.chosen.cost);
    EXPECT_GE(n.toCamera.y, -1e-9) << "no anterior component";
    // Among the clear views the radiologist's preference decides: lateral (prior 0.25), not
    // posterior (0.5) or from above (1).
    EXPECT_NEAR(std::abs(n.toCamera.x), 1.0, 1e-9)
        << "az " << n.azimuthDeg << " el " << n.elevationDeg;
    EXPECT_NEAR(std::abs(n.azimuthDeg), 90.0, 1e-6);
}

TEST(Navigation, TheClipPlaneCutsTheSlabInFrontAndNoneOfTheBox) {
    const BoxBehindSlab sc;
    const NavigationOptions o{128, 128};
    for (const Vec3d& dir : {Vec3d{0, -1, 0}, Vec3d{0.5, -0.8, 0.33}, Vec3d{-0.3, -0.9, -0.3}}) {
        const Navigation n = navigateFromDirection(sc.labels, sc.box(), dir, o, &sc.ct);
        ASSERT_EQ(n.clipPlanes.size(), 1u);
        EXPECT_GT(occludersOnTheWay(sc.labels, kBox, kSlab, n, false), 100)
            << "the slab lies in front";
        EXPECT_EQ(occludersOnTheWay(sc.labels, kBox, kSlab, n, true), 0) << "and is cut away";
        EXPECT_EQ(clippedVoxelsOf(sc.labels, kBox, n), 0) << "the box stays whole";
        // The plane stands perpendicular to the view, just in front: within two voxels' reach.
        const Vec3d normal{n.clipPlanes[0].x, n.clipPlanes[0].y, n.clipPlanes[0].z};
        EXPECT_NEAR(dot(normalize(normal), normalize(-transformVector(
                                               transpose(sc.labels.indexToPatient), n.toCamera))),
                    1.0, 1e-9);
        double nearest = 1e300;
        const SegmentStats box = sc.box();
        for (int c = 0; c < 8; ++c)
            nearest = std::min(
                nearest,
                planeAt(n.clipPlanes[0], Vec3d{double((c & 1) ? box.boxMax[0] : box.boxMin[0]),
                                               double((c & 2) ? box.boxMax[1] : box.boxMin[1]),
                                               double((c & 4) ? box.boxMax[2] : box.boxMin[2])}));
        EXPECT_GT(nearest, 0.0);
        EXPECT_LT(nearest, 3.5)
            << "the plane hugs the box's front corner (one voxel's reach along each axis)";
    }
}

TEST(Navigation, TheBoxFillsTheImageWithAMargin) {
    const BoxBehindSlab sc;
    for (const auto& [w, h] : {std::pair{160, 120}, std::pair{100, 200}, std::pair{64, 64}}) {
        const Navigation n = navigateToSegment(sc.labels, sc.box(), {w, h});
        double ex = 0, ey = 0;
        EXPECT_TRUE(projectBox(sc.box(), n.projection, w, h, ex, ey)) << w << "x" << h;
        // The corners of the cells (half a voxel out) fill 85 % of the limiting side; the
        // voxel-centre corners a little less; the near-corner guard may pull back to 92.5 %.
        const double fill = std::max(ex / w, ey / h);
        EXPECT_GT(fill, 0.7) << w << "x" << h;
        EXPECT_LT(fill, 0.85 + 1e-9) << w << "x" << h;
        // It looks at the centre of the box.
        const Vec3d c = projectPoint(n.projection, Vec3d{20 - 0.5, 22 - 0.5, 12 - 0.5});
        EXPECT_NEAR(c.x, 0.5 * w, 1e-6 * w);
        EXPECT_NEAR(c.y, 0.5 * h, 1e-6 * h);
    }
}

TEST(Navigation, EmphasisKeepsTheTargetAndFadesTheRest) {
    const TransferFunction frame({{0, 0.2, 0.1, 0.1, 0.05}, {100, 0.6, 0.5, 0.3, 0.2}}, 2.0);
    const TransferFunction own({{0, 0.4, 0.4, 0.0, 0.0}}, 2.0);
    const auto tfs =
        emphasiseSegment(kBox, {0, kBox, kSlab, 9}, frame, {{kBox, own}, {9, own}}, 0.15, {kSlab});
    ASSERT_EQ(tfs.size(), 3u) << "0 and 9 faded, the box its own; the hidden slab left out";
    EXPECT_EQ(tfs[0].label, 0);
    EXPECT_NEAR(tfs[0].tf.points()[1].a, 0.09, 1e-12);
    EXPECT_NEAR(tfs[0].tf.points()[1].r, 0.075, 1e-12);
    EXPECT_EQ(tfs[0].tf.unitDistance(), 2.0);
    EXPECT_EQ(tfs[1].label, kBox);
    EXPECT_TRUE(tfs[1].tf == own);
    EXPECT_EQ(tfs[2].label, 9);
    EXPECT_NEAR(tfs[2].tf.points()[0].a, 0.06, 1e-12);
    EXPECT_TRUE(emphasiseSegment(kBox, {0, kBox}, frame).size() == 1u)
        << "the target takes the frame TF";
    EXPECT_THROW(withOpacityScaled(frame, 1.5), std::invalid_argument);
    EXPECT_THROW(withOpacityScaled(frame, -0.1), std::invalid_argument);
}

TEST(Navigation, BadInputIsAClearError) {
    const BoxBehindSlab sc;
    SegmentStats empty = sc.box();
    empty.voxels = 0;
    EXPECT_THROW(navigateToSegment(sc.labels, empty), std::invalid_argument);
    EXPECT_THROW(navigateToSegment(sc.ct, sc.box()), std::invalid_argument)
        << "an int16 'label map'";
    EXPECT_THROW(navigateToSegment(sc.labels, sc.box(), {0, 10}), std::invalid_argument);
    EXPECT_THROW(navigateFromDirection(sc.labels, sc.box(), {0, 0, 0}), std::invalid_argument);
    SegmentStats outside = sc.box();
    outside.boxMax[0] = 99;
    EXPECT_THROW(navigateToSegment(sc.labels, outside), std::invalid_argument);
    const Volume other =
        test::makeInt16Volume({40, 40, 23}, {1.0, 1.0, 1.5}, [](int, int, int) { return 0; });
    EXPECT_THROW(navigateToSegment(sc.labels, sc.box(), {}, &other), std::invalid_argument)
        << "a CT on another grid";
}

// ---- the real abdomen CT and its 31-label map
// ----------------------------------------------------

struct Abdomen {
    Volume ct, labels;
    std::vector<SegmentStats> stats;
};

const Abdomen* abdomen() {
    static const std::unique_ptr<Abdomen> a = []() -> std::unique_ptr<Abdomen> {
        const auto dicom = test::unpackedDataDir() / "ct_abdomen_organs_dicom_seg" / "dicom";
        const auto dir = test::sharedDataDir() / "ct_abdomen_organs_dicom_seg";
        if (!std::filesystem::is_directory(dicom) || !std::filesystem::exists(dir / "labels.nrrd"))
            return nullptr;
        auto p = std::make_unique<Abdomen>();
        p->ct = loadVolume(dicom);
        p->labels = loadLabelMap(dir / "labels.nrrd", p->ct);
        p->stats = segmentStatistics(p->labels);
        readLabelNames(dir / "labels.csv", p->stats);
        return p;
    }();
    return a.get();
}

#define VX_REQUIRE_ABDOMEN()                                                           \
    VX_REQUIRE_SHARED_DATA();                                                          \
    if (abdomen() == nullptr)                                                          \
    GTEST_SKIP() << "the abdomen CT is not unpacked under " << test::unpackedDataDir() \
                 << " (ctest runs the unpack_test_data fixture first)"

const SegmentStats& organ(const Abdomen& a, const std::string& name) {
    const auto it = std::find_if(a.stats.begin(), a.stats.end(),
                                 [&](const SegmentStats& s) { return s.name == name; });
    if (it == a.stats.end()) throw std::runtime_error(name + " is not in labels.csv");
    return *it;
}

/// Pixels whose ray, clipped as the frame clips it, runs through at least two voxels' length of
/// `label` (sampled every half voxel, nearest): the segment's mask projected through P.
std::vector<std::uint8_t> projectedMask(const Volume& labels, int label, const Mat4d& P, int w,
                                        int h, const std::vector<Vec4d>& planes) {
    Mat4d inv;
    EXPECT_TRUE(invert(P, inv));
    const auto& d = labels.dims;
    const auto& lab = labels.voxels<std::uint8_t>();
    std::vector<std::uint8_t> mask(std::size_t(w) * std::size_t(h), 0);
    for (int py = 0; py < h; ++py)
        for (int px = 0; px < w; ++px) {
            Ray<double> r;
            Interval<double> t = generateRay(inv, px, py, r);
            t = clipRay(r, d[0], d[1], d[2], planes.data(), int(planes.size()), t);
            int inside = 0;
            for (double l = t.t0; l <= t.t1 && inside < 4; l += 0.5) {
                const Vec3d p = r.origin + r.dir * l;
                const long x = std::lround(p.x), y = std::lround(p.y), z = std::lround(p.z);
                if (x < 0 || y < 0 || z < 0 || x >= d[0] || y >= d[1] || z >= d[2]) continue;
                inside +=
                    lab[(std::size_t(z) * d[1] + std::size_t(y)) * d[0] + std::size_t(x)] == label;
            }
            mask[std::size_t(py) * w + px] = inside >= 4;
        }
    return mask;
}

bool pixelDiffers(const std::vector<float>& a, const std::vector<float>& b, std::size_t px) {
    for (int c = 0; c < 4; ++c)
        if (std::abs(a[4 * px + std::size_t(c)] - b[4 * px + std::size_t(c)]) > 1.0f / 255.0f)
            return true;
    return false;
}

TEST(NavigationAbdomen, OrgansAreFramedFromAClearSideAndNoneOfThemIsClipped) {
    VX_REQUIRE_ABDOMEN();
    const Abdomen& a = *abdomen();
    const int w = 160, h = 128;
    for (const char* name : {"liver", "spleen", "pancreas", "stomach"}) {
        const SegmentStats& s = organ(a, name);
        const Navigation n = navigateToSegment(a.labels, s, {w, h}, &a.ct);
        double ex = 0, ey = 0;
        EXPECT_TRUE(projectBox(s, n.projection, w, h, ex, ey)) << name;
        std::printf(
            "%s: az %.0f el %.0f occlusion %.1f mm, extents %.2f %.2f of the smaller side\n", name,
            n.azimuthDeg, n.elevationDeg, n.chosen.occlusion, ex / std::min(w, h),
            ey / std::min(w, h));
        EXPECT_GE(std::max(ex, ey), 0.6 * std::min(w, h)) << name;
        EXPECT_EQ(clippedVoxelsOf(a.labels, s.label, n), 0) << name;
        for (const NavigationCandidate& c : n.candidates) EXPECT_GE(c.cost, n.chosen.cost) << name;
    }
}

TEST(NavigationAbdomen, ANavigatedRenderShowsTheOrganOverMuchOfTheImage) {
    VX_REQUIRE_ABDOMEN();
    const Abdomen& a = *abdomen();
    const int w = 128, h = 128;
    const TransferFunction tf = TransferFunction::load(findPreset("ct-soft-tissue"));
    CpuRenderer r(a.ct, 0);
    r.setLabels(a.labels);
    const SegmentLabels present(a.labels);
    for (const char* name : {"liver", "spleen", "pancreas"}) {
        const SegmentStats& s = organ(a, name);
        const Navigation n = navigateToSegment(a.labels, s, {w, h}, &a.ct);
        RenderOptions o;
        o.width = w;
        o.height = h;
        o.projection = n.projection;
        o.clipPlanes = n.clipPlanes;
        o.shade = o.preintegrate = true;
        for (const LabelTf& l : emphasiseSegment(s.label, present.labels(), tf))
            o.segmentTfs.push_back({l.label, l.tf});
        std::vector<float> shown, hidden;
        r.render(o, tf, shown);
        o.hiddenLabels = {s.label};
        r.render(o, tf, hidden);
        const auto mask = projectedMask(a.labels, s.label, n.projection, w, h, n.clipPlanes);
        int covered = 0, coveredChanged = 0;
        for (std::size_t px = 0; px < mask.size(); ++px) {
            covered += mask[px];
            coveredChanged += mask[px] && pixelDiffers(shown, hidden, px);
        }
        // The same organ seen along z with the whole volume framed (segments_test's projection).
        const Mat4d axial = test::axisAlignedProjection(a.ct.dims, w, h);
        const auto axialMask = projectedMask(a.labels, s.label, axial, w, h, {});
        const int axialCovered = int(std::count(axialMask.begin(), axialMask.end(), 1));
        std::printf("%s: covered %d of %d (%.1f %%), changed %d; axial %d\n", name, covered, w * h,
                    100.0 * covered / (w * h), coveredChanged, axialCovered);
        // Wherever the organ projects, it shows: the plane cut what lay in front, the rest is
        // faded.
        EXPECT_GE(coveredChanged, int(0.98 * covered)) << name;
        // Framed, it covers far more of the image than in a view of the whole volume: its box is
        // at most half the volume's width here, so framing magnifies its area at least ~3×.
        EXPECT_GE(covered, 3 * axialCovered) << name;
        // And a good share of the image: the box's larger extent fills 85 %; the thin, curved
        // pancreas covers about a tenth of its box's projection (6 % of the image), the liver 40 %.
        EXPECT_GE(covered, w * h / 20) << name;
    }
}

}  // namespace
}  // namespace vx
