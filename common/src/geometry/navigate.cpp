#include "vx/geometry/navigate.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <stdexcept>
#include <string>

namespace vx {

namespace {

constexpr double kDeg = std::numbers::pi / 180.0;

/// Per voxel what it does to a view of the target.
enum VoxelClass : std::uint8_t { kClear = 0, kTissue = 1, kOtherSegment = 2, kTarget = 3 };

/// Everything the candidates share: the classes, the target's voxels, its box and the volume's.
struct Scene {
    std::array<int, 3> dims{};
    Mat4d m, inv;  // IndexToPatient and its inverse
    std::vector<std::uint8_t> cls;
    std::vector<Vec3d> targetVoxels;  // patient space
    std::vector<Vec3d> rayStarts;     // a strided subset of targetVoxels
    std::array<Vec3d, 8> boxCorners;  // the target's voxels' extent, patient space
    std::array<Vec3d, 8> volumeCorners;
    Vec3d focal;  // centre of the target's box
    double stepMm = 1.0;
};

template <class T>
void classify(const std::vector<T>& labels, int target, std::vector<std::uint8_t>& cls) {
    cls.resize(labels.size());
    for (std::size_t i = 0; i < labels.size(); ++i)
        cls[i] = labels[i] == T(target) ? kTarget : (labels[i] != 0 ? kOtherSegment : kClear);
}

Scene makeScene(const Volume& labelMap, const SegmentStats& target, const NavigationOptions& o,
                const Volume* ct) {
    if (o.width <= 0 || o.height <= 0)
        throw std::invalid_argument("Navigation needs a positive image size.");
    if (!(o.fill > 0.0 && o.fill < 1.0))
        throw std::invalid_argument("Navigation's fill must lie in (0, 1).");
    if (!(o.viewAngleDeg > 0.0 && o.viewAngleDeg < 180.0))
        throw std::invalid_argument("Navigation's view angle must lie in (0, 180) degrees.");
    if (o.maxRays < 1) throw std::invalid_argument("Navigation needs at least one occlusion ray.");
    if (target.voxels == 0) throw std::invalid_argument("Cannot navigate to an empty segment.");
    Scene s;
    s.dims = labelMap.dims;
    s.m = labelMap.indexToPatient;
    if (!invert(s.m, s.inv))
        throw std::invalid_argument("The label map's IndexToPatient is singular.");
    for (int a = 0; a < 3; ++a)
        if (target.boxMin[std::size_t(a)] < 0 ||
            target.boxMax[std::size_t(a)] >= s.dims[std::size_t(a)] ||
            target.boxMin[std::size_t(a)] > target.boxMax[std::size_t(a)])
            throw std::invalid_argument("Segment " + std::to_string(target.label) +
                                        ": its bounding box lies outside the label map.");
    std::visit(
        [&](const auto& v) {
            using T = typename std::decay_t<decltype(v)>::value_type;
            if constexpr (std::is_same_v<T, std::uint8_t> || std::is_same_v<T, std::uint16_t>) {
                classify(v, target.label, s.cls);
            } else {
                throw std::invalid_argument(
                    std::string("A label map must be uint8 or uint16, not ") +
                    toString(labelMap.type()) + ".");
            }
        },
        labelMap.storage());
    if (ct) {
        if (!sameGrid(
                *ct, labelMap,
                0.01 * std::min({labelMap.spacing.x, labelMap.spacing.y, labelMap.spacing.z})))
            throw std::invalid_argument(
                "Navigation: the CT and the label map are not on one grid.");
        std::visit(
            [&](const auto& v) {
                for (std::size_t i = 0; i < v.size(); ++i)
                    if (s.cls[i] == kClear && double(v[i]) >= o.tissueHu) s.cls[i] = kTissue;
            },
            ct->storage());
    }
    const auto& d = s.dims;
    for (int z = target.boxMin[2]; z <= target.boxMax[2]; ++z)
        for (int y = target.boxMin[1]; y <= target.boxMax[1]; ++y)
            for (int x = target.boxMin[0]; x <= target.boxMax[0]; ++x)
                if (s.cls[(std::size_t(z) * std::size_t(d[1]) + std::size_t(y)) *
                              std::size_t(d[0]) +
                          std::size_t(x)] == kTarget)
                    s.targetVoxels.push_back(
                        transformPoint(s.m, Vec3d{double(x), double(y), double(z)}));
    if (s.targetVoxels.empty())
        throw std::invalid_argument("Segment " + std::to_string(target.label) +
                                    " has no voxels in the label map.");
    const std::size_t stride =
        (s.targetVoxels.size() + std::size_t(o.maxRays) - 1) / std::size_t(o.maxRays);
    for (std::size_t i = stride / 2; i < s.targetVoxels.size(); i += stride)
        s.rayStarts.push_back(s.targetVoxels[i]);

    // The box reaches half a voxel past the outer voxel centres (their cells), within the sampled
    // box.
    Vec3d lo, hi;
    for (int a = 0; a < 3; ++a) {
        lo[a] = std::max(0.0, target.boxMin[std::size_t(a)] - 0.5);
        hi[a] = std::min(double(d[std::size_t(a)] - 1), target.boxMax[std::size_t(a)] + 0.5);
    }
    for (int c = 0; c < 8; ++c) {
        s.boxCorners[std::size_t(c)] = transformPoint(
            s.m, Vec3d{(c & 1) ? hi.x : lo.x, (c & 2) ? hi.y : lo.y, (c & 4) ? hi.z : lo.z});
        s.volumeCorners[std::size_t(c)] =
            transformPoint(s.m, Vec3d{(c & 1) ? d[0] - 1.0 : 0.0, (c & 2) ? d[1] - 1.0 : 0.0,
                                      (c & 4) ? d[2] - 1.0 : 0.0});
    }
    s.focal = transformPoint(s.m, (lo + hi) * 0.5);
    s.stepMm = std::min({labelMap.spacing.x, labelMap.spacing.y, labelMap.spacing.z});
    if (!(s.stepMm > 0.0)) s.stepMm = 1.0;
    return s;
}

/// The --view convention's azimuth and elevation of a direction toward the camera.
void azimuthElevation(const Vec3d& t, double& az, double& el) {
    el = std::asin(std::clamp(t.z, -1.0, 1.0));
    az = (std::abs(t.x) < 1e-12 && std::abs(t.y) < 1e-12) ? 0.0 : std::atan2(t.x, -t.y);
}

/// The camera along `t` at the distance where the target's projected box fills o.fill of the
/// image (its larger extent, against the side it runs along), every box corner inside.
CameraParams frameTarget(const Scene& s, const Vec3d& t, const NavigationOptions& o) {
    double az = 0.0, el = 0.0;
    azimuthElevation(t, az, el);
    // The --view camera's up for this azimuth and elevation, so the two conventions agree.
    const Vec3d up{-std::sin(el) * std::sin(az), std::sin(el) * std::cos(az), std::cos(el)};
    const Vec3d right = normalize(cross(up, t));
    const Vec3d trueUp = cross(t, right);
    const double tanV = std::tan(0.5 * o.viewAngleDeg * kDeg);
    const double aspect = double(o.width) / double(o.height);
    double maxDepth = -std::numeric_limits<double>::infinity();
    for (const Vec3d& c : s.boxCorners) maxDepth = std::max(maxDepth, dot(c - s.focal, t));
    // NDC of each corner with the camera at distance D: the extents and the farthest corner.
    auto measure = [&](double D, double& extent, double& farthest) {
        double xLo = 1e300, xHi = -1e300, yLo = 1e300, yHi = -1e300;
        for (const Vec3d& c : s.boxCorners) {
            const Vec3d r = c - s.focal;
            const double depth = D - dot(r, t);
            const double x = dot(r, right) / (depth * tanV * aspect),
                         y = dot(r, trueUp) / (depth * tanV);
            xLo = std::min(xLo, x), xHi = std::max(xHi, x), yLo = std::min(yLo, y),
            yHi = std::max(yHi, y);
        }
        extent = 0.5 * std::max(xHi - xLo, yHi - yLo);  // NDC spans 2
        farthest = std::max({-xLo, xHi, -yLo, yHi});
    };
    const double radius = std::max(maxDepth, 1e-6);
    double lo = radius * (1.0 + 1e-6), hi = 2.0 * radius;
    double extent = 0.0, farthest = 0.0;
    for (int i = 0; i < 200; ++i) {  // grow until the box is smaller than wanted
        measure(hi, extent, farthest);
        if (extent <= o.fill) break;
        lo = hi;
        hi *= 2.0;
    }
    // Farther is smaller (each corner's NDC shrinks toward the centre as D grows): bisect.
    for (int i = 0; i < 100; ++i) {
        const double mid = 0.5 * (lo + hi);
        measure(mid, extent, farthest);
        (extent > o.fill ? lo : hi) = mid;
    }
    double D = hi;
    // Perspective puts near corners farther out than far ones: keep each inside the image.
    const double edge = 0.5 * (1.0 + o.fill);
    for (int i = 0; i < 200; ++i) {
        measure(D, extent, farthest);
        if (farthest <= edge) break;
        D *= 1.01;
    }
    CameraParams cam;
    cam.viewAngleDeg = o.viewAngleDeg;
    cam.focalPoint = s.focal;
    cam.position = s.focal + t * D;
    cam.viewUp = up;
    // Near and far bracket the whole volume (so what lies behind the target shows), the near plane
    // in front of the target even with the camera inside the volume.
    double nearest = 1e300, farthestDepth = 0.0, targetNearest = 1e300;
    for (const Vec3d& c : s.volumeCorners) {
        const double depth = D - dot(c - s.focal, t);
        nearest = std::min(nearest, depth);
        farthestDepth = std::max(farthestDepth, depth);
    }
    for (const Vec3d& c : s.boxCorners)
        targetNearest = std::min(targetNearest, D - dot(c - s.focal, t));
    cam.clippingNear = std::min(std::max(nearest * 0.99, D * 1e-3), 0.5 * targetNearest);
    cam.clippingFar = std::max(farthestDepth * 1.01, cam.clippingNear * 2.0);
    return cam;
}

/// The front of the target along t: max t·x over its voxels, plus one voxel's reach along t (its
/// smooth boundary extends one voxel past its voxels), so the plane never touches what it shows.
double frontOf(const Scene& s, const Vec3d& t) {
    double h = -std::numeric_limits<double>::infinity();
    for (const Vec3d& p : s.targetVoxels) h = std::max(h, dot(t, p));
    double reach = 0.0;
    for (int a = 0; a < 3; ++a) reach += std::abs(dot(t, column3(s.m, a)));
    return h + reach * (1.0 + 1e-3);  // a hair more, so rounding never puts a point on the plane
}

/// Mean weighted occluder length (mm) from the ray starts to the camera at `eye`: what lies beyond
/// the clip plane (t·x > front) counts cutWeight, what stays between it and the target counts 1.
double occlusion(const Scene& s, const Vec3d& t, const Vec3d& eye, double front,
                 const NavigationOptions& o) {
    const auto& d = s.dims;
    const double weight[4] = {0.0, o.tissueWeight, 1.0, 0.0};
    double total = 0.0;
    for (const Vec3d& start : s.rayStarts) {
        const Vec3d toEye = eye - start;
        const double len = length(toEye);
        const Vec3d dir = toEye / len;
        const Vec3d p0 = transformPoint(s.inv, start);
        const Vec3d dp = transformVector(s.inv, dir * s.stepMm);
        const double along = dot(t, dir);
        const double planeAt =
            along > 0.0 ? (front - dot(t, start)) / along : 1e300;  // λ of the plane
        double sum = 0.0;
        for (int k = 1;; ++k) {
            const double lambda = k * s.stepMm;
            if (lambda >= len) break;
            const Vec3d p = p0 + dp * double(k);
            const long x = std::lround(p.x), y = std::lround(p.y), z = std::lround(p.z);
            if (x < 0 || y < 0 || z < 0 || x >= d[0] || y >= d[1] || z >= d[2])
                break;  // left the volume
            const std::uint8_t c =
                s.cls[(std::size_t(z) * std::size_t(d[1]) + std::size_t(y)) * std::size_t(d[0]) +
                      std::size_t(x)];
            if (c == kClear || c == kTarget) continue;
            sum += weight[c] * s.stepMm * (lambda > planeAt ? o.cutWeight : 1.0);
        }
        total += sum;
    }
    return total / double(s.rayStarts.size());
}

Navigation navigateAlong(const Scene& s, int label, const Vec3d& t, const NavigationOptions& o,
                         NavigationCandidate cand) {
    Navigation n;
    n.label = label;
    n.toCamera = t;
    double az = 0.0, el = 0.0;
    azimuthElevation(t, az, el);
    n.azimuthDeg = az / kDeg;
    n.elevationDeg = el / kDeg;
    n.camera = frameTarget(s, t, o);
    n.projection = projectionFromCamera(n.camera, s.m, o.width, o.height);
    // Visible iff t·x < front, x = M·p + o in patient space: (−Mᵀt)·p + (front − t·o) > 0.
    const double front = frontOf(s, t);
    Vec3d normal;
    for (int a = 0; a < 3; ++a) normal[a] = -dot(t, column3(s.m, a));
    const Vec3d origin = column3(s.m, 3);
    const double scale = 1.0 / length(normal);  // unit normal in index space: d in voxels
    n.clipPlanes.push_back(Vec4d(normal * scale, (front - dot(t, origin)) * scale));
    n.chosen = cand;
    return n;
}

NavigationCandidate evaluate(const Scene& s, const Vec3d& t, const NavigationOptions& o) {
    NavigationCandidate c;
    c.toCamera = t;
    const CameraParams cam = frameTarget(s, t, o);
    c.occlusion = occlusion(s, t, cam.position, frontOf(s, t), o);
    c.prior = navigationPrior(t);
    c.cost = (c.occlusion + 1.0) * (1.0 + c.prior);  // +1 mm: the prior still orders clear views
    return c;
}

}  // namespace

std::vector<Vec3d> navigationDirections() {
    std::vector<Vec3d> out;
    for (double el : {0.0, 30.0, -30.0, 60.0, -60.0}) {
        for (int k = 0; k < 12; ++k) {
            // Anterior first, then alternately left and right of it: ties keep the frontal view.
            const int step = (k + 1) / 2 * (k % 2 == 1 ? 1 : -1);
            const double az = 30.0 * step * kDeg, e = el * kDeg;
            out.push_back(
                Vec3d{std::cos(e) * std::sin(az), -std::cos(e) * std::cos(az), std::sin(e)});
        }
    }
    out.push_back(Vec3d{0, 0, 1});
    out.push_back(Vec3d{0, 0, -1});
    return out;
}

double navigationPrior(const Vec3d& toCamera) {
    const Vec3d t = normalize(toCamera);
    const double anterior = -t.y, vertical = std::abs(t.z);
    return 0.25 * (1.0 - anterior) + 0.75 * vertical;
}

Navigation navigateToSegment(const Volume& labelMap, const SegmentStats& target,
                             const NavigationOptions& o, const Volume* ct) {
    const Scene s = makeScene(labelMap, target, o, ct);
    std::vector<NavigationCandidate> all;
    std::size_t best = 0;
    for (const Vec3d& t : navigationDirections()) {
        all.push_back(evaluate(s, t, o));
        if (all.back().cost < all[best].cost) best = all.size() - 1;
    }
    Navigation n = navigateAlong(s, target.label, all[best].toCamera, o, all[best]);
    n.candidates = std::move(all);
    return n;
}

Navigation navigateFromDirection(const Volume& labelMap, const SegmentStats& target,
                                 const Vec3d& toCamera, const NavigationOptions& o,
                                 const Volume* ct) {
    const Vec3d t = normalize(toCamera);
    if (!(length(t) > 0.5) || !std::isfinite(t.x + t.y + t.z))
        throw std::invalid_argument("Navigation needs a finite, non-zero direction.");
    const Scene s = makeScene(labelMap, target, o, ct);
    const NavigationCandidate c = evaluate(s, t, o);
    Navigation n = navigateAlong(s, target.label, t, o, c);
    n.candidates = {c};
    return n;
}

std::vector<LabelTf> emphasiseSegment(int target, const std::vector<int>& labels,
                                      const TransferFunction& frameTf,
                                      const std::vector<LabelTf>& own, double fade,
                                      const std::vector<int>& hidden) {
    std::vector<LabelTf> out;
    for (int label : labels) {
        if (std::find(hidden.begin(), hidden.end(), label) != hidden.end()) continue;
        const auto it = std::find_if(own.begin(), own.end(),
                                     [&](const LabelTf& l) { return l.label == label; });
        const TransferFunction& base = it == own.end() ? frameTf : it->tf;
        if (label == target) {
            if (it != own.end()) out.push_back({label, base});  // else the frame's TF serves it
        } else {
            out.push_back({label, withOpacityScaled(base, fade)});
        }
    }
    return out;
}

}  // namespace vx
