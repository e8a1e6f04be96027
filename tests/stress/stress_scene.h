#pragma once
// Randomized scenes for the property checks (issue 4), shared by vx_stress_test (a few fixed seeds)
// and vx_stress_random (thousands). Every scene is a pure function of its seed, so a failure is
// reproduced by its seed alone.

#include <array>
#include <cmath>
#include <cstdint>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "stress_util.h"

namespace vx::stress {

struct Scene {
    std::uint64_t seed = 0;
    Volume volume;
    TransferFunction tf;
    RenderOptions options;
    bool tfHasStep = false;  ///< coincident keypoints: a sample may legitimately flip across it
    std::string description;
};

namespace scene_detail {

inline Mat4d rotation(std::mt19937_64& rng) {
    std::normal_distribution<double> n(0.0, 1.0);
    // A uniformly random rotation from a random unit quaternion.
    double q[4] = {n(rng), n(rng), n(rng), n(rng)};
    const double l = std::sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
    for (double& c : q) c /= l;
    const double w = q[0], x = q[1], y = q[2], z = q[3];
    Mat4d m = Mat4d::identity();
    m.m[0][0] = 1 - 2 * (y * y + z * z);
    m.m[0][1] = 2 * (x * y - z * w);
    m.m[0][2] = 2 * (x * z + y * w);
    m.m[1][0] = 2 * (x * y + z * w);
    m.m[1][1] = 1 - 2 * (x * x + z * z);
    m.m[1][2] = 2 * (y * z - x * w);
    m.m[2][0] = 2 * (x * z - y * w);
    m.m[2][1] = 2 * (y * z + x * w);
    m.m[2][2] = 1 - 2 * (x * x + y * y);
    return m;
}

}  // namespace scene_detail

/// Builds the scene of `seed`. `allowSteps`: whether the TF may have coincident keypoints.
inline Scene makeScene(std::uint64_t seed, bool allowSteps = true) {
    std::mt19937_64 rng(seed * 0x9E3779B97F4A7C15ull + 12345);
    auto uni = [&](double a, double b) {
        return std::uniform_real_distribution<double>(a, b)(rng);
    };
    auto pick = [&](int n) { return int(std::uniform_int_distribution<int>(0, n - 1)(rng)); };
    Scene s;
    s.seed = seed;
    std::ostringstream d;

    const int sizes[] = {1, 2, 3, 5, 8, 9, 13, 17, 24, 31, 33};
    std::array<int, 3> dims{};
    for (int& n : dims) n = sizes[pick(11)];
    if (pick(6) == 0) dims[std::size_t(pick(3))] = 2;  // a thin slab
    Vec3d spacing{uni(0.3, 3), uni(0.3, 3), uni(0.3, 3)};
    if (pick(5) == 0) spacing = Vec3d{0.3, 0.3, 10};  // strongly anisotropic CT
    const int pattern = pick(4);
    const double amp = std::pow(10.0, uni(1, 4.2));  // 10 … 16000 HU
    const double offset = uni(-1000, 1500);
    const double fx = uni(0.05, 0.9), fy = uni(0.05, 0.9), fz = uni(0.05, 0.9);
    const Vec3d ball{uni(0, dims[0]), uni(0, dims[1]), uni(0, dims[2])};
    const double radius = uni(1, 12);
    auto value = [&](int x, int y, int z) -> int {
        switch (pattern) {
            case 0:  // smooth
                return int(offset + amp * std::sin(fx * x + 0.3) * std::cos(fy * y - fz * z));
            case 1: {  // a ball in air: lots of empty space for skipping
                const double r = length(Vec3d{double(x), double(y), double(z)} - ball);
                return r < radius ? int(offset + amp * (1 - r / radius)) : -1000;
            }
            case 2:  // noise
                return int(offset + amp * (double((x * 73856093u ^ y * 19349663u ^ z * 83492791u ^
                                                   std::uint32_t(seed)) %
                                                  1000) /
                                               500.0 -
                                           1.0));
            default:  // sharp layers
                return (x + 2 * y + 3 * z) % 7 < 2 ? int(offset + amp) : int(offset);
        }
    };
    s.volume = makeVolume(dims, spacing, value);
    const double logT = uni(0, 5);  // patient translation up to 1e5 mm
    Mat4d m = scene_detail::rotation(rng) * s.volume.indexToPatient;
    m.m[0][3] = std::pow(10.0, logT) * uni(-1, 1);
    m.m[1][3] = std::pow(10.0, logT) * uni(-1, 1);
    m.m[2][3] = std::pow(10.0, logT) * uni(-1, 1);
    s.volume.indexToPatient = m;
    d << "dims " << dims[0] << "x" << dims[1] << "x" << dims[2] << " spacing " << spacing.x << ","
      << spacing.y << "," << spacing.z << " pattern " << pattern << " amp " << amp;

    // The TF: 2–7 keypoints at least 50 HU apart (bounded slopes), sometimes a step.
    const auto vr = s.volume.valueRange();
    const int np = 2 + pick(6);
    std::vector<TfPoint> pts;
    double x = vr[0] - uni(0, 200);
    for (int k = 0; k < np; ++k) {
        const double a = pick(4) == 0 ? 0.0 : uni(0, 0.6);
        const double g = uni(0, 1);
        pts.push_back({x, a, a * g, a * uni(0, 1), a * (1 - g)});
        if (allowSteps && k + 1 < np && !s.tfHasStep && pick(2 * np) == 0) {
            const double a2 = uni(0, 0.6);
            pts.push_back({x, a2, a2, 0.5 * a2, 0.1 * a2});
            s.tfHasStep = true;
        }
        x += std::max(50.0, (vr[1] - vr[0] + 400) / np * uni(0.3, 1.5));
    }
    s.tf = TransferFunction(pts, uni(0.5, 2.0));

    RenderOptions& o = s.options;
    o.width = 16 + pick(25);
    o.height = 16 + pick(25);
    const double zoom = pick(6) == 0 ? uni(4, 15) : uni(0.7, 2.5);  // sometimes inside the volume
    const NamedView view{uni(-180, 180), uni(-89, 89), zoom};
    CameraParams cam = cameraForNamedView(view, dims, s.volume.indexToPatient, o.width, o.height);
    const int camKind = pick(5);
    if (camKind == 0) {  // extreme near/far: near down to 1e-6 of its fitted value, far up to 1e3×
        cam.clippingNear *= std::pow(10.0, uni(-6, 0));
        cam.clippingFar *= std::pow(10.0, uni(0, 3));
        cam.clippingNear = std::max(cam.clippingNear, 1e-6 * cam.clippingFar);  // the range
    } else if (camKind == 1) {  // extreme field of view, camera moved to keep the volume in view
        cam.viewAngleDeg = pick(2) == 0 ? uni(0.01, 2) : uni(120, 175);
        const double k = std::tan(0.5 * 30 * 3.14159265358979 / 180) /
                         std::tan(0.5 * cam.viewAngleDeg * 3.14159265358979 / 180);
        cam.position = cam.focalPoint + (cam.position - cam.focalPoint) * k;
        cam.clippingFar = length(cam.position - cam.focalPoint) * 3 + 1e3;
        cam.clippingNear = std::max(1e-3, 1e-6 * cam.clippingFar);  // near/far ≥ 1e-6
    } else if (camKind == 2) {                                      // parallel projection
        cam.parallelProjection = true;
        cam.parallelScale = uni(0.3, 1.2) * length(cam.position - cam.focalPoint) * 0.27;
    }
    o.projection = projectionFromCamera(cam, s.volume.indexToPatient, o.width, o.height);
    const int mode = pick(10);
    o.mode = mode < 7 ? IntegrationMode::Composite
                      : (mode == 7 ? IntegrationMode::MaximumIntensity
                                   : (mode == 8 ? IntegrationMode::MinimumIntensity
                                                : IntegrationMode::AverageIntensity));
    o.preintegrate = pick(2) == 0;
    o.shade = pick(3) == 0;
    o.jitter = pick(3) == 0;
    o.step = float(std::pow(2.0, uni(-2.5, 0.3)));
    const float erts[] = {1.0f, 0.99f, 0.95f, 0.999f};
    o.ertThreshold = erts[pick(4)];
    const std::vector<int> bricks[] = {{8, 64}, {2, 4}, {4, 16, 64}, {8}};
    o.brickSizes = bricks[pick(4)];
    const int planes = pick(3) == 0 ? 1 + pick(3) : 0;
    for (int k = 0; k < planes; ++k) {
        Vec3d nrm{uni(-1, 1), uni(-1, 1), uni(-1, 1)};
        const Vec3d at{uni(0, dims[0] - 1), uni(0, dims[1] - 1), uni(0, dims[2] - 1)};
        if (pick(3) == 0) nrm = Vec3d{1, 0, 0};  // coplanar with a grid plane
        o.clipPlanes.push_back({nrm.x, nrm.y, nrm.z, -dot(nrm, at)});
    }
    d << " mode " << int(o.mode) << " pre " << o.preintegrate << " shade " << o.shade << " jitter "
      << o.jitter << " step " << o.step << " ert " << o.ertThreshold << " planes " << planes
      << " zoom " << zoom << " camera " << camKind << " fov " << cam.viewAngleDeg << " near "
      << cam.clippingNear << " far " << cam.clippingFar << " tfStep " << s.tfHasStep << " image "
      << o.width << "x" << o.height;
    s.description = d.str();
    return s;
}

/// The projection of the same camera nudged by a tiny rigid motion: a rotation of `angle` radians
/// about the image's vertical axis through the image centre and a shift of `shift` pixels.
inline Mat4d perturbProjection(const Mat4d& p, int w, int h, double angle, double shift) {
    Mat4d t = Mat4d::identity();
    const double c = std::cos(angle), s = std::sin(angle);
    // In image space: x' = cx + c(x − cx) + shift (small rotation mixing x with depth z).
    const double cx = 0.5 * w;
    t.m[0][0] = c;
    t.m[0][2] = s * 1e-3;
    t.m[0][3] = cx - c * cx + shift;
    t.m[1][3] = 0.37 * shift;
    (void)h;
    return t * p;
}

/// Results of the property checks on one scene.
struct PropertyResult {
    bool sane = true;
    std::string saneMessage;
    double f32VsF64 = 0.0;      ///< max |f32 − f64| (scenes without TF steps only; else −1)
    double skipVsNoSkip = 0.0;  ///< max |skip − no skip|
    /// Bit-exact repeatability. CPU: 1, 2 and 3 threads and a second render with 2 (the result
    /// must not depend on the thread count or tile order). CUDA (no thread count to vary): the
    /// same frame rendered twice more on the same renderer (no races, no order-dependent sums).
    bool bitExact = true;
    double perturbation = 0.0;  ///< max |image − image of the nudged camera| (no steps; else −1)
    /// CUDA backend only (else −1): max |GPU float32 − CPU float64|, the GPU image against the
    /// CPU backend's float64 reference path (no TF steps; else −1). Same bound as f32VsF64: the
    /// two float64 paths run the same code and differ only by double rounding (gpuF64VsCpuF64
    /// measures it), so what is left is the GPU's float32 rounding.
    double gpuVsCpuF64 = -1.0;
    /// CUDA backend only (else −1): max |GPU float64 − CPU float64|, measured (no tolerance).
    double gpuF64VsCpuF64 = -1.0;
    /// CUDA backend only: the hardware sampler on the same frame. Its bounds do not depend on
    /// interpolation accuracy: sane and fully written; skipping on vs off within kSkipTol (the
    /// texture unit's lerps stay within the 8 voxels' range, so the brick classes still hold).
    bool hwSane = true;
    std::string hwSaneMessage;
    double hwSkipVsNoSkip = -1.0;  ///< max |skip − no skip|, hardware sampler (else −1)
    double hwVsSw = -1.0;  ///< max |hardware − software|, measured (no tolerance; else −1)
    double meanAlpha = 0.0;
    std::uint64_t samples = 0;
};

/// Renders a scene under every property: poisoned output, f32 vs f64, skip on vs off, bit-exact
/// repeatability (CPU: across 1, 2, 3 threads), and a nudged camera — all on `backend`; with the
/// CUDA backend also against the CPU backend's float64 reference.
inline PropertyResult checkScene(const Scene& s, Backend backend = defaultBackend()) {
    PropertyResult res;
    const RenderOptions& o = s.options;
    StressRenderer r2(s.volume, 2, backend);
    RenderStats st;
    const auto base = renderPoisoned(r2, o, s.tf, &st);
    res.samples = st.samplesTaken;
    const auto sane = imageSane(base, o.width, o.height);
    if (!sane) {
        res.sane = false;
        res.saneMessage = sane.message();
        return res;
    }
    res.meanAlpha = meanAlpha(base);
    RenderOptions f64 = o;
    f64.float64 = true;
    const auto ref = renderPoisoned(r2, f64, s.tf);
    res.f32VsF64 = s.tfHasStep ? -1.0 : maxAbsDiff(base, ref);
    RenderOptions noSkip = o;
    noSkip.skip = !o.skip;
    res.skipVsNoSkip = maxAbsDiff(base, renderPoisoned(r2, noSkip, s.tf));
    if (backend == Backend::Cpu) {
        StressRenderer r1(s.volume, 1, backend), r3(s.volume, 3, backend);
        res.bitExact = bitEqual(base, renderPoisoned(r1, o, s.tf)) &&
                       bitEqual(base, renderPoisoned(r3, o, s.tf)) &&
                       bitEqual(base, renderPoisoned(r2, o, s.tf));
    } else {
        res.bitExact = bitEqual(base, renderPoisoned(r2, o, s.tf)) &&
                       bitEqual(base, renderPoisoned(r2, o, s.tf));
        CpuRenderer cpu(s.volume, 2);
        const auto cpuRef = renderPoisoned(cpu, f64, s.tf);
        res.gpuF64VsCpuF64 = maxAbsDiff(ref, cpuRef);
        res.gpuVsCpuF64 = s.tfHasStep ? -1.0 : maxAbsDiff(base, cpuRef);
        r2.setHardwareSampler(true);
        const auto hw = renderPoisoned(r2, o, s.tf);
        const auto hwSane = imageSane(hw, o.width, o.height);
        res.hwSane = bool(hwSane);
        if (!hwSane) res.hwSaneMessage = hwSane.message();
        res.hwVsSw = maxAbsDiff(hw, base);
        res.hwSkipVsNoSkip = maxAbsDiff(hw, renderPoisoned(r2, noSkip, s.tf));
        r2.setHardwareSampler(false);
    }
    if (s.tfHasStep) {
        res.perturbation = -1.0;
    } else {
        RenderOptions nudged = f64;
        nudged.projection = perturbProjection(o.projection, o.width, o.height, 1e-9, 1e-7);
        res.perturbation = maxAbsDiff(ref, renderPoisoned(r2, nudged, s.tf));
    }
    return res;
}

}  // namespace vx::stress
