// Ray generation through P⁻¹, named views, VTK-style cameras, and clipRay.

#include <gtest/gtest.h>

#include <cmath>
#include <stdexcept>

#include "render_test_util.h"
#include "vx/geometry/camera.h"
#include "vx/geometry/clip.h"

namespace vx {
namespace {

Vec3d project(const Mat4d& p, Vec3d v) { return projectPoint(p, v); }

TEST(Camera, GenerateRayThroughInverseProjection) {
    const std::array<int, 3> dims{17, 9, 5};
    const Mat4d p = test::axisAlignedProjection(dims, 32, 16);
    Mat4d inv;
    ASSERT_TRUE(invert(p, inv));
    Ray<double> r;
    const Interval<double> t = generateRay(inv, 3, 7, r);
    ASSERT_FALSE(t.empty());
    EXPECT_NEAR(r.origin.x, 3.5 * 16.0 / 32.0, 1e-12);
    EXPECT_NEAR(r.origin.y, 7.5 * 8.0 / 16.0, 1e-12);
    EXPECT_NEAR(r.origin.z, -1.0, 1e-12);  // z = 0 is the near plane
    EXPECT_NEAR(r.dir.z, 1.0, 1e-12);
    EXPECT_NEAR(t.t1, 6.0, 1e-12);  // ‖s(1) − s(0)‖ from z = −1 to z = nz
    // The float path agrees.
    Ray<float> rf;
    const Interval<float> tf = generateRay(Mat4f::from(inv), 3, 7, rf);
    EXPECT_NEAR(rf.origin.x, r.origin.x, 1e-6);
    EXPECT_NEAR(tf.t1, 6.0f, 1e-5);
}

TEST(Camera, DegenerateInverseGivesEmptyRay) {
    Mat4d zero;  // all zeros: w = 0 everywhere
    Ray<double> r;
    EXPECT_TRUE(generateRay(zero, 0, 0, r).empty());
}

TEST(Camera, NamedViewFrontLooksFromAnteriorWithSuperiorUp) {
    const std::array<int, 3> dims{40, 50, 30};
    Mat4d m = Mat4d::identity();
    m.m[0][0] = 0.8;
    m.m[1][1] = 0.8;
    m.m[2][2] = 2.0;
    m.m[0][3] = -10;
    const CameraParams cam = cameraForNamedView({0, 0, 1}, dims, m, 64, 64);
    const Vec3d centre = transformPoint(m, Vec3d{19.5, 24.5, 14.5});
    EXPECT_NEAR(cam.focalPoint.x, centre.x, 1e-9);
    EXPECT_LT(cam.position.y, centre.y);  // anterior is −y in LPS
    EXPECT_NEAR(cam.position.x, centre.x, 1e-9);
    EXPECT_NEAR(cam.viewUp.z, 1.0, 1e-12);
    EXPECT_DOUBLE_EQ(cam.viewAngleDeg, 30.0);

    const Mat4d p = projectionForNamedView({0, 0, 1}, dims, m, 64, 48);
    // The box centre lands in the image centre.
    const Vec3d c = project(p, {19.5, 24.5, 14.5});
    EXPECT_NEAR(c.x, 32.0, 1e-9);
    EXPECT_NEAR(c.y, 24.0, 1e-9);
    EXPECT_GT(c.z, 0.0);
    EXPECT_LT(c.z, 1.0);
    // Patient's left (+x) appears on the image right; superior (+z) toward row 0.
    EXPECT_GT(project(p, {39, 24.5, 14.5}).x, c.x);
    EXPECT_LT(project(p, {19.5, 24.5, 29}).y, c.y);
    // The whole box is inside the image and inside [near, far].
    for (int k = 0; k < 8; ++k) {
        const Vec3d q =
            project(p, {(k & 1) ? 39.0 : 0.0, (k & 2) ? 49.0 : 0.0, (k & 4) ? 29.0 : 0.0});
        EXPECT_GT(q.x, 0.0);
        EXPECT_LT(q.x, 64.0);
        EXPECT_GT(q.y, 0.0);
        EXPECT_LT(q.y, 48.0);
        EXPECT_GT(q.z, 0.0);
        EXPECT_LT(q.z, 1.0);
    }
}

TEST(Camera, NamedViewAzimuthAndElevation) {
    const std::array<int, 3> dims{21, 21, 21};
    const Mat4d m = Mat4d::identity();
    const CameraParams left = cameraForNamedView({90, 0, 1}, dims, m, 32, 32);
    EXPECT_GT(left.position.x, 10.0 + 1.0);  // on the patient's left
    EXPECT_NEAR(left.position.y, 10.0, 1e-9);
    const CameraParams top = cameraForNamedView({0, 90, 1}, dims, m, 32, 32);
    EXPECT_GT(top.position.z, 10.0 + 1.0);  // above, toward superior
    EXPECT_NEAR(length(top.viewUp), 1.0, 1e-12);
    // Zoom divides the distance.
    const CameraParams z1 = cameraForNamedView({0, 0, 1}, dims, m, 32, 32);
    const CameraParams z2 = cameraForNamedView({0, 0, 2}, dims, m, 32, 32);
    EXPECT_NEAR(length(z1.position - z1.focalPoint), 2.0 * length(z2.position - z2.focalPoint),
                1e-9);
}

TEST(Camera, ParseNamedView) {
    const NamedView v = parseNamedView("30,-15");
    EXPECT_DOUBLE_EQ(v.azimuthDeg, 30);
    EXPECT_DOUBLE_EQ(v.elevationDeg, -15);
    EXPECT_DOUBLE_EQ(v.zoom, 1);
    EXPECT_DOUBLE_EQ(parseNamedView("0,0,2.5").zoom, 2.5);
    EXPECT_THROW(parseNamedView("30"), std::invalid_argument);
    EXPECT_THROW(parseNamedView("a,b"), std::invalid_argument);
    EXPECT_THROW(parseNamedView("1,2,0"), std::invalid_argument);
    EXPECT_THROW(parseNamedView("1,2,3,4"), std::invalid_argument);
}

TEST(Camera, VtkStyleCameraDepthAndCentre) {
    CameraParams cam;
    cam.position = {0, 0, 100};
    cam.focalPoint = {0, 0, 0};
    cam.viewUp = {0, 1, 0};
    cam.clippingNear = 50;
    cam.clippingFar = 150;
    const Mat4d p = projectionFromCamera(cam, Mat4d::identity(), 40, 20);
    EXPECT_NEAR(project(p, {0, 0, 0}).x, 20.0, 1e-9);
    EXPECT_NEAR(project(p, {0, 0, 0}).y, 10.0, 1e-9);
    EXPECT_NEAR(project(p, {0, 0, 50}).z, 0.0, 1e-12);   // near plane → 0
    EXPECT_NEAR(project(p, {0, 0, -50}).z, 1.0, 1e-12);  // far plane → 1
    // Vertical view angle: the top of the frustum at the focal distance is row 0.
    const double top = 100.0 * std::tan(15.0 * 3.14159265358979323846 / 180.0);
    EXPECT_NEAR(project(p, {0, top, 0}).y, 0.0, 1e-9);
    // Parallel projection: parallelScale is half the height.
    cam.parallelProjection = true;
    cam.parallelScale = 5;
    const Mat4d q = projectionFromCamera(cam, Mat4d::identity(), 40, 20);
    EXPECT_NEAR(project(q, {0, 5, 0}).y, 0.0, 1e-12);
    EXPECT_NEAR(project(q, {10, 0, 0}).x, 40.0, 1e-12);
    cam.clippingNear = 0;
    EXPECT_THROW(projectionFromCamera(cam, Mat4d::identity(), 40, 20), std::invalid_argument);
}

TEST(Clip, BoxWithAxisParallelRays) {
    Ray<double> r{{-2, 1, 1}, {1, 0, 0}};  // y, z components exactly zero
    Interval<double> t = clipRay<double>(r, 5, 3, 3, nullptr, 0, {0, 100});
    EXPECT_DOUBLE_EQ(t.t0, 2.0);
    EXPECT_DOUBLE_EQ(t.t1, 6.0);
    // Parallel to a face and outside it: empty, without dividing by zero.
    Ray<double> out{{-2, 3.5, 1}, {1, 0, 0}};
    EXPECT_TRUE(clipRay<double>(out, 5, 3, 3, nullptr, 0, {0, 100}).empty());
    // On the face exactly: the boundary counts as inside.
    Ray<double> face{{-2, 2, 2}, {1, 0, 0}};
    t = clipRay<double>(face, 5, 3, 3, nullptr, 0, {0, 100});
    EXPECT_FALSE(t.empty());
    EXPECT_DOUBLE_EQ(t.t0, 2.0);
    // Negative zero direction is as good as zero.
    Ray<double> nz{{-2, 1, 1}, {1, -0.0, -0.0}};
    EXPECT_DOUBLE_EQ(clipRay<double>(nz, 5, 3, 3, nullptr, 0, {0, 100}).t1, 6.0);
    // Starting inside, behind the near end: clipped to [0, …].
    Ray<double> inside{{2, 1, 1}, {-1, 0, 0}};
    t = clipRay<double>(inside, 5, 3, 3, nullptr, 0, {0, 100});
    EXPECT_DOUBLE_EQ(t.t0, 0.0);
    EXPECT_DOUBLE_EQ(t.t1, 2.0);
}

TEST(Clip, UserPlanesShortenTheInterval) {
    Ray<double> r{{-1, 2, 2}, {1, 0, 0}};
    Vec4d planes[10];
    // x ≥ 3 (visible iff x − 3 > 0), then x ≤ 6, then eight planes that keep everything.
    planes[0] = {1, 0, 0, -3};
    planes[1] = {-1, 0, 0, 6};
    for (int k = 2; k < 10; ++k) planes[k] = {0, 0, 1, 100.0 + k};
    const Interval<double> t = clipRay<double>(r, 10, 5, 5, planes, 10, {0, 100});
    EXPECT_DOUBLE_EQ(t.t0, 4.0);
    EXPECT_DOUBLE_EQ(t.t1, 7.0);
    // A parallel plane that excludes the ray empties it.
    Vec4d away{0, 1, 0, -3};  // y > 3, ray at y = 2
    EXPECT_TRUE(clipRay<double>(r, 10, 5, 5, &away, 1, {0, 100}).empty());
    // Oblique plane through the ray: boundary point is kept (t0 == t1 is not empty).
    Vec4d pin{1, 0, 0, -9};  // x ≥ 9: only the box face point remains
    const Interval<double> one = clipRay<double>(r, 10, 5, 5, &pin, 1, {0, 100});
    EXPECT_FALSE(one.empty());
    EXPECT_DOUBLE_EQ(one.t0, one.t1);
}

}  // namespace
}  // namespace vx
