#pragma once
// Shared helpers of the ray-caster tests: synthetic volumes, simple projections, image metrics.

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>
#include <variant>
#include <vector>

#include "vx/core/math.h"
#include "vx/geometry/camera.h"
#include "vx/kernels/breadth_first.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/kernels/dispatch.h"
#include "vx/kernels/samplers.h"
#include "vx/tf/transfer_function.h"
#include "vx/volume/volume.h"

namespace vx::test {

inline std::filesystem::path sharedDir() { return VOXCAST_SHARED_DIR; }
/// A stand-in preset: from VOXCAST_STANDIN_PRESETS_DIR where shared/ does not travel (the lent
/// GPU's bundle), else from shared/presets.
inline std::filesystem::path presetPath(const std::string& name) {
    if (const char* env = std::getenv("VOXCAST_STANDIN_PRESETS_DIR"); env && *env)
        return std::filesystem::path(env) / (name + ".json");
    return sharedDir() / "presets" / (name + ".json");
}

/// An Int16 volume filled by f(x, y, z), with the given spacing on the diagonal of IndexToPatient.
inline Volume makeInt16Volume(std::array<int, 3> dims, Vec3d spacing,
                              const std::function<int(int, int, int)>& f) {
    Volume v(dims, ScalarType::Int16);
    v.spacing = spacing;
    v.indexToPatient = Mat4d::identity();
    v.indexToPatient.m[0][0] = spacing.x;
    v.indexToPatient.m[1][1] = spacing.y;
    v.indexToPatient.m[2][2] = spacing.z;
    auto& vox = v.voxels<std::int16_t>();
    for (int z = 0; z < dims[2]; ++z)
        for (int y = 0; y < dims[1]; ++y)
            for (int x = 0; x < dims[0]; ++x)
                vox[(std::size_t(z) * dims[1] + y) * dims[0] + x] =
                    std::int16_t(std::clamp(f(x, y, z), -32768, 32767));
    v.invalidateRange();
    return v;
}

/// Deterministic value noise in [-1, 1] per integer voxel.
inline double hashNoise(int x, int y, int z, std::uint32_t seed = 1) {
    std::uint32_t h = std::uint32_t(x) * 73856093u ^ std::uint32_t(y) * 19349663u ^
                      std::uint32_t(z) * 83492791u ^ seed * 2654435761u;
    h ^= h >> 13;
    h *= 0x5bd1e995u;
    h ^= h >> 15;
    return double(h & 0xffffff) / double(0x7fffff) - 1.0;
}

/// A CT-like torso in HU: air, couch, skin/fat, soft tissue with noise, lungs, contrast vessel,
/// spine with cortical shell. Anisotropic spacing and a small in-plane rotation exercise M.
inline Volume makeCtLikeVolume(std::array<int, 3> dims = {56, 60, 48}) {
    Volume v = makeInt16Volume(dims, {0.9, 0.9, 1.6}, [&](int x, int y, int z) {
        const double cx = 0.5 * (dims[0] - 1), cy = 0.5 * (dims[1] - 1);
        const double u = (x - cx) / (0.42 * dims[0]), w = (y - cy) / (0.36 * dims[1]);
        const double r = std::sqrt(u * u + w * w);
        const double noise = 15.0 * hashNoise(x, y, z);
        if (y > int(0.88 * dims[1])) return 250 + int(noise);  // the couch
        if (r > 1.0) return -1000 + int(noise * 0.3);          // air
        if (r > 0.9) return -100 + int(noise);                 // fat
        const double lx = std::abs(u) - 0.45, ly = w + 0.1;
        if (lx * lx / 0.06 + ly * ly / 0.15 < 1.0) return -850 + int(noise * 2);  // lungs
        const double sx = u, sy = w - 0.6;
        const double sr = std::sqrt(sx * sx + sy * sy);
        if (sr < 0.12) return 1200 + int(noise);  // cortical bone
        if (sr < 0.18) return 650 + int(noise);
        const double vx = u + 0.15, vy = w + 0.25;
        if (vx * vx + vy * vy < 0.01 + 0.002 * std::sin(z * 0.3)) return 320 + int(noise);
        return 45 + int(noise) + int(20.0 * std::sin(0.2 * x + 0.13 * z));
    });
    // A 10° rotation about the superior axis plus an offset: oblique, as real series can be.
    const double c = std::cos(10.0 * 3.14159265358979 / 180.0),
                 s = std::sin(10.0 * 3.14159265358979 / 180.0);
    Mat4d rot = Mat4d::identity();
    rot.m[0][0] = c;
    rot.m[0][1] = -s;
    rot.m[1][0] = s;
    rot.m[1][1] = c;
    rot.m[0][3] = -120.0;
    rot.m[1][3] = 40.0;
    rot.m[2][3] = -300.0;
    v.indexToPatient = rot * v.indexToPatient;
    return v;
}

/// Orthographic P looking along +z: pixel centres span x ∈ (0, nx−1), y ∈ (0, ny−1) exactly, near
/// plane z = −1, far plane z = nz. Ray (px, py) runs at x = (px + 0.5)(nx−1)/W.
inline Mat4d axisAlignedProjection(const std::array<int, 3>& dims, int w, int h) {
    Mat4d p = Mat4d::identity();
    p.m[0][0] = double(w) / double(dims[0] - 1);
    p.m[1][1] = double(h) / double(dims[1] - 1);
    p.m[2][2] = 1.0 / double(dims[2] + 1);
    p.m[2][3] = 1.0 / double(dims[2] + 1);
    return p;
}

inline float maxAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
    float m = 0.0f;
    for (std::size_t i = 0; i < a.size(); ++i) m = std::max(m, std::abs(a[i] - b[i]));
    return m;
}

inline double meanAbsDiff(const std::vector<float>& a, const std::vector<float>& b) {
    double s = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i) s += std::abs(double(a[i]) - double(b[i]));
    return a.empty() ? 0.0 : s / double(a.size());
}

inline double meanAlpha(const std::vector<float>& img) {
    double s = 0.0;
    for (std::size_t i = 3; i < img.size(); i += 4) s += img[i];
    return img.empty() ? 0.0 : s / double(img.size() / 4);
}

/// The tests' layered CT transfer function: transparent below −200 HU, faint fat and soft tissue,
/// denser towards bone (α per mm, pre-multiplied colours).
inline TransferFunction layeredCtTf() {
    return TransferFunction({{-1024, 0, 0, 0, 0},
                             {-200, 0, 0, 0, 0},
                             {-100, 0.01, 0.009, 0.006, 0.004},
                             {60, 0.03, 0.03, 0.01, 0.01},
                             {300, 0.06, 0.05, 0.03, 0.03},
                             {1200, 0.5, 0.48, 0.46, 0.42},
                             {3071, 0.9, 0.9, 0.9, 0.9}});
}

/// A transfer function with constant opacity a and grey pre-multiplied colour c·a.
inline TransferFunction constantTf(double a, double grey = 0.5) {
    return TransferFunction(
        {{-4000, a, grey * a, grey * a, grey * a}, {4000, a, grey * a, grey * a, grey * a}});
}

/// The four stand-in presets' names.
inline const std::array<std::string, 4>& presetNames() {
    static const std::array<std::string, 4> n{"internal", "muscle", "bones", "native"};
    return n;
}

/// The stand-in presets that are present (none where shared/ is absent: a user's clone), loaded.
inline std::vector<TransferFunction> presentPresets() {
    std::vector<TransferFunction> tfs;
    for (const std::string& name : presetNames())
        if (std::filesystem::exists(presetPath(name))) tfs.push_back(TransferFunction::load(presetPath(name)));
    return tfs;
}

/// Every pixel of `fp` on the host, one at a time: `pixel(sampler, config, i, rgba)` (the trilinear
/// sampler of v's voxel type, dispatchKernel's configuration of fp, the pixel index and its four
/// floats) returns the pixel's PixelStats, summed. `rgba` starts at −1, so an unwritten pixel shows.
template <class PixelFn>
inline RenderStats renderEachPixel(const Volume& v, const FrameParams& fp, bool float64, std::vector<float>& rgba,
                                   PixelFn&& pixel) {
    rgba.assign(std::size_t(fp.width) * fp.height * 4, -1.0f);
    RenderStats st;
    std::visit(
        [&](const auto& voxels) {
            using T = typename std::decay_t<decltype(voxels)>::value_type;
            const VolumeView<T> view{voxels.data(), v.dims[0], v.dims[1], v.dims[2]};
            dispatchKernel(fp, float64, [&](auto config) {
                using C = decltype(config);
                const TrilinearSampler<T, typename C::Real> s{view};
                for (int i = 0; i < fp.width * fp.height; ++i) {
                    const PixelStats ps = pixel(s, config, i, &rgba[std::size_t(i) * 4]);
                    st.samplesTaken += ps.taken;
                    st.samplesSkipped += ps.skipped;
                }
            });
        },
        v.storage());
    return st;
}

/// The fused walk (renderPixel, march.h) for every pixel of `fp`, as CpuRenderer::render runs it
/// but with `fp` as given (e.g. another FrameParams::sampleBatching than the CPU's).
inline RenderStats renderFused(const Volume& v, const FrameParams& fp, bool float64, std::vector<float>& rgba) {
    return renderEachPixel(v, fp, float64, rgba, [&](const auto& s, auto config, int i, float* out) {
        using C = decltype(config);
        using S = std::decay_t<decltype(s)>;
        return renderPixel<S, typename C::Tf, typename C::Mode, typename C::Shade, typename C::Real>(i, fp, s, out);
    });
}

/// The breadth-first passes of breadth_first.h run back to back per pixel on the host, for every
/// pixel of `fp` (the reference of the CUDA backend's breadth-first kernels). `rgba` starts at −1,
/// so an unwritten pixel shows; returns the samples taken and skipped. With `segments` > 1 each
/// composite ray's integration pass runs in that many pieces (integratePieces), composited front
/// to back, as the CUDA backend's setRaySegments does it on neighbouring lanes. `runs`: the runs
/// scheme (GpuSkipScheme::Runs) instead of the TR's; `runCounts` (optional) gets each pixel's
/// number of runs (−1 where the fallback, renderPixel, rendered it).
inline RenderStats renderBreadthFirst(const Volume& v, const FrameParams& fp, bool float64,
                                      std::vector<float>& rgba, int segments = 1, bool runs = false,
                                      std::vector<int>* runCounts = nullptr) {
    if (runCounts) runCounts->assign(std::size_t(fp.width) * fp.height, -1);
    return renderEachPixel(v, fp, float64, rgba, [&](const auto& s, auto config, int i, float* out) {
        using C = decltype(config);
        using S = std::decay_t<decltype(s)>;
        int* count = runCounts ? &(*runCounts)[std::size_t(i)] : nullptr;
        return renderPixelBreadthFirst<S, typename C::Tf, typename C::Mode, typename C::Shade, typename C::Real>(
            i, fp, s, out, runs, segments, count);
    });
}

}  // namespace vx::test
