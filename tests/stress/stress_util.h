#pragma once
// Helpers of the numerical-stability suite (issue 4): poisoned renders, an image sanity check, and
// an independent per-pixel oracle for constant volumes (chord length → sample count → α).

#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <sstream>
#include <string>
#include <vector>

#include "render_test_util.h"
#include "stress_renderer.h"
#include "vx/core/math.h"
#include "vx/geometry/camera.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/tf/transfer_function.h"
#include "vx/volume/volume.h"

namespace vx::stress {

/// An Int16 volume filled by f(x, y, z) (test::makeInt16Volume), translated to `origin`.
inline Volume makeVolume(std::array<int, 3> dims, Vec3d spacing,
                         const std::function<int(int, int, int)>& f, Vec3d origin = {0, 0, 0}) {
    Volume v = test::makeInt16Volume(dims, spacing, f);
    v.indexToPatient.m[0][3] = origin.x;
    v.indexToPatient.m[1][3] = origin.y;
    v.indexToPatient.m[2][3] = origin.z;
    return v;
}

/// Constant α per mm and grey pre-multiplied colour over the whole int16 range.
inline TransferFunction flatTf(double a, double grey = 0.5) {
    return TransferFunction(
        {{-40000, a, grey * a, grey * a, grey * a}, {40000, a, grey * a, grey * a, grey * a}});
}

/// Renders into an output poisoned with NaN, so a pixel the renderer never writes stays NaN.
/// `R`: StressRenderer (either backend; the CUDA one poisons its device output) or CpuRenderer.
template <class R>
inline std::vector<float> renderPoisoned(R& r, const RenderOptions& o, const TransferFunction& tf,
                                         RenderStats* stats = nullptr) {
    std::vector<float> img(std::size_t(o.width) * std::size_t(o.height) * 4,
                           std::numeric_limits<float>::quiet_NaN());
    r.render(o, tf, img, stats);
    return img;
}

/// Every value finite (so every pixel was written), 0 ≤ α ≤ 1 and 0 ≤ r, g, b ≤ α, up to float
/// rounding of the blend (kPremulSlack: a few ulps of 1 after thousands of blends).
inline constexpr float kPremulSlack = 1e-5f;
inline ::testing::AssertionResult imageSane(const std::vector<float>& img, int w, int h) {
    if (img.size() != std::size_t(w) * std::size_t(h) * 4) {
        return ::testing::AssertionFailure() << "image has " << img.size() << " floats";
    }
    for (std::size_t i = 0; i < img.size(); i += 4) {
        const int px = int((i / 4) % std::size_t(w)), py = int((i / 4) / std::size_t(w));
        for (int c = 0; c < 4; ++c) {
            if (!std::isfinite(img[i + std::size_t(c)])) {
                return ::testing::AssertionFailure()
                       << "pixel (" << px << ", " << py << ") channel " << c
                       << " is not finite (never written, or NaN/Inf): " << img[i + std::size_t(c)];
            }
        }
        const float a = img[i + 3];
        if (a < 0.0f || a > 1.0f + kPremulSlack) {
            return ::testing::AssertionFailure()
                   << "pixel (" << px << ", " << py << ") alpha " << a << " outside [0, 1]";
        }
        for (int c = 0; c < 3; ++c) {
            const float v = img[i + std::size_t(c)];
            if (v < -kPremulSlack || v > a + kPremulSlack) {
                return ::testing::AssertionFailure()
                       << "pixel (" << px << ", " << py << ") channel " << c << " = " << v
                       << " not pre-multiplied by alpha " << a;
            }
        }
    }
    return ::testing::AssertionSuccess();
}

// Image metrics shared with the ray-caster tests.
using test::maxAbsDiff;
using test::meanAbsDiff;
using test::meanAlpha;
inline bool bitEqual(const std::vector<float>& a, const std::vector<float>& b) {
    if (a.size() != b.size()) return false;
    for (std::size_t i = 0; i < a.size(); ++i) {
        std::uint32_t ua, ub;
        std::memcpy(&ua, &a[i], 4);
        std::memcpy(&ub, &b[i], 4);
        if (ua != ub) return false;
    }
    return true;
}

// ---- rays known independently of the renderer
// ----------------------------------------------------

/// A pixel's segment in volume index space: near point a, far point b (DESIGN.md §3).
struct Segment {
    Vec3d a, b;
};

/// An affine camera given by its inverse Q = P⁻¹ (image → volume): pixel (px, py) at depth z maps
/// to origin + (px+0.5)·ex + (py+0.5)·ey + z·ez. The oracle reads Q, the renderer gets P = Q⁻¹.
struct AffineCamera {
    Vec3d origin, ex, ey, ez;
    Mat4d inverseP() const {
        Mat4d q = Mat4d::identity();
        for (int r = 0; r < 3; ++r) {
            q.m[r][0] = ex[r];
            q.m[r][1] = ey[r];
            q.m[r][2] = ez[r];
            q.m[r][3] = origin[r];
        }
        return q;
    }
    Mat4d projection() const {
        Mat4d p;
        if (!invert(inverseP(), p)) throw std::runtime_error("affine camera is singular");
        return p;
    }
    Segment segment(int px, int py) const {
        const Vec3d a = origin + ex * (px + 0.5) + ey * (py + 0.5);
        return {a, a + ez};
    }
};

/// Looks along index axis `w` (sign `s`): image x ↔ axis u = (w+1)%3, y ↔ v = (w+2)%3, pixel
/// centre px ↔ u = px exactly (so the first and last columns lie in the box faces), depth from one
/// voxel before the box to one after.
inline AffineCamera axisCamera(const std::array<int, 3>& dims, int w, int s) {
    const int u = (w + 1) % 3, v = (w + 2) % 3;
    AffineCamera c{};
    c.ex[u] = 1.0;
    c.ey[v] = 1.0;
    c.origin[u] = -0.5;
    c.origin[v] = -0.5;
    c.origin[w] = s > 0 ? -1.0 : double(dims[w]);
    c.ez[w] = s > 0 ? double(dims[w] + 1) : -double(dims[w] + 1);
    return c;
}

/// Pixel segments of a VTK-style perspective camera, computed from its parameters (not from P).
inline Segment perspectiveSegment(const CameraParams& c, const Mat4d& indexToPatient, int w, int h,
                                  int px, int py) {
    const Vec3d fwd = normalize(c.focalPoint - c.position);
    const Vec3d right = normalize(cross(fwd, c.viewUp));
    const Vec3d up = cross(right, fwd);
    const double t = std::tan(0.5 * c.viewAngleDeg * 3.14159265358979323846 / 180.0);
    const double aspect = double(w) / double(h);
    const double xn = 2.0 * (px + 0.5) / w - 1.0, yn = 1.0 - 2.0 * (py + 0.5) / h;
    const Vec3d dir = fwd + right * (xn * t * aspect) + up * (yn * t);  // at unit depth
    Mat4d toIndex;
    invert(indexToPatient, toIndex);
    return {transformPoint(toIndex, c.position + dir * c.clippingNear),
            transformPoint(toIndex, c.position + dir * c.clippingFar)};
}

/// [s0, s1] ⊂ [0, 1] of segment a→b inside the box [−e, n−1+e]³ (slab method, written apart from
/// clip.h); empty when s0 > s1.
inline std::array<double, 2> clipSegment(const Segment& sg, const std::array<int, 3>& dims,
                                         double e) {
    double s0 = 0.0, s1 = 1.0;
    for (int k = 0; k < 3; ++k) {
        const double lo = -e, hi = double(dims[k] - 1) + e;
        const double a = sg.a[k], d = sg.b[k] - sg.a[k];
        if (d == 0.0) {
            if (a < lo || a > hi) return {1.0, 0.0};
            continue;
        }
        double ta = (lo - a) / d, tb = (hi - a) / d;
        if (ta > tb) std::swap(ta, tb);
        s0 = std::max(s0, ta);
        s1 = std::min(s1, tb);
    }
    return {s0, s1};
}

/// The range of sample counts a correct renderer may take on this segment: the box shrunk and
/// grown by `e` index units bounds rounding in P⁻¹; the far end may gain the renderer's documented
/// inclusive-end tolerance (march.h inclusiveEnd: 1e-4 + 1e-6·λ).
inline std::array<int, 2> sampleCountRange(const Segment& sg, const std::array<int, 3>& dims,
                                           double step, double e) {
    const double len = length(sg.b - sg.a);
    auto count = [&](double ee, bool loose) {
        const auto s = clipSegment(sg, dims, ee);
        if (s[0] > s[1]) return 0;
        double chord = (s[1] - s[0]) * len;
        if (loose) chord += 1e-4 + 1e-6 * s[1] * len + 1e-9 * chord;
        return int(std::floor(chord / step)) + 1;
    };
    return {count(-e, false), count(e, true)};
}

/// α and grey of a constant volume after n samples, flat TF of α `a` per unit mm (unit 1), grey g,
/// step `step` index units along a ray whose index direction has ‖M·d̂‖ = mmPerIndex.
inline double constantAlpha(double a, double step, double mmPerIndex, int n) {
    const double ac = 1.0 - std::pow(1.0 - a, step * mmPerIndex);
    return 1.0 - std::pow(1.0 - ac, n);
}

inline double mmPerIndex(const Mat4d& m, const Segment& sg) {
    const Vec3d d = normalize(sg.b - sg.a);
    return length(transformVector(m, d));
}

/// Checks every pixel of a constant-volume render against the oracle: α must equal the α of some
/// sample count in the allowed range (within tol), and grey·α in colour. Returns the number of
/// pixels whose ray surely hits the box (range lower end ≥ 1), so callers can require non-trivial
/// images.
template <class SegmentOf>
inline int checkConstantImage(const std::vector<float>& img, int w, int h, const Volume& vol,
                              double step, double a, double grey, double e, float tol,
                              SegmentOf segmentOf, const std::string& what) {
    int hits = 0, failures = 0;
    for (int py = 0; py < h; ++py) {
        for (int px = 0; px < w; ++px) {
            const Segment sg = segmentOf(px, py);
            const auto range = sampleCountRange(sg, vol.dims, step, e);
            const double mm = mmPerIndex(vol.indexToPatient, sg);
            const float got = img[(std::size_t(py) * w + px) * 4 + 3];
            const float gotGrey = img[(std::size_t(py) * w + px) * 4 + 0];
            bool ok = false;
            double nearest = 1e30;
            for (int n = range[0]; n <= std::max(range[0], range[1]); ++n) {
                const double want = constantAlpha(a, step, mm, n);
                nearest = std::abs(want - got) < std::abs(nearest - got) ? want : nearest;
                if (std::abs(got - want) <= tol && std::abs(gotGrey - grey * want) <= tol)
                    ok = true;
            }
            if (range[0] >= 1) ++hits;
            if (!ok && failures++ < 5) {
                ADD_FAILURE() << what << ": pixel (" << px << ", " << py << ") alpha " << got
                              << " grey " << gotGrey << ", expected samples in [" << range[0]
                              << ", " << range[1] << "] (nearest alpha " << nearest << ")";
            }
        }
    }
    if (failures > 5) ADD_FAILURE() << what << ": " << failures << " pixels wrong in all";
    return hits;
}

// ---- a hand compositor, written apart from march.h ----------------------------------------------

/// Trilinear interpolation with voxel centres at integers, clamped to the box (a one-voxel axis
/// is constant along that axis).
inline double trilinear(const Volume& v, Vec3d p) {
    int i0[3], i1[3];
    double f[3];
    for (int a = 0; a < 3; ++a) {
        const int n = v.dims[std::size_t(a)];
        const double c = std::clamp(p[a], 0.0, double(n - 1));
        int k = int(std::floor(c));
        if (k > n - 2) k = std::max(0, n - 2);
        i0[a] = k;
        i1[a] = std::min(k + 1, n - 1);
        f[a] = c - k;
    }
    double r = 0.0;
    for (int corner = 0; corner < 8; ++corner) {
        double w = 1.0;
        int idx[3];
        for (int a = 0; a < 3; ++a) {
            const bool hi = (corner >> a) & 1;
            w *= hi ? f[a] : 1.0 - f[a];
            idx[a] = hi ? i1[a] : i0[a];
        }
        if (w != 0.0) r += w * v.at(idx[0], idx[1], idx[2]);
    }
    return r;
}

/// Front-to-back composite of the exact TF (not its table) at λ_j = λ_near + (j + jitter)·Δ over
/// the chord of `sg` in the box (DESIGN.md §3), in double. `count` < 0: from the chord.
inline Vec4d handComposite(const Volume& v, const TransferFunction& tf, const Segment& sg,
                           double step, double jitter = 0.0, int count = -1) {
    const auto s = clipSegment(sg, v.dims, 0.0);
    Vec4d c{0, 0, 0, 0};
    if (s[0] > s[1]) return c;
    const double len = length(sg.b - sg.a);
    const Vec3d d = (sg.b - sg.a) / len;
    const double t0 = s[0] * len, t1 = s[1] * len;
    if (count < 0) count = int(std::floor((t1 - t0) / step - jitter + 1e-9)) + 1;
    const double e = step * length(transformVector(v.indexToPatient, d)) / tf.unitDistance();
    for (int j = 0; j < count; ++j) {
        const Vec4d t = tf.evaluate(trilinear(v, sg.a + d * (t0 + (j + jitter) * step)));
        if (!(t.w > 0)) continue;
        const double a = t.w >= 1 ? 1.0 : 1.0 - std::pow(1.0 - t.w, e);
        const double k = (1.0 - c.w) * a / t.w;
        c.x += k * t.x;
        c.y += k * t.y;
        c.z += k * t.z;
        c.w += (1.0 - c.w) * a;
    }
    return c;
}

inline Vec4d pixelOf(const std::vector<float>& img, int w, int px, int py) {
    const std::size_t i = (std::size_t(py) * std::size_t(w) + std::size_t(px)) * 4;
    return {img[i], img[i + 1], img[i + 2], img[i + 3]};
}

}  // namespace vx::stress
