// Geometry stress (issue 4): rays along axes and faces, grazing, through edges and corners;
// cameras on a face, inside, at the centre, with the volume behind the near plane; extreme fields
// of view and near/far ratios; large patient translations; distant cameras; nearly singular P.
// Oracle: a constant volume under a flat TF, where each pixel's α depends only on how many samples
// its chord holds, computed here from the camera's own parameters (not from P⁻¹).

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <deque>
#include <iomanip>
#include <sstream>
#include <stdexcept>
#include <string>
#include <tuple>

#include "stress_tolerances.h"
#include "stress_util.h"

namespace vx::stress {
namespace {

// Tolerance on α and colour of a constant-volume pixel: float32 blending of ≤ ~300 samples
// accumulates ≤ ~300 · 2⁻²⁴ ≈ 2e-5 in the worst case (measured ≤ 2e-6); float64 is far below.
// A wrong sample count changes α by a′·(1 − α) ≥ 1e-3 here, 50× more.
constexpr float kConstTol = 2e-5f;
// Flat TF: α per mm and grey (pre-multiplied colour = grey·α).
constexpr double kAlpha = 0.05, kGrey = 0.5;

std::string sci(double v) {
    std::ostringstream s;
    s << std::scientific << std::setprecision(1) << v;
    return s.str();
}

// Case names built at run time live as long as the suite (gtest keeps the parameters).
const char* keepName(std::string s) {
    static std::deque<std::string> names;
    names.push_back(std::move(s));
    return names.back().c_str();
}

struct Options {
    bool float64;
    bool skip;
};

std::vector<Options> allOptions() {
    return {{false, false}, {false, true}, {true, false}, {true, true}};
}

RenderOptions baseOptions(const Mat4d& p, int w, int h, const Options& opt) {
    RenderOptions o;
    o.projection = p;
    o.width = w;
    o.height = h;
    o.ertThreshold = 1.0f;  // off: every sample counts in the oracle
    o.float64 = opt.float64;
    o.skip = opt.skip;
    o.brickSizes = {2, 4};  // many brick faces: stresses the DDA on the same rays
    return o;
}

std::string optName(const Options& opt) {
    return std::string(opt.float64 ? "f64" : "f32") + (opt.skip ? "+skip" : "");
}

// ---- affine cameras -----------------------------------------------------------------------------

struct AffineCase {
    const char* name;
    std::array<int, 3> dims;
    Vec3d spacing;
    AffineCamera cam;
    int w, h;
    double eps;   ///< box tolerance of the oracle, index units (rounding of P⁻¹)
    int minHits;  ///< pixels that must surely hit the box
};

std::vector<AffineCase> affineCases() {
    std::vector<AffineCase> cs;
    const std::array<int, 3> d{7, 6, 5};
    const char* axisNames[6] = {"+x", "-x", "+y", "-y", "+z", "-z"};
    for (int w = 0; w < 3; ++w) {
        for (int s : {1, -1}) {
            const AffineCamera c = axisCamera(d, w, s);
            const int u = (w + 1) % 3, v = (w + 2) % 3;
            // Every pixel centre is a voxel column, the outer ones lie in the faces and edges.
            cs.push_back(
                {axisNames[2 * w + (s < 0)], d, {1, 1, 1}, c, d[u], d[v], 0.0, d[u] * d[v]});
        }
    }
    {  // Parallel to the faces z = 0 and z = 4: direction (1, 1, 0); rows py sit at z = py.
        AffineCamera c{};
        c.ex = Vec3d{0.5, -0.5, 0};
        c.ey = Vec3d{0, 0, 1};
        // x − y = px − 7.9 is never an integer: no ray touches a vertical edge at a single point.
        c.origin = Vec3d{-1.0 - 8.5 * 0.5 + 0.1, -1.0 + 8.5 * 0.5, -0.5};
        c.ez = Vec3d{10, 10, 0};
        cs.push_back({"parallelToFacesXY", d, {1, 1, 1}, c, 17, 5, 0.0, 17});
    }
    for (double tilt : {1e-9, -1e-9, 1e-15}) {  // grazing: rays skim z = 0 at a tiny angle
        AffineCamera c{};
        c.ex = Vec3d{0, 0.25, 0};
        c.ey = Vec3d{0, 0, 0.25};
        c.origin = Vec3d{-1, -0.125, -0.125};  // column py = 0 → z = 0 at the entry
        c.ez = Vec3d{9, 0, 9 * tilt};
        cs.push_back({keepName("grazing" + sci(tilt)), d, {1, 1, 1}, c, 24, 20, 1e-8, 250});
    }
    {  // Pixel (8, 8) runs along the main diagonal, corner (0,0,0) to corner (6,6,6).
        const int n = 7;
        AffineCamera c{};
        c.ex = Vec3d{0.7, -0.7, 0};
        c.ey = Vec3d{0.4, 0.4, -0.8};
        c.ez = Vec3d{n + 1.0, n + 1.0, n + 1.0};
        c.origin = Vec3d{-1, -1, -1} - c.ex * 8.5 - c.ey * 8.5;
        cs.push_back({"throughCorners", {n, n, n}, {1, 1, 1}, c, 17, 17, 1e-9, 50});
    }
    {  // Column 8 touches the edge x = y = 0 only (direction (1, −1, 0)): one sample or none.
        AffineCamera c{};
        c.ex = Vec3d{0.5, 0.5, 0};
        c.ey = Vec3d{0, 0, 1};
        c.ez = Vec3d{-8, 8, 0};
        c.origin = Vec3d{4, -4, -0.5} - c.ex * 8.5;
        cs.push_back({"touchingEdge", d, {1, 1, 1}, c, 17, 5, 1e-9, 20});
    }
    {  // Anisotropic CT spacing 0.3 × 0.3 × 10 mm, oblique orthographic view.
        AffineCamera c{};
        c.ex = Vec3d{0.6, -0.3, 0.05};
        c.ey = Vec3d{0.1, 0.2, -0.35};
        c.ez = Vec3d{20, 20, 12};
        c.origin = Vec3d{-7, -7, -2} - c.ex * 12.0 - c.ey * 12.0 + Vec3d{3, 3, 2.5};
        cs.push_back({"anisotropic0.3x0.3x10", {12, 12, 6}, {0.3, 0.3, 10}, c, 24, 24, 1e-9, 40});
    }
    for (double far : {1e2, 1e4, 1e6}) {  // orthographic, near plane far in front of the box
        AffineCamera c = axisCamera({9, 9, 9}, 2, 1);
        c.origin.z = -far;
        c.ez.z = 2 * far;
        c.ex = Vec3d{0.9, 0.13, 0};  // oblique in x so columns are not all alike
        c.ey = Vec3d{0, 0.9, 0.05};
        cs.push_back({keepName("distantNearPlane1e" + std::to_string(int(std::log10(far)))),
                      {9, 9, 9},
                      {1, 1, 1},
                      c,
                      9,
                      9,
                      1e-9 * far,
                      40});
    }
    return cs;
}

class AffineGeometry : public ::testing::TestWithParam<AffineCase> {};

TEST_P(AffineGeometry, ConstantVolumeMatchesChordOracle) {
    VX_STRESS_REQUIRE_BACKEND();
    const AffineCase& c = GetParam();
    const Volume vol = makeVolume(c.dims, c.spacing, [](int, int, int) { return 100; });
    StressRenderer r(vol, 2);
    for (const Options& opt : allOptions()) {
        RenderOptions o = baseOptions(c.cam.projection(), c.w, c.h, opt);
        const auto img = renderPoisoned(r, o, flatTf(kAlpha, kGrey));
        ASSERT_TRUE(imageSane(img, c.w, c.h)) << c.name << " " << optName(opt);
        const int hits = checkConstantImage(
            img, c.w, c.h, vol, o.step, kAlpha, kGrey, c.eps, kConstTol,
            [&](int px, int py) { return c.cam.segment(px, py); },
            std::string(c.name) + " " + optName(opt));
        EXPECT_GE(hits, c.minHits) << c.name << ": the case must show the volume";
    }
}

void PrintTo(const AffineCase& c, std::ostream* os) { *os << c.name; }
std::string affineName(const ::testing::TestParamInfo<AffineCase>& i) {
    std::string s = i.param.name;
    for (char& ch : s)
        if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
    return s + "_" + std::to_string(i.index);
}
INSTANTIATE_TEST_SUITE_P(Stress, AffineGeometry, ::testing::ValuesIn(affineCases()), affineName);

// ---- perspective cameras ------------------------------------------------------------------------

struct PerspectiveCase {
    const char* name;
    std::array<int, 3> dims;
    Vec3d spacing;
    Vec3d origin;      ///< patient position of voxel (0, 0, 0), mm
    CameraParams cam;  ///< eye and focal point given in index units, converted below
    int w, h;
    double eps;
    int minHits;
};

std::vector<PerspectiveCase> perspectiveCases() {
    std::vector<PerspectiveCase> cs;
    const std::array<int, 3> d{9, 8, 7};
    auto cam = [](Vec3d eye, Vec3d focal, double angle, double nearMm, double farMm) {
        CameraParams c;
        c.position = eye;
        c.focalPoint = focal;
        c.viewUp = Vec3d{0, 0, 1};
        if (std::abs(normalize(focal - eye).z) > 0.9) c.viewUp = Vec3d{0, 1, 0};
        c.viewAngleDeg = angle;
        c.clippingNear = nearMm;
        c.clippingFar = farMm;
        return c;
    };
    const Vec3d centre{4, 3.5, 3};
    cs.push_back(
        {"outside", d, {1, 1, 1}, {}, cam({4, -20, 3}, centre, 30, 1, 100), 24, 24, 1e-8, 60});
    cs.push_back(
        {"onFaceY0", d, {1, 1, 1}, {}, cam({4, 0, 3}, centre, 60, 1e-3, 100), 24, 24, 1e-8, 200});
    cs.push_back({"onCornerLookingIn",
                  d,
                  {1, 1, 1},
                  {},
                  cam({0, 0, 0}, centre, 40, 1e-3, 100),
                  24,
                  24,
                  1e-8,
                  100});
    cs.push_back({"insideOffCentre",
                  d,
                  {1, 1, 1},
                  {},
                  cam({2, 5, 4}, {8, 1, 2}, 70, 1e-2, 100),
                  24,
                  24,
                  1e-8,
                  400});
    cs.push_back(
        {"atCentre", d, {1, 1, 1}, {}, cam(centre, {4, 9, 3}, 90, 1e-4, 100), 24, 24, 1e-8, 500});
    // The near plane cuts the volume in half: the part between the eye and the plane is not drawn.
    cs.push_back({"volumeBehindNearPlane",
                  d,
                  {1, 1, 1},
                  {},
                  cam({4, -20, 3}, centre, 30, 23.5, 100),
                  24,
                  24,
                  1e-7,
                  60});
    cs.push_back({"farPlaneCutsVolume",
                  d,
                  {1, 1, 1},
                  {},
                  cam({4, -20, 3}, centre, 30, 1, 23.5),
                  24,
                  24,
                  1e-7,
                  60});
    cs.push_back({"fovTiny1e-4deg",
                  d,
                  {1, 1, 1},
                  {},
                  cam({4, -20, 3.01}, {4, 3.5, 3.01}, 1e-4, 1, 100),
                  8,
                  8,
                  1e-7,
                  64});
    cs.push_back({"fov179deg",
                  d,
                  {1, 1, 1},
                  {},
                  cam({4, -0.05, 3}, centre, 179, 1e-3, 100),
                  32,
                  32,
                  1e-7,
                  100});
    // near/far ratios from 1e-6 to ~1 (1e6 to ~1 the other way), and absolute extremes.
    for (const auto& [nm, nearMm, farMm] : std::vector<std::tuple<const char*, double, double>>{
             {"nearFar1e-6", 1e-3, 1e3},
             {"nearFar1e-6Large", 1.0, 1e6},
             {"nearFar1e-9", 1e-6, 1e3},
             {"nearFar1e-12", 1e-6, 1e6},
             {"nearFarSliver", 20.0, 20.0 * (1 + 1e-6)},
             {"nearFarThin", 16.0, 18.0}}) {
        cs.push_back({nm,
                      d,
                      {1, 1, 1},
                      {},
                      cam({4, -16.5, 3}, centre, 30, nearMm, farMm),
                      24,
                      24,
                      1e-7,
                      10});
    }
    // Narrow and wide fields of view combined with near/far = 1e-6: the camera backs off to frame
    // the volume (distance 4.5/tan(fov/2) voxels), far just behind it, near = 1e-6·far.
    for (double fov : {1e-3, 0.1, 5.0, 170.0}) {
        // Wide angles: the eye just outside the face y = 0 so the volume fills the view.
        const double dist = fov > 90 ? 3.8 : 4.5 / std::tan(0.5 * fov * 3.14159265358979 / 180) + 5;
        const double farMm = dist + 20;
        cs.push_back({keepName("fov" + sci(fov) + "NearFar1e-6"),
                      d,
                      {1, 1, 1},
                      {},
                      cam({4, 3.5 - dist, 3}, centre, fov, 1e-6 * farMm, farMm),
                      16,
                      16,
                      1e-9 * dist + 1e-8,
                      10});
    }
    // Patient coordinates far from the origin: 1e3 mm and beyond (the camera follows the volume).
    for (double t : {1e3, 1e5, 1e7}) {
        cs.push_back({keepName("patientOffset1e" + std::to_string(int(std::log10(t)))),
                      d,
                      {0.8, 0.8, 2.5},
                      {t, -t, 0.5 * t},
                      cam({4, -20, 3}, centre, 30, 1, 200),
                      24,
                      24,
                      1e-8 * std::max(1.0, t * 1e-3),
                      60});
    }
    cs.push_back({"anisotropicInside",
                  {12, 12, 5},
                  {0.3, 0.3, 10},
                  {-200, 150, 1200},
                  cam({6, 6, 2}, {11, 0, 3}, 60, 1e-2, 100),
                  24,
                  24,
                  1e-8,
                  300});
    return cs;
}

class PerspectiveGeometry : public ::testing::TestWithParam<PerspectiveCase> {};

TEST_P(PerspectiveGeometry, ConstantVolumeMatchesChordOracle) {
    VX_STRESS_REQUIRE_BACKEND();
    const PerspectiveCase& c = GetParam();
    const Volume vol = makeVolume(
        c.dims, c.spacing, [](int, int, int) { return 100; }, c.origin);
    // The case gives eye and focal point in index units; the camera lives in patient space.
    CameraParams cam = c.cam;
    cam.position = transformPoint(vol.indexToPatient, c.cam.position);
    cam.focalPoint = transformPoint(vol.indexToPatient, c.cam.focalPoint);
    const Mat4d p = projectionFromCamera(cam, vol.indexToPatient, c.w, c.h);
    StressRenderer r(vol, 2);
    for (const Options& opt : allOptions()) {
        RenderOptions o = baseOptions(p, c.w, c.h, opt);
        std::vector<float> img;
        try {
            img = renderPoisoned(r, o, flatTf(kAlpha, kGrey));
        } catch (const std::invalid_argument& e) {
            FAIL() << c.name << ": a valid camera was rejected: " << e.what();
        }
        ASSERT_TRUE(imageSane(img, c.w, c.h)) << c.name << " " << optName(opt);
        const int hits = checkConstantImage(
            img, c.w, c.h, vol, o.step, kAlpha, kGrey, c.eps, kConstTol,
            [&](int px, int py) {
                return perspectiveSegment(cam, vol.indexToPatient, c.w, c.h, px, py);
            },
            std::string(c.name) + " " + optName(opt));
        EXPECT_GE(hits, c.minHits) << c.name << ": the case must show the volume";
    }
}

void PrintTo(const PerspectiveCase& c, std::ostream* os) { *os << c.name; }
std::string perspectiveName(const ::testing::TestParamInfo<PerspectiveCase>& i) {
    std::string s = i.param.name;
    for (char& ch : s)
        if (!std::isalnum(static_cast<unsigned char>(ch))) ch = '_';
    return s;
}
INSTANTIATE_TEST_SUITE_P(Stress, PerspectiveGeometry, ::testing::ValuesIn(perspectiveCases()),
                         perspectiveName);

// ---- an axis ray through a known column, with values --------------------------------------------

double columnValue(const Volume& v, int w, const std::array<int, 3>& at, double t) {
    // Linear interpolation along axis w at integer coordinates elsewhere (trilinear reduces to it).
    std::array<int, 3> i0 = at, i1 = at;
    const int n = v.dims[std::size_t(w)];
    const double c = std::clamp(t, 0.0, double(n - 1));
    int k = int(std::floor(c));
    if (k > n - 2) k = std::max(0, n - 2);
    i0[std::size_t(w)] = k;
    i1[std::size_t(w)] = std::min(k + 1, n - 1);
    const double f = c - k;
    return v.at(i0[0], i0[1], i0[2]) * (1 - f) + v.at(i1[0], i1[1], i1[2]) * f;
}

TEST(StressColumns, AxisRaysThroughKnownColumnsMatchHandComposite) {
    VX_STRESS_REQUIRE_BACKEND();
    // Sparse values so that skipping has transparent bricks to skip on the same rays.
    const Volume vol = makeVolume({9, 10, 11}, {1, 1, 1}, [](int x, int y, int z) {
        if ((x < 3 && z > 6) || y > 7) return 200 + 150 * ((x + 2 * y + 3 * z) % 5);
        return 0;
    });
    // α(v) = v / 2000 on [0, 2000]: the 1D table is exact for a linear TF (up to float storage).
    const TransferFunction tf({{0, 0, 0, 0, 0}, {2000, 1, 0.5, 0.5, 0.5}});
    StressRenderer r(vol, 2);
    int nonTrivial = 0;
    for (int w = 0; w < 3; ++w) {
        for (int s : {1, -1}) {
            const AffineCamera cam = axisCamera(vol.dims, w, s);
            const int u = (w + 1) % 3, v = (w + 2) % 3;
            const int W = vol.dims[std::size_t(u)], H = vol.dims[std::size_t(v)];
            for (const Options& opt : allOptions()) {
                RenderOptions o = baseOptions(cam.projection(), W, H, opt);
                const auto img = renderPoisoned(r, o, tf);
                ASSERT_TRUE(imageSane(img, W, H));
                const int n = vol.dims[std::size_t(w)];
                const double step = double(o.step);
                const int count = int(std::lround((n - 1) / step)) + 1;  // both faces included
                for (int py = 0; py < H; ++py) {
                    for (int px = 0; px < W; ++px) {
                        std::array<int, 3> at{};
                        at[std::size_t(u)] = px;
                        at[std::size_t(v)] = py;
                        double c[4] = {0, 0, 0, 0};
                        for (int j = 0; j < count; ++j) {
                            const double t = s > 0 ? j * step : (n - 1) - j * step;
                            const double a =
                                std::clamp(columnValue(vol, w, at, t) / 2000.0, 0.0, 1.0);
                            const double ac = a >= 1 ? 1 : 1 - std::pow(1 - a, step);
                            const double g = a > 0 ? 0.5 * ac : 0;
                            c[0] += (1 - c[3]) * g;
                            c[3] += (1 - c[3]) * ac;
                        }
                        const std::size_t i = (std::size_t(py) * W + px) * 4;
                        // 2e-6: float table entries and float blending of ≤ 21 samples.
                        ASSERT_NEAR(img[i + 3], c[3], 2e-6)
                            << "axis " << w << " sign " << s << " " << optName(opt) << " pixel ("
                            << px << ", " << py << ")";
                        ASSERT_NEAR(img[i + 0], c[0], 2e-6);
                        if (c[3] > 0.1) ++nonTrivial;
                    }
                }
            }
        }
    }
    EXPECT_GT(nonTrivial, 200);
}

TEST(StressColumns, FaceRaysSurviveRoundingOfP) {
    VX_STRESS_REQUIRE_BACKEND();
    // Pixel centres on voxel columns at x = k·sx, y = k·sy with scales that are not powers of two:
    // P holds 1/sx, and P⁻¹ as the renderer recomputes it may put the first and last columns an
    // ulp outside the faces x = 0 and x = 30. DESIGN.md §3: the boundary counts as inside, and
    // march.h already keeps the far end's boundary sample against rounding; the faces' rays must
    // not flicker away either (the outer row and column of an axis-aligned view).
    const Volume vol = makeVolume({31, 31, 9}, {0.7, 0.7, 1.3}, [](int, int, int) { return 100; });
    StressRenderer r(vol, 2);
    for (const auto& [sx, sy, depth] : std::vector<std::tuple<double, double, double>>{
             {5, 3, 10}, {3, 5, 7.3}, {10, 6, 1e3}, {1.5, 2.5, 11}}) {
        AffineCamera cam{};
        cam.ex = Vec3d{sx, 0, 0};
        cam.ey = Vec3d{0, sy, 0};
        cam.origin = Vec3d{-0.5 * sx, -0.5 * sy, -1.0};
        cam.ez = Vec3d{0, 0, depth};
        const int w = int(std::lround(30 / sx)) + 1, h = int(std::lround(30 / sy)) + 1;
        for (const Options& opt : allOptions()) {
            RenderOptions o = baseOptions(cam.projection(), w, h, opt);
            const auto img = renderPoisoned(r, o, flatTf(kAlpha, kGrey));
            ASSERT_TRUE(imageSane(img, w, h));
            // eps = 0: the oracle's rays lie exactly in the faces and must keep every sample.
            const int hits = checkConstantImage(
                img, w, h, vol, o.step, kAlpha, kGrey, 0.0, kConstTol,
                [&](int px, int py) { return cam.segment(px, py); },
                "face rays sx=" + std::to_string(sx) + " sy=" + std::to_string(sy) + " " +
                    optName(opt));
            EXPECT_EQ(hits, w * h);
        }
    }
}

TEST(StressColumns, SkippingKeepsTheInclusiveEndSample) {
    VX_STRESS_REQUIRE_BACKEND();
    // march.h keeps a sample up to inclusiveEnd(λ_far) = λ_far + 1e-4 + 1e-6·λ_far past the exit
    // (rounding tolerance). Rays here run along −z, so they leave the box through z = 0, which is
    // also the lower face of every brick; Δ puts the last sample just inside that tolerance
    // (5e-5 past the exit, or 5e-3 past it for a near plane 1e4 voxels away). Skipping must take
    // the same samples as no skipping (DESIGN.md §4: skipping never moves or drops a sample).
    const Volume vol = makeVolume({9, 9, 9}, {1, 1, 1}, [](int, int, int) { return 100; });
    StressRenderer r(vol, 2);
    for (const auto& [nearDist, past] :
         std::vector<std::pair<double, double>>{{1.0, 5e-5}, {1e4, 5e-3}}) {
        AffineCamera cam = axisCamera(vol.dims, 2, -1);
        cam.origin.z = 8.0 + nearDist;
        cam.ez.z = -(nearDist + 9.0);
        for (const std::vector<int>& bricks :
             {std::vector<int>{8}, std::vector<int>{8, 64}, std::vector<int>{2, 4}}) {
            RenderOptions o = baseOptions(cam.projection(), 9, 9, {true, false});
            o.step = float((8.0 + past) / 16.0);  // sample 16 sits `past` beyond the exit
            o.brickSizes = bricks;
            RenderStats offStats, onStats;
            const auto off = renderPoisoned(r, o, flatTf(kAlpha, kGrey), &offStats);
            o.skip = true;
            const auto on = renderPoisoned(r, o, flatTf(kAlpha, kGrey), &onStats);
            ASSERT_TRUE(imageSane(on, 9, 9));
            EXPECT_EQ(offStats.samplesTaken, 81u * 17u) << "near " << nearDist;
            EXPECT_EQ(onStats.samplesTaken, offStats.samplesTaken)
                << "near plane " << nearDist << " bricks " << bricks.size() << " levels, first "
                << bricks[0];
            EXPECT_LE(maxAbsDiff(on, off), kSkipTol)
                << "near plane " << nearDist << " bricks " << bricks.size() << " levels";
        }
    }
}

// ---- conditioning of P --------------------------------------------------------------------------

double kappaInf(const Mat4d& p) {
    Mat4d inv;
    if (!invert(p, inv)) return std::numeric_limits<double>::infinity();
    return normInf(p) * normInf(inv);
}

TEST(StressProjection, NearlySingularPIsRejectedBeyondTheStatedCondition) {
    VX_STRESS_REQUIRE_BACKEND();
    // cpu_renderer.h/.cpp state the bound: κ∞(P) = ‖P‖∞‖P⁻¹‖∞ < 1e14 is accepted.
    const Volume vol = makeVolume({8, 8, 8}, {1, 1, 1}, [](int, int, int) { return 100; });
    StressRenderer r(vol, 1);
    const Mat4d base = axisCamera(vol.dims, 2, 1).projection();
    for (double e : {0.0, 1e-17, 1e-16, 1e-15}) {
        // Image row y becomes x + e·y: two rows of P nearly equal, κ ≈ 1/e.
        Mat4d p = base;
        for (int k = 0; k < 4; ++k) p.m[1][k] = base.m[0][k] + e * base.m[1][k];
        RenderOptions o = baseOptions(p, 8, 8, {false, true});
        std::vector<float> img;
        EXPECT_THROW(r.render(o, flatTf(kAlpha), img), std::invalid_argument)
            << "e = " << e << " κ∞ = " << kappaInf(p);
        EXPECT_THROW(validateRenderOptions(o), std::invalid_argument) << "e = " << e;
    }
}

TEST(StressProjection, IllConditionedButAcceptedPRendersCorrectly) {
    VX_STRESS_REQUIRE_BACKEND();
    // A far plane 1/e depths away (P's depth row scaled by e): κ∞ ≈ 10/e, still accepted below
    // 1e14, and then the image must be right, not merely produced.
    const Volume vol = makeVolume({8, 8, 8}, {1, 1, 1}, [](int, int, int) { return 100; });
    StressRenderer r(vol, 2);
    for (double e : {1e-4, 1e-8, 1e-11}) {
        AffineCamera cam = axisCamera(vol.dims, 2, 1);
        cam.ex = Vec3d{0.9, 0.1, 0};
        cam.ez = cam.ez * (1.0 / e);
        const Mat4d p = cam.projection();
        ASSERT_LT(kappaInf(p), 1e14) << "e = " << e;
        for (const Options& opt : allOptions()) {
            RenderOptions o = baseOptions(p, 8, 8, opt);
            std::vector<float> img;
            ASSERT_NO_THROW(img = renderPoisoned(r, o, flatTf(kAlpha, kGrey))) << "e = " << e;
            ASSERT_TRUE(imageSane(img, 8, 8));
            const int hits = checkConstantImage(
                img, 8, 8, vol, o.step, kAlpha, kGrey, 1e-6, kConstTol,
                [&](int px, int py) { return cam.segment(px, py); },
                "ill-conditioned e=" + std::to_string(e) + " " + optName(opt));
            EXPECT_GE(hits, 40);
        }
    }
}

TEST(StressProjection, DistantNearPlaneFloat32MatchesFloat64) {
    VX_STRESS_REQUIRE_BACKEND();
    // The near plane 1e2 … 1e6 voxels before the box (an orthographic VTK camera with a wide
    // clipping range): λ of the samples is then ~1e6 and float32 has 1/16 voxel of resolution
    // there, unless the ray is re-based at its entry point. A smooth ramp makes positions matter.
    const Volume vol = makeVolume({16, 16, 16}, {1, 1, 1},
                                  [](int x, int y, int z) { return 40 * x + 25 * y + 60 * z; });
    const TransferFunction tf({{0, 0, 0, 0, 0}, {2500, 0.3, 0.3, 0.2, 0.1}});
    StressRenderer r(vol, 2);
    for (double far : {1e2, 1e3, 1e4, 1e5, 1e6}) {
        AffineCamera cam = axisCamera(vol.dims, 2, 1);
        cam.ex = Vec3d{0.93, 0.11, 0.02};
        cam.ey = Vec3d{-0.07, 0.91, 0.03};
        cam.origin.z = -1.2345678 * far;  // not a round number: λ is not exact in float
        cam.ez.z = 2.5 * far;
        RenderOptions o = baseOptions(cam.projection(), 16, 16, {false, true});
        o.step = 0.37f;
        const auto f32 = renderPoisoned(r, o, tf);
        o.float64 = true;
        const auto f64 = renderPoisoned(r, o, tf);
        ASSERT_TRUE(imageSane(f32, 16, 16));
        EXPECT_GT(meanAlpha(f64), 0.1);
        // The same 1e-4 as tests/kernels/render_precision_test.cpp: float32 rounding only.
        EXPECT_LE(maxAbsDiff(f32, f64), 1e-4f) << "near plane " << far << " voxels away";
    }
}

}  // namespace
}  // namespace vx::stress
