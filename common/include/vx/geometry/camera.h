#pragma once
/// @file camera.h
/// The projection P (DESIGN.md §3, TR §3) and per-pixel ray generation through P⁻¹, shared by
/// host and device; plus host-only builders of P from named views (`--view AZ,EL[,ZOOM]`) and
/// from VTK-style camera parameters.
///
/// @warning P maps volume index space to image space: x ∈ [0, W], y ∈ [0, H] in pixels with row 0
/// at the top and pixel centres at +0.5, z ∈ [0, 1] from the near to the far plane.

#include <array>
#include <string>

#include "vx/core/hostdev.h"
#include "vx/core/math.h"
#include "vx/geometry/clip.h"

namespace vx {

/// The ray of pixel (px, py): a = s(0), d = s(1) − a, s(z) = dehomogenise(P⁻¹ (px+0.5, py+0.5, z,
/// 1)). Returns the ray with unit direction and its parameter interval [0, ‖d‖] (near to far
/// plane); the interval is empty when the pixel does not map to a finite, non-degenerate segment.
template <class Real>
VX_HOSTDEV inline Interval<Real> generateRay(const Mat4<Real>& invP, int px, int py,
                                             Ray<Real>& ray) {
    const Real x = Real(px) + Real(0.5);
    const Real y = Real(py) + Real(0.5);
    const Vec4<Real> hn = invP * Vec4<Real>(x, y, Real(0), Real(1));
    const Vec4<Real> hf = invP * Vec4<Real>(x, y, Real(1), Real(1));
    Interval<Real> t;
    // A near or far point at infinity (w = 0) has no finite segment.
    if (hn.w == Real(0) || hf.w == Real(0)) return t;
    const Vec3<Real> a = hn.xyz() / hn.w;
    const Vec3<Real> b = hf.xyz() / hf.w;
    const Vec3<Real> d = b - a;
    const Real len = length(d);
    if (!(len > Real(0)) || len - len != Real(0)) return t;  // zero, NaN or Inf
    ray.origin = a;
    ray.dir = d / len;
    t.t0 = Real(0);
    t.t1 = len;
    return t;
}

// ---------------------------------------------------------------------------------------------
// Host-only builders (camera.cpp). All matrices are row-major and act on column vectors.

/// VTK-style camera parameters (vtkCamera's vocabulary), in world = patient space (LPS, mm).
struct CameraParams {
    Vec3d position{0, 0, 1};
    Vec3d focalPoint{0, 0, 0};
    Vec3d viewUp{0, 1, 0};
    double viewAngleDeg = 30.0;  ///< vertical, as vtkCamera with UseHorizontalViewAngle off
    double clippingNear = 0.01;  ///< distance from the camera along the view direction, mm
    double clippingFar = 1000.01;
    bool parallelProjection = false;
    double parallelScale = 1.0;  ///< half the viewport height in world units (parallel only)
};

/// A named view: `--view AZ,EL[,ZOOM]` (degrees; ZOOM > 0, default 1).
struct NamedView {
    double azimuthDeg = 0.0;
    double elevationDeg = 0.0;
    double zoom = 1.0;
};

/// Parses "AZ,EL" or "AZ,EL,ZOOM". Throws std::invalid_argument with a clear sentence otherwise.
NamedView parseNamedView(const std::string& text);

/// World → camera (camera looks down −z, y up), as vtkCamera::GetViewTransformMatrix.
Mat4d lookAtMatrix(const Vec3d& eye, const Vec3d& focal, const Vec3d& up);
/// OpenGL-style frustum (NDC z ∈ [−1, 1]), as vtkCamera::GetProjectionTransformMatrix(aspect, −1,
/// 1).
Mat4d perspectiveMatrix(double viewAngleDeg, double aspect, double zNear, double zFar);
Mat4d orthographicMatrix(double parallelScale, double aspect, double zNear, double zFar);
/// NDC → image: x ∈ [0, W], y ∈ [0, H] with row 0 at the top, z ∈ [0, 1].
Mat4d viewportMatrix(int width, int height);

/// P = viewport · projection · view · indexToPatient for a VTK-style camera.
Mat4d projectionFromCamera(const CameraParams& camera, const Mat4d& indexToPatient, int width,
                           int height);

/// The camera of a named view (DESIGN.md §3 "Cameras by name"): perspective, 30° view angle,
/// looking at the centre of the volume box in patient space from a distance that fits the box's
/// bounding sphere (divided by zoom). AZ = EL = 0 looks from anterior (−y in LPS) with superior
/// (+z) up; AZ turns about superior toward the patient's left (+x); EL lifts toward superior.
CameraParams cameraForNamedView(const NamedView& view, const std::array<int, 3>& dims,
                                const Mat4d& indexToPatient, int width, int height);

/// projectionFromCamera(cameraForNamedView(...)).
Mat4d projectionForNamedView(const NamedView& view, const std::array<int, 3>& dims,
                             const Mat4d& indexToPatient, int width, int height);

}  // namespace vx
