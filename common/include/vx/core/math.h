#pragma once
/// @file math.h
/// Small fixed-size vectors and 4×4 matrices shared by host and device code (STYLE.md G1).
/// Matrices are row-major: m[r][c], and act on column vectors (p' = M p), as DICOM's and VTK's do.
/// Templated on the scalar so the float32 serving path and the float64 reference path share code.

#include <cmath>

#include "vx/core/hostdev.h"

namespace vx {

VX_HOSTDEV inline float vxSqrt(float v) { return ::sqrtf(v); }
VX_HOSTDEV inline double vxSqrt(double v) { return ::sqrt(v); }
VX_HOSTDEV inline float vxAbs(float v) { return ::fabsf(v); }
VX_HOSTDEV inline double vxAbs(double v) { return ::fabs(v); }
VX_HOSTDEV inline float vxFloor(float v) { return ::floorf(v); }
VX_HOSTDEV inline double vxFloor(double v) { return ::floor(v); }
VX_HOSTDEV inline float vxCeil(float v) { return ::ceilf(v); }
VX_HOSTDEV inline double vxCeil(double v) { return ::ceil(v); }
VX_HOSTDEV inline float vxPow(float b, float e) { return ::powf(b, e); }
VX_HOSTDEV inline double vxPow(double b, double e) { return ::pow(b, e); }
VX_HOSTDEV inline float vxExpm1(float v) { return ::expm1f(v); }
VX_HOSTDEV inline double vxExpm1(double v) { return ::expm1(v); }
VX_HOSTDEV inline float vxLog1p(float v) { return ::log1pf(v); }
VX_HOSTDEV inline double vxLog1p(double v) { return ::log1p(v); }
template <class T> VX_HOSTDEV inline T vxMin(T a, T b) { return b < a ? b : a; }
template <class T> VX_HOSTDEV inline T vxMax(T a, T b) { return a < b ? b : a; }
template <class T> VX_HOSTDEV inline T vxClamp(T v, T lo, T hi) { return vxMin(vxMax(v, lo), hi); }

/// A finite stand-in for +∞ that float and double both hold (e.g. DDA steps along unused axes).
template <class Real> VX_HOSTDEV constexpr Real kHuge() { return Real(1e30); }

template <class T>
struct Vec3 {
    T x{}, y{}, z{};
    constexpr Vec3() = default;  // no VX_HOSTDEV: nvcc ignores it on defaulted members (20012)
    VX_HOSTDEV constexpr Vec3(T x_, T y_, T z_) : x(x_), y(y_), z(z_) {}
    template <class U>
    VX_HOSTDEV explicit constexpr Vec3(const Vec3<U>& o) : x(T(o.x)), y(T(o.y)), z(T(o.z)) {}
    VX_HOSTDEV T& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
    VX_HOSTDEV T operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
};

template <class T>
struct Vec4 {
    T x{}, y{}, z{}, w{};
    constexpr Vec4() = default;
    VX_HOSTDEV constexpr Vec4(T x_, T y_, T z_, T w_) : x(x_), y(y_), z(z_), w(w_) {}
    VX_HOSTDEV constexpr Vec4(const Vec3<T>& v, T w_) : x(v.x), y(v.y), z(v.z), w(w_) {}
    template <class U>
    VX_HOSTDEV explicit constexpr Vec4(const Vec4<U>& o)
        : x(T(o.x)), y(T(o.y)), z(T(o.z)), w(T(o.w)) {}
    VX_HOSTDEV T& operator[](int i) { return i == 0 ? x : (i == 1 ? y : (i == 2 ? z : w)); }
    VX_HOSTDEV T operator[](int i) const { return i == 0 ? x : (i == 1 ? y : (i == 2 ? z : w)); }
    VX_HOSTDEV Vec3<T> xyz() const { return {x, y, z}; }
};

using Vec3f = Vec3<float>;
using Vec3d = Vec3<double>;
using Vec4f = Vec4<float>;
using Vec4d = Vec4<double>;

template <class T> VX_HOSTDEV inline Vec3<T> operator+(Vec3<T> a, Vec3<T> b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
template <class T> VX_HOSTDEV inline Vec3<T> operator-(Vec3<T> a, Vec3<T> b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
template <class T> VX_HOSTDEV inline Vec3<T> operator-(Vec3<T> a) { return {-a.x, -a.y, -a.z}; }
template <class T> VX_HOSTDEV inline Vec3<T> operator*(Vec3<T> a, T s) { return {a.x * s, a.y * s, a.z * s}; }
template <class T> VX_HOSTDEV inline Vec3<T> operator*(T s, Vec3<T> a) { return a * s; }
template <class T> VX_HOSTDEV inline Vec3<T> operator/(Vec3<T> a, T s) { return {a.x / s, a.y / s, a.z / s}; }
template <class T> VX_HOSTDEV inline Vec3<T> mul(Vec3<T> a, Vec3<T> b) { return {a.x * b.x, a.y * b.y, a.z * b.z}; }
template <class T> VX_HOSTDEV inline T dot(Vec3<T> a, Vec3<T> b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
template <class T> VX_HOSTDEV inline T dot(Vec4<T> a, Vec4<T> b) { return a.x * b.x + a.y * b.y + a.z * b.z + a.w * b.w; }
template <class T> VX_HOSTDEV inline Vec3<T> cross(Vec3<T> a, Vec3<T> b) {
    return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
template <class T> VX_HOSTDEV inline T length(Vec3<T> a) { return vxSqrt(dot(a, a)); }
/// Returns the zero vector for a zero input rather than NaNs.
template <class T> VX_HOSTDEV inline Vec3<T> normalize(Vec3<T> a) {
    const T len = length(a);
    return len > T(0) ? a / len : Vec3<T>{};
}

/// Row-major 4×4 matrix acting on column vectors.
template <class T>
struct Mat4 {
    T m[4][4]{};
    VX_HOSTDEV static constexpr Mat4 identity() {
        Mat4 r;
        for (int i = 0; i < 4; ++i) r.m[i][i] = T(1);
        return r;
    }
    template <class U>
    VX_HOSTDEV static Mat4 from(const Mat4<U>& o) {
        Mat4 r;
        for (int i = 0; i < 4; ++i)
            for (int j = 0; j < 4; ++j) r.m[i][j] = T(o.m[i][j]);
        return r;
    }
};
using Mat4f = Mat4<float>;
using Mat4d = Mat4<double>;

template <class T> VX_HOSTDEV inline Vec4<T> operator*(const Mat4<T>& a, Vec4<T> v) {
    Vec4<T> r;
    for (int i = 0; i < 4; ++i) r[i] = a.m[i][0] * v.x + a.m[i][1] * v.y + a.m[i][2] * v.z + a.m[i][3] * v.w;
    return r;
}
template <class T> VX_HOSTDEV inline Mat4<T> operator*(const Mat4<T>& a, const Mat4<T>& b) {
    Mat4<T> r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) {
            T s = T(0);
            for (int k = 0; k < 4; ++k) s += a.m[i][k] * b.m[k][j];
            r.m[i][j] = s;
        }
    return r;
}
/// Affine point transform (w = 1, no divide).
template <class T> VX_HOSTDEV inline Vec3<T> transformPoint(const Mat4<T>& a, Vec3<T> p) {
    return (a * Vec4<T>(p, T(1))).xyz();
}
/// Projective point transform with the homogeneous divide ("dehomogenise", TR §3).
template <class T> VX_HOSTDEV inline Vec3<T> projectPoint(const Mat4<T>& a, Vec3<T> p) {
    const Vec4<T> h = a * Vec4<T>(p, T(1));
    return Vec3<T>(h.x, h.y, h.z) / h.w;
}
/// Linear part (upper-left 3×3) applied to a direction.
template <class T> VX_HOSTDEV inline Vec3<T> transformVector(const Mat4<T>& a, Vec3<T> v) {
    return (a * Vec4<T>(v, T(0))).xyz();
}
template <class T> VX_HOSTDEV inline Mat4<T> transpose(const Mat4<T>& a) {
    Mat4<T> r;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) r.m[i][j] = a.m[j][i];
    return r;
}
template <class T> VX_HOSTDEV inline Vec3<T> column3(const Mat4<T>& a, int c) { return {a.m[0][c], a.m[1][c], a.m[2][c]}; }

/// Inverse by cofactors. Returns false (and leaves `out` untouched) when the determinant is zero or
/// not finite; callers that need a conditioning bound check it themselves (see conditionNumber()).
template <class T> VX_HOSTDEV inline bool invert(const Mat4<T>& a, Mat4<T>& out) {
    const T* m = &a.m[0][0];
    T inv[16];
    inv[0] = m[5] * m[10] * m[15] - m[5] * m[11] * m[14] - m[9] * m[6] * m[15] + m[9] * m[7] * m[14] + m[13] * m[6] * m[11] - m[13] * m[7] * m[10];
    inv[4] = -m[4] * m[10] * m[15] + m[4] * m[11] * m[14] + m[8] * m[6] * m[15] - m[8] * m[7] * m[14] - m[12] * m[6] * m[11] + m[12] * m[7] * m[10];
    inv[8] = m[4] * m[9] * m[15] - m[4] * m[11] * m[13] - m[8] * m[5] * m[15] + m[8] * m[7] * m[13] + m[12] * m[5] * m[11] - m[12] * m[7] * m[9];
    inv[12] = -m[4] * m[9] * m[14] + m[4] * m[10] * m[13] + m[8] * m[5] * m[14] - m[8] * m[6] * m[13] - m[12] * m[5] * m[10] + m[12] * m[6] * m[9];
    inv[1] = -m[1] * m[10] * m[15] + m[1] * m[11] * m[14] + m[9] * m[2] * m[15] - m[9] * m[3] * m[14] - m[13] * m[2] * m[11] + m[13] * m[3] * m[10];
    inv[5] = m[0] * m[10] * m[15] - m[0] * m[11] * m[14] - m[8] * m[2] * m[15] + m[8] * m[3] * m[14] + m[12] * m[2] * m[11] - m[12] * m[3] * m[10];
    inv[9] = -m[0] * m[9] * m[15] + m[0] * m[11] * m[13] + m[8] * m[1] * m[15] - m[8] * m[3] * m[13] - m[12] * m[1] * m[11] + m[12] * m[3] * m[9];
    inv[13] = m[0] * m[9] * m[14] - m[0] * m[10] * m[13] - m[8] * m[1] * m[14] + m[8] * m[2] * m[13] + m[12] * m[1] * m[10] - m[12] * m[2] * m[9];
    inv[2] = m[1] * m[6] * m[15] - m[1] * m[7] * m[14] - m[5] * m[2] * m[15] + m[5] * m[3] * m[14] + m[13] * m[2] * m[7] - m[13] * m[3] * m[6];
    inv[6] = -m[0] * m[6] * m[15] + m[0] * m[7] * m[14] + m[4] * m[2] * m[15] - m[4] * m[3] * m[14] - m[12] * m[2] * m[7] + m[12] * m[3] * m[6];
    inv[10] = m[0] * m[5] * m[15] - m[0] * m[7] * m[13] - m[4] * m[1] * m[15] + m[4] * m[3] * m[13] + m[12] * m[1] * m[7] - m[12] * m[3] * m[5];
    inv[14] = -m[0] * m[5] * m[14] + m[0] * m[6] * m[13] + m[4] * m[1] * m[14] - m[4] * m[2] * m[13] - m[12] * m[1] * m[6] + m[12] * m[2] * m[5];
    inv[3] = -m[1] * m[6] * m[11] + m[1] * m[7] * m[10] + m[5] * m[2] * m[11] - m[5] * m[3] * m[10] - m[9] * m[2] * m[7] + m[9] * m[3] * m[6];
    inv[7] = m[0] * m[6] * m[11] - m[0] * m[7] * m[10] - m[4] * m[2] * m[11] + m[4] * m[3] * m[10] + m[8] * m[2] * m[7] - m[8] * m[3] * m[6];
    inv[11] = -m[0] * m[5] * m[11] + m[0] * m[7] * m[9] + m[4] * m[1] * m[11] - m[4] * m[3] * m[9] - m[8] * m[1] * m[7] + m[8] * m[3] * m[5];
    inv[15] = m[0] * m[5] * m[10] - m[0] * m[6] * m[9] - m[4] * m[1] * m[10] + m[4] * m[2] * m[9] + m[8] * m[1] * m[6] - m[8] * m[2] * m[5];
    const T det = m[0] * inv[0] + m[1] * inv[4] + m[2] * inv[8] + m[3] * inv[12];
    if (!(det != T(0)) || det - det != T(0)) return false;  // zero, or Inf/NaN (x − x ≠ 0)
    const T invDet = T(1) / det;
    for (int i = 0; i < 16; ++i) {
        const T v = inv[i] * invDet;
        if (!(v == v)) return false;  // NaN
        (&out.m[0][0])[i] = v;
    }
    return true;
}

/// Maximum absolute row sum (the ∞-norm), for condition numbers κ∞(M) = ‖M‖∞ ‖M⁻¹‖∞.
template <class T> VX_HOSTDEV inline T normInf(const Mat4<T>& a) {
    T best = T(0);
    for (int i = 0; i < 4; ++i) {
        T s = T(0);
        for (int j = 0; j < 4; ++j) s += vxAbs(a.m[i][j]);
        best = vxMax(best, s);
    }
    return best;
}

}  // namespace vx
