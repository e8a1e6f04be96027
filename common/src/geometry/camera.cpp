#include "vx/geometry/camera.h"

#include <cmath>
#include <numbers>
#include <sstream>
#include <stdexcept>
#include <vector>

namespace vx {

namespace {

constexpr double kDegToRad = std::numbers::pi / 180.0;

bool finite3(const Vec3d& v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z);
}

}  // namespace

NamedView parseNamedView(const std::string& text) {
    std::vector<double> values;
    std::stringstream ss(text);
    std::string item;
    while (std::getline(ss, item, ',')) {
        std::size_t used = 0;
        double v = 0.0;
        try {
            v = std::stod(item, &used);
        } catch (const std::exception&) {
            used = 0;
        }
        if (used == 0 || item.find_first_not_of(" \t", used) != std::string::npos ||
            !std::isfinite(v)) {
            throw std::invalid_argument("--view expects AZ,EL[,ZOOM] as numbers in degrees; got '" +
                                        text + "'.");
        }
        values.push_back(v);
    }
    if (values.size() < 2 || values.size() > 3) {
        throw std::invalid_argument(
            "--view expects two or three comma-separated numbers "
            "(AZ,EL[,ZOOM]); got '" +
            text + "'.");
    }
    NamedView view{values[0], values[1], values.size() == 3 ? values[2] : 1.0};
    if (!(view.zoom > 0.0)) {
        throw std::invalid_argument("--view ZOOM must be greater than zero; got '" + text + "'.");
    }
    return view;
}

Mat4d lookAtMatrix(const Vec3d& eye, const Vec3d& focal, const Vec3d& up) {
    const Vec3d back = normalize(eye - focal);  // camera +z points away from the scene
    const Vec3d right = normalize(cross(up, back));
    const Vec3d trueUp = cross(back, right);
    if (length(back) == 0.0 || length(right) == 0.0) {
        throw std::invalid_argument(
            "The camera position equals its focal point, or the view-up "
            "vector is parallel to the view direction.");
    }
    Mat4d m = Mat4d::identity();
    const Vec3d rows[3] = {right, trueUp, back};
    for (int r = 0; r < 3; ++r) {
        m.m[r][0] = rows[r].x;
        m.m[r][1] = rows[r].y;
        m.m[r][2] = rows[r].z;
        m.m[r][3] = -dot(rows[r], eye);
    }
    return m;
}

Mat4d perspectiveMatrix(double viewAngleDeg, double aspect, double zNear, double zFar) {
    const double f = 1.0 / std::tan(0.5 * viewAngleDeg * kDegToRad);
    Mat4d m;
    m.m[0][0] = f / aspect;
    m.m[1][1] = f;
    m.m[2][2] = -(zFar + zNear) / (zFar - zNear);
    m.m[2][3] = -2.0 * zFar * zNear / (zFar - zNear);
    m.m[3][2] = -1.0;
    return m;
}

Mat4d orthographicMatrix(double parallelScale, double aspect, double zNear, double zFar) {
    Mat4d m = Mat4d::identity();
    m.m[0][0] = 1.0 / (parallelScale * aspect);
    m.m[1][1] = 1.0 / parallelScale;
    m.m[2][2] = -2.0 / (zFar - zNear);
    m.m[2][3] = -(zFar + zNear) / (zFar - zNear);
    return m;
}

Mat4d viewportMatrix(int width, int height) {
    Mat4d m = Mat4d::identity();
    m.m[0][0] = 0.5 * width;
    m.m[0][3] = 0.5 * width;
    m.m[1][1] = -0.5 * height;  // NDC y up, image row 0 at the top
    m.m[1][3] = 0.5 * height;
    m.m[2][2] = 0.5;  // NDC z ∈ [−1, 1] → [0, 1]
    m.m[2][3] = 0.5;
    return m;
}

Mat4d projectionFromCamera(const CameraParams& c, const Mat4d& indexToPatient, int width,
                           int height) {
    if (width <= 0 || height <= 0) {
        throw std::invalid_argument("The image width and height must be positive.");
    }
    if (!finite3(c.position) || !finite3(c.focalPoint) || !finite3(c.viewUp)) {
        throw std::invalid_argument("The camera position, focal point and view-up must be finite.");
    }
    if (!(c.clippingNear > 0.0) || !(c.clippingFar > c.clippingNear) ||
        !std::isfinite(c.clippingFar)) {
        throw std::invalid_argument("The clipping range must satisfy 0 < near < far < infinity.");
    }
    const double aspect = double(width) / double(height);
    Mat4d proj;
    if (c.parallelProjection) {
        if (!(c.parallelScale > 0.0) || !std::isfinite(c.parallelScale)) {
            throw std::invalid_argument("The parallel scale must be positive and finite.");
        }
        proj = orthographicMatrix(c.parallelScale, aspect, c.clippingNear, c.clippingFar);
    } else {
        if (!(c.viewAngleDeg > 0.0 && c.viewAngleDeg < 180.0)) {
            throw std::invalid_argument("The view angle must be between 0 and 180 degrees.");
        }
        proj = perspectiveMatrix(c.viewAngleDeg, aspect, c.clippingNear, c.clippingFar);
    }
    return viewportMatrix(width, height) * proj * lookAtMatrix(c.position, c.focalPoint, c.viewUp) *
           indexToPatient;
}

CameraParams cameraForNamedView(const NamedView& view, const std::array<int, 3>& dims,
                                const Mat4d& indexToPatient, int width, int height) {
    if (width <= 0 || height <= 0) {
        throw std::invalid_argument("The image width and height must be positive.");
    }
    if (!(view.zoom > 0.0) || !std::isfinite(view.zoom) || !std::isfinite(view.azimuthDeg) ||
        !std::isfinite(view.elevationDeg)) {
        throw std::invalid_argument("A named view needs finite angles and a zoom above zero.");
    }
    const Vec3d hi{double(dims[0] - 1), double(dims[1] - 1), double(dims[2] - 1)};
    const Vec3d centre = transformPoint(indexToPatient, hi * 0.5);
    double radius = 0.0;
    for (int corner = 0; corner < 8; ++corner) {
        const Vec3d p{(corner & 1) ? hi.x : 0.0, (corner & 2) ? hi.y : 0.0,
                      (corner & 4) ? hi.z : 0.0};
        radius = std::max(radius, length(transformPoint(indexToPatient, p) - centre));
    }
    if (radius == 0.0) radius = 1.0;  // a single voxel: any positive size frames it

    CameraParams cam;
    cam.viewAngleDeg = 30.0;
    // Fit the sphere in the narrower of the vertical and horizontal view angles.
    const double aspect = double(width) / double(height);
    const double halfAngle =
        std::atan(std::tan(0.5 * cam.viewAngleDeg * kDegToRad) * std::min(1.0, aspect));
    const double distance = radius / std::sin(halfAngle) / view.zoom;

    const double az = view.azimuthDeg * kDegToRad;
    const double el = view.elevationDeg * kDegToRad;
    // LPS: +x patient's left, +y posterior, +z superior. AZ = EL = 0 sits anterior (−y).
    const Vec3d toCamera{std::cos(el) * std::sin(az), -std::cos(el) * std::cos(az), std::sin(el)};
    const Vec3d up{-std::sin(el) * std::sin(az), std::sin(el) * std::cos(az), std::cos(el)};
    cam.focalPoint = centre;
    cam.position = centre + toCamera * distance;
    cam.viewUp = up;
    // Near and far bracket the bounding sphere; inside the volume (zoom ≫ 1) near stays positive.
    cam.clippingNear = std::max((distance - radius) * 0.99, radius * 1e-3);
    cam.clippingFar = (distance + radius) * 1.01;
    return cam;
}

Mat4d projectionForNamedView(const NamedView& view, const std::array<int, 3>& dims,
                             const Mat4d& indexToPatient, int width, int height) {
    return projectionFromCamera(cameraForNamedView(view, dims, indexToPatient, width, height),
                                indexToPatient, width, height);
}

}  // namespace vx
