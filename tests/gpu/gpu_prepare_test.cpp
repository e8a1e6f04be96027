// Frame preparation on the GPU (issue 5): the min/max pyramid built on the device at upload, and
// the TF tables and brick classification built by kernels after a TF edit, held to the CPU
// backend's host build (SkipPyramid, buildLut1D / buildLut2D and SkipPyramid::classify, all
// through CpuRenderer::prepareFrame, so the level order and the cache rules are the renderer's).
// Every case skips, with a message, where no GPU is present (CI, this development machine).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <tuple>
#include <variant>
#include <vector>

#include <gtest/gtest.h>

#include "device_buffer.h"
#include "gpu_pyramid.h"
#include "gpu_tables.h"
#include "gpu_tables_math.h"
#include "render_test_util.h"
#include "vx/io/presets.h"
#include "vx/io/volume_io.h"
#include "vx/kernels/cuda_renderer.h"
#include "vx/kernels/gpu_devices.h"

namespace vx {
namespace {

// The pre-integrated table: the device repeats buildLut2D's double arithmetic; only its log1p
// differs from glibc's (≤ 1 ulp in double), so entries differ at most where that moves a float
// rounding (one float ulp, ≈ 6e-8 relative). Bound: 1e-5 relative, with a floor of 1e-7 of the
// channel's largest entry for entries near zero, where a prefix difference cancels digits (on both
// sides alike).
constexpr double kTable2DRelTolerance = 1e-5;
constexpr double kTable2DFloor = 1e-7;
// Same kernels on the same inputs: a TF edit must leave the renderer exactly where a fresh one is.
// Against the CPU backend (a check of the integration, not of parity, which cuda_renderer_test
// holds to 1e-4 and equal sample counts on its scenes): float rounding may move an early ray
// termination by one sample on these steeper TFs (≤ 1 − ERT = 0.01 in that pixel), so the mean
// is held to 1e-4, the worst pixel to 0.02 and the sample counts to 1e-4 relative.
constexpr double kCpuMeanTolerance = 1e-4;
constexpr float kCpuMaxTolerance = 0.02f;
constexpr double kCpuSampleTolerance = 1e-4;

#define VX_REQUIRE_GPU()                                                                              \
    do {                                                                                              \
        const GpuInventory inv_ = listGpuDevices();                                                   \
        if (inv_.devices.empty()) GTEST_SKIP() << "No GPU to test the GPU frame preparation on: " << inv_.note; \
    } while (0)

template <class T>
std::vector<T> download(const T* device, std::size_t n) {
    std::vector<T> h(n);
    if (n > 0) VX_CUDA_CHECK(cudaMemcpy(h.data(), device, n * sizeof(T), cudaMemcpyDeviceToHost));
    return h;
}

/// The linear device copy of the voxels, as CudaRenderer uploads it.
DeviceBuffer uploadVoxels(const Volume& v) {
    DeviceBuffer b;
    std::visit([&](const auto& vec) { b.upload(vec.data(), vec.size()); }, v.storage());
    return b;
}

/// Fills a volume of T with hash noise over a range typical of `type`, and a few plateaus.
template <class T>
void fillTyped(Volume& v, ScalarType type) {
    auto& vec = v.voxels<T>();
    const auto& d = v.dims;
    std::size_t i = 0;
    for (int z = 0; z < d[2]; ++z)
        for (int y = 0; y < d[1]; ++y)
            for (int x = 0; x < d[0]; ++x, ++i) {
                const double n = test::hashNoise(x, y, z, 7);  // [-1, 1]
                const bool plateau = (x / 7 + y / 5 + z / 3) % 4 == 0;
                double value = 0.0;
                switch (type) {
                    case ScalarType::UInt8: value = plateau ? 17 : std::floor(127.5 + 127.0 * n); break;
                    case ScalarType::Int16: value = plateau ? -1000 : std::floor(1000 + 2000 * n); break;
                    case ScalarType::UInt16: value = plateau ? 0 : std::floor(30000 + 29000 * n); break;
                    case ScalarType::Float32: value = plateau ? -0.25 : 1500.0 * n + 0.125; break;
                }
                vec[i] = static_cast<T>(value);
            }
}

Volume typedVolume(ScalarType type, std::array<int, 3> dims) {
    Volume v(dims, type);
    switch (type) {
        case ScalarType::UInt8: fillTyped<std::uint8_t>(v, type); break;
        case ScalarType::Int16: fillTyped<std::int16_t>(v, type); break;
        case ScalarType::UInt16: fillTyped<std::uint16_t>(v, type); break;
        case ScalarType::Float32: fillTyped<float>(v, type); break;
    }
    v.invalidateRange();
    return v;
}

/// Real CT: VOXCAST_GPU_TEST_VOLUME names a volume file (the device run carries the torso as
/// NRRD); else the unpacked torso of the build tree; else none.
std::unique_ptr<Volume> realCtVolume() {
    if (const char* env = std::getenv("VOXCAST_GPU_TEST_VOLUME"); env && *env)
        return std::make_unique<Volume>(loadVolume(env));
    const auto dir = std::filesystem::path(VX_TEST_DATA_DIR) / "ct_torso_pancreas_dicom" / "dicom";
    if (std::filesystem::is_directory(dir)) return std::make_unique<Volume>(loadVolume(dir));
    return nullptr;
}

/// Options that exercise only the preparation (a tiny image).
RenderOptions baseOptions(const Volume& v) {
    RenderOptions o;
    o.width = o.height = 16;
    o.projection = test::axisAlignedProjection(v.dims, o.width, o.height);
    o.skip = true;
    return o;
}

/// The transfer functions every classification case runs: the TR stand-ins and the product
/// presets where found, and synthetic ones for the corners (steps, spikes, constants, one point).
std::vector<TransferFunction> transferFunctions() {
    std::vector<TransferFunction> tfs;
    for (const std::string& name : test::presetNames()) {
        const std::filesystem::path path = test::presetPath(name);
        if (std::filesystem::exists(path)) tfs.push_back(TransferFunction::load(path));
        else std::printf("[ gpu      ] stand-in preset %s not found (%s)\n", name.c_str(), path.string().c_str());
    }
    for (const std::string& name : listPresets()) tfs.push_back(TransferFunction::load(findPreset(name)));
    tfs.push_back(TransferFunction({{-1024, 0, 0, 0, 0},
                                    {-200, 0, 0, 0, 0},
                                    {-100, 0.01, 0.009, 0.006, 0.004},
                                    {60, 0.03, 0.03, 0.01, 0.01},
                                    {300, 0.06, 0.05, 0.03, 0.03},
                                    {1200, 0.5, 0.48, 0.46, 0.42},
                                    {3071, 0.9, 0.9, 0.9, 0.9}},
                                   1.0, "composite"));
    tfs.push_back(TransferFunction({{-1100, 0.05, 0.05, 0.03, 0.02}, {1500, 1, 1, 0.9, 0.8}}, 1.0, "ramp"));
    tfs.push_back(TransferFunction({{-500, 0, 0, 0, 0}, {200, 0, 0, 0, 0}, {200, 0.8, 0.5, 0.4, 0.3}, {900, 0.8, 0.5, 0.4, 0.3},
                                    {900, 0.0015, 0.001, 0.001, 0.001}},
                                   2.5, "steps"));
    tfs.push_back(TransferFunction({{99.5, 0, 0, 0, 0}, {100, 0.9, 0.9, 0.2, 0.1}, {101, 0.9, 0.9, 0.2, 0.1}, {101.5, 0, 0, 0, 0}},
                                   1.0, "spike"));
    tfs.push_back(test::constantTf(0.001));  // below θ everywhere: every brick transparent
    tfs.push_back(test::constantTf(1.0));    // opaque everywhere
    tfs.push_back(TransferFunction());       // one point, transparent
    tfs.push_back(TransferFunction({{40, 0.3, 0.2, 0.1, 0.05}}, 1.0, "one point"));
    tfs.push_back(TransferFunction({{-5000, 0, 0, 0, 0}, {-4000, 0.01, 0.01, 0.01, 0.01}, {5000, 0.2, 0.1, 0.1, 0.1}}, 1.0,
                                   "wider than the volume"));
    return tfs;
}

/// Level l of `h` (coarse to fine, as prepareFrame) against the device level it corresponds to.
void expectLevelsEqual(const FrameParams& h, const GpuPyramid& p, const std::string& what) {
    ASSERT_EQ(p.levelCount(), h.numSkipLevels) << what;
    for (int l = 0; l < h.numSkipLevels; ++l) {
        const SkipLevelView& hv = h.skipLevels[l];
        const SkipLevelView dv = p.view(h.numSkipLevels - 1 - l);
        ASSERT_EQ(dv.brickSize, hv.brickSize) << what;
        ASSERT_EQ(dv.nbx, hv.nbx) << what;
        ASSERT_EQ(dv.nby, hv.nby) << what;
        ASSERT_EQ(dv.nbz, hv.nbz) << what;
        const std::size_t n = std::size_t(hv.nbx) * std::size_t(hv.nby) * std::size_t(hv.nbz);
        const std::vector<float> d = download(dv.minMax, 2 * n);
        std::size_t bad = 0, first = 0;
        for (std::size_t i = 0; i < 2 * n; ++i) {
            if (!(d[i] == hv.minMax[i])) {
                if (bad++ == 0) first = i;
            }
        }
        EXPECT_EQ(bad, 0u) << what << ": level B = " << hv.brickSize << ", " << bad << " of " << 2 * n
                           << " values differ, the first at brick " << first / 2 << " (device "
                           << (bad ? d[first] : 0.0f) << ", host " << (bad ? hv.minMax[first] : 0.0f) << ")";
    }
}

/// The device pyramid against the host's for each set of brick sizes, and the value range that
/// CudaRenderer takes from the device pyramid's coarsest level against Volume::valueRange().
void expectPyramidsEqual(const Volume& v, const std::vector<std::vector<int>>& sizeSets, const std::string& what) {
    CpuRenderer cpu(v, 0);
    const DeviceBuffer vox = uploadVoxels(v);
    GpuPyramid p;
    for (const std::vector<int>& sizes : sizeSets) {
        RenderOptions o = baseOptions(v);
        o.brickSizes = sizes;
        const FrameParams h = cpu.prepareFrame(o, test::constantTf(0.1));
        p.build(vox.get<void>(), v.type(), v.dims, sizes);
        std::string label = what + " bricks";
        for (int b : sizes) {
            label += ' ';
            label += std::to_string(b);
        }
        expectLevelsEqual(h, p, label);
        const GpuPyramid::Level& top = p.level(p.levelCount() - 1);
        const std::vector<float> mm = download(top.minMax.get<float>(), 2 * top.count());
        double lo = mm[0], hi = mm[1];
        for (std::size_t i = 1; i < top.count(); ++i) {
            lo = std::min(lo, double(mm[2 * i]));
            hi = std::max(hi, double(mm[2 * i + 1]));
        }
        EXPECT_EQ(lo, v.valueRange()[0]) << label;
        EXPECT_EQ(hi, v.valueRange()[1]) << label;
    }
}

const std::vector<std::vector<int>> kBrickSets = {{8, 64}, {4, 12}, {2, 8, 32, 128}, {16}, {3, 9, 27, 1024}, {5, 10}};

TEST(GpuPrepare, PyramidEqualsTheHostPyramidOnSyntheticCt) {
    VX_REQUIRE_GPU();
    for (const std::array<int, 3> dims :
         {std::array<int, 3>{96, 100, 80}, std::array<int, 3>{56, 60, 48}, std::array<int, 3>{33, 17, 2},
          std::array<int, 3>{65, 64, 129}}) {
        const Volume v = test::makeCtLikeVolume(dims);
        expectPyramidsEqual(v, kBrickSets,
                            "CT-like " + std::to_string(dims[0]) + "x" + std::to_string(dims[1]) + "x" + std::to_string(dims[2]));
    }
}

TEST(GpuPrepare, PyramidEqualsTheHostPyramidForEveryScalarType) {
    VX_REQUIRE_GPU();
    for (ScalarType t : {ScalarType::UInt8, ScalarType::Int16, ScalarType::UInt16, ScalarType::Float32}) {
        const Volume v = typedVolume(t, {45, 38, 29});
        expectPyramidsEqual(v, {{8, 64}, {5, 10}, {3, 7}}, std::string(toString(t)));
    }
}

TEST(GpuPrepare, PyramidEqualsTheHostPyramidOnRealCt) {
    VX_REQUIRE_GPU();
    const std::unique_ptr<Volume> v = realCtVolume();
    if (!v) GTEST_SKIP() << "no real CT: set VOXCAST_GPU_TEST_VOLUME or unpack the shared data";
    expectPyramidsEqual(*v, {{8, 64}, {4, 12}, {16, 32, 64, 256}}, "real CT");
}

struct Counts {
    double worst2D = 0.0;
    std::size_t cases = 0, bricks = 0, minOpacityInexact = 0;
};

/// After the same (TF, options) request to both: the device's 1D table equals the host's, the 2D
/// table is within kTable2DRelTolerance, occupancy is identical and minOpacity equal (and in no
/// brick less conservative than the host's).
void expectPreparedAlike(const Volume& v, CpuRenderer& cpu, GpuPyramid& p, GpuTables& t, const TransferFunction& tf,
                         const RenderOptions& o, const std::string& what, Counts& counts) {
    const FrameParams h = cpu.prepareFrame(o, tf);
    if (o.skip && p.brickSizes() != o.brickSizes) {
        const DeviceBuffer vox = uploadVoxels(v);
        p.build(vox.get<void>(), v.type(), v.dims, o.brickSizes);
    }
    t.update(tf, o, v.valueRange(), o.skip ? &p : nullptr);
    ++counts.cases;

    const TfLut1DView d1 = t.lut1D();
    ASSERT_EQ(d1.n, h.tf1d.n) << what;
    EXPECT_EQ(d1.lo, h.tf1d.lo) << what;
    EXPECT_EQ(d1.scale, h.tf1d.scale) << what;
    EXPECT_EQ(d1.unitDistance, h.tf1d.unitDistance) << what;
    const std::vector<Vec4f> e1 = download(d1.rgba, std::size_t(d1.n));
    std::size_t bad1 = 0;
    for (int i = 0; i < d1.n; ++i) {
        const Vec4f& a = e1[std::size_t(i)];
        const Vec4f& b = h.tf1d.rgba[i];
        bad1 += !(a.x == b.x && a.y == b.y && a.z == b.z && a.w == b.w);
    }
    EXPECT_EQ(bad1, 0u) << what << ": 1D table entries differ";

    if (h.preintegrate) {
        const TfLut2DView d2 = t.lut2D();
        ASSERT_EQ(d2.n, h.tf2d.n) << what;
        EXPECT_EQ(d2.lo, h.tf2d.lo) << what;
        EXPECT_EQ(d2.scale, h.tf2d.scale) << what;
        EXPECT_EQ(d2.unitDistance, h.tf2d.unitDistance) << what;
        const std::size_t n2 = std::size_t(d2.n) * std::size_t(d2.n);
        const std::vector<Vec4f> e2 = download(d2.rgba, n2);
        double top[4] = {0, 0, 0, 0};
        for (std::size_t i = 0; i < n2; ++i) {
            const Vec4f& b = h.tf2d.rgba[i];
            top[0] = std::max(top[0], std::abs(double(b.x)));
            top[1] = std::max(top[1], std::abs(double(b.y)));
            top[2] = std::max(top[2], std::abs(double(b.z)));
            top[3] = std::max(top[3], std::abs(double(b.w)));
        }
        double worst = 0.0;
        std::size_t worstAt = 0;
        for (std::size_t i = 0; i < n2; ++i) {
            const float dv[4] = {e2[i].x, e2[i].y, e2[i].z, e2[i].w};
            const float hv[4] = {h.tf2d.rgba[i].x, h.tf2d.rgba[i].y, h.tf2d.rgba[i].z, h.tf2d.rgba[i].w};
            for (int c = 0; c < 4; ++c) {
                const double err = std::abs(double(dv[c]) - double(hv[c])) /
                                   std::max(std::abs(double(hv[c])), kTable2DFloor * top[c] + 1e-300);
                if (!(err <= worst)) {  // NaN counts as worst
                    worst = std::isnan(err) ? INFINITY : err;
                    worstAt = i;
                }
            }
        }
        counts.worst2D = std::max(counts.worst2D, worst);
        EXPECT_LE(worst, kTable2DRelTolerance) << what << ": 2D entry (" << worstAt / std::size_t(d2.n) << ", "
                                               << worstAt % std::size_t(d2.n) << ")";
    }

    if (o.skip) {
        expectLevelsEqual(h, p, what);
        for (int l = 0; l < h.numSkipLevels; ++l) {
            const SkipLevelView& hv = h.skipLevels[l];
            const SkipLevelView dv = t.levelView(p, h.numSkipLevels - 1 - l);
            const std::size_t n = std::size_t(hv.nbx) * std::size_t(hv.nby) * std::size_t(hv.nbz);
            const std::vector<std::uint8_t> occ = download(dv.occupancy, n);
            const std::vector<float> mo = download(dv.minOpacity, n);
            std::size_t badOcc = 0, lessConservative = 0, inexact = 0, first = n;
            for (std::size_t i = 0; i < n; ++i) {
                if (occ[i] != hv.occupancy[i]) {
                    if (badOcc++ == 0) first = i;
                    continue;
                }
                const float dm = mo[i], hm = hv.minOpacity[i];
                // Visible: a lower bound (larger is less conservative); transparent: an upper bound.
                const bool worse = occ[i] == kBrickVisible ? dm > hm : dm < hm;
                lessConservative += worse;
                inexact += !(dm == hm);
            }
            counts.bricks += n;
            counts.minOpacityInexact += inexact;
            EXPECT_EQ(badOcc, 0u) << what << ": level B = " << hv.brickSize << ", occupancy of " << badOcc << " of " << n
                                  << " bricks differs, the first " << first;
            EXPECT_EQ(lessConservative, 0u) << what << ": level B = " << hv.brickSize;
            EXPECT_EQ(inexact, 0u) << what << ": level B = " << hv.brickSize << ", minOpacity not bit-equal";
        }
    }
}

/// The option cases, run in this order for every TF on one CPU renderer and one set of device
/// objects, so that the caches go through what a session does (a TF edit, the 2D table wanted
/// later than the 1D one, a table size or theta or brick-size change, skipping off and on).
std::vector<std::pair<std::string, RenderOptions>> optionCases(const Volume& v) {
    std::vector<std::pair<std::string, RenderOptions>> cases;
    RenderOptions o = baseOptions(v);
    cases.emplace_back("defaults", o);
    o.preintegrate = true;
    cases.emplace_back("pre-integrated", o);
    o.lut2DSize = 64;
    o.theta = 0.05f;
    cases.emplace_back("pre-integrated 64, theta 0.05", o);
    RenderOptions q = baseOptions(v);
    q.lut1DSize = 300;
    q.theta = 0.0f;
    cases.emplace_back("1D 300, theta 0", q);
    q.skip = false;
    q.preintegrate = true;
    q.lut2DSize = 100;
    cases.emplace_back("no skipping, pre-integrated 100", q);
    q.skip = true;
    q.brickSizes = {4, 12};
    q.lut1DSize = 1000;
    q.mode = IntegrationMode::MaximumIntensity;  // pre-integrate still widens (as the CPU backend)
    cases.emplace_back("bricks 4 12, 1D 1000, MIP with pre-integrate set", q);
    RenderOptions r = baseOptions(v);
    r.preintegrate = true;
    r.theta = 0.3f;
    cases.emplace_back("pre-integrated, theta 0.3", r);
    return cases;
}

void expectTablesAndClassesAlike(const Volume& v, const std::string& volumeName) {
    CpuRenderer cpu(v, 0);
    GpuPyramid p;
    GpuTables t;
    const DeviceBuffer vox = uploadVoxels(v);
    p.build(vox.get<void>(), v.type(), v.dims, RenderOptions{}.brickSizes);
    Counts counts;
    const std::vector<TransferFunction> tfs = transferFunctions();
    const auto cases = optionCases(v);
    for (const TransferFunction& tf : tfs) {
        for (const auto& [name, o] : cases) {
            expectPreparedAlike(v, cpu, p, t, tf, o, volumeName + ", TF " + tf.name() + ", " + name, counts);
            if (::testing::Test::HasFatalFailure()) return;
        }
    }
    std::printf("[ gpu      ] %s: %zu TFs x %zu option cases, %zu brick classifications compared; worst 2D table "
                "relative error %.3g (bound %.0e); minOpacity inexact in %zu bricks\n",
                volumeName.c_str(), tfs.size(), cases.size(), counts.bricks, counts.worst2D, kTable2DRelTolerance,
                counts.minOpacityInexact);
}

TEST(GpuPrepare, TablesAndClassificationMatchTheHostOnSyntheticCt) {
    VX_REQUIRE_GPU();
    expectTablesAndClassesAlike(test::makeCtLikeVolume({96, 100, 80}), "CT-like 96x100x80");
    expectTablesAndClassesAlike(typedVolume(ScalarType::Float32, {45, 38, 29}), "float32 45x38x29");
}

TEST(GpuPrepare, TablesAndClassificationMatchTheHostOnRealCt) {
    VX_REQUIRE_GPU();
    const std::unique_ptr<Volume> v = realCtVolume();
    if (!v) GTEST_SKIP() << "no real CT: set VOXCAST_GPU_TEST_VOLUME or unpack the shared data";
    expectTablesAndClassesAlike(*v, "real CT");
}

TEST(GpuPrepare, ATfEditReclassifiesWithoutRebuildingThePyramid) {
    VX_REQUIRE_GPU();
    const Volume v = test::makeCtLikeVolume({56, 60, 48});
    GpuPyramid p;
    GpuTables t;
    const DeviceBuffer vox = uploadVoxels(v);
    p.build(vox.get<void>(), v.type(), v.dims, RenderOptions{}.brickSizes);
    const std::uint64_t generation = p.generation();
    const std::vector<float> before = download(p.level(0).minMax.get<float>(), 2 * p.level(0).count());
    RenderOptions o = baseOptions(v);
    o.preintegrate = true;
    EXPECT_TRUE(t.update(test::constantTf(0.2), o, v.valueRange(), &p));
    EXPECT_FALSE(t.update(test::constantTf(0.2), o, v.valueRange(), &p));  // nothing stale
    EXPECT_TRUE(t.update(test::constantTf(0.3), o, v.valueRange(), &p));
    EXPECT_EQ(p.generation(), generation);
    EXPECT_EQ(download(p.level(0).minMax.get<float>(), 2 * p.level(0).count()), before);
}

RenderOptions frameOptions(const Volume& v) {
    RenderOptions o;
    o.width = 160;
    o.height = 144;
    o.projection = projectionForNamedView({40, 15, 1.3}, v.dims, v.indexToPatient, o.width, o.height);
    o.preintegrate = true;
    o.shade = true;
    o.skip = true;
    o.clipPlanes = {{0.2, -1, 0.1, 70}};
    return o;
}

/// Scales the most opaque keypoint's α and colour by `f` (an edit that changes the tables).
TransferFunction edited(const TransferFunction& tf, double f) {
    std::vector<TfPoint> pts = tf.points();
    auto it = std::max_element(pts.begin(), pts.end(), [](const TfPoint& a, const TfPoint& b) { return a.a < b.a; });
    it->a *= f;
    it->r *= f;
    it->g *= f;
    it->b *= f;
    return TransferFunction(pts, tf.unitDistance(), tf.name() + " edited");
}

TEST(GpuPrepare, ATfEditThenARenderEqualsAFreshRenderersRender) {
    VX_REQUIRE_GPU();
    const Volume v = test::makeCtLikeVolume({96, 100, 80});
    const TransferFunction first = test::layeredCtTf();
    const TransferFunction bones({{-1024, 0, 0, 0, 0},
                                  {150, 0, 0, 0, 0},
                                  {250, 0.03, 0.0255, 0.021, 0.0165},
                                  {400, 0.15, 0.138, 0.1275, 0.108},
                                  {700, 0.5, 0.48, 0.465, 0.425},
                                  {1000, 0.9, 0.9, 0.882, 0.846},
                                  {3071, 0.95, 0.95, 0.95, 0.95}});
    CudaRenderer gpu(v);
    CpuRenderer cpu(v, 0);
    gpu.setPoisonOutput(true);
    const RenderOptions base = frameOptions(v);
    std::vector<float> img;
    gpu.render(base, first, img);  // the state a session is in before the edit
    // The edits, in order: the TF, then the TF again, table sizes, theta, brick sizes, skipping
    // off and on, pre-integration off.
    std::vector<std::pair<RenderOptions, TransferFunction>> steps;
    steps.emplace_back(base, bones);
    steps.emplace_back(base, edited(bones, 0.8));
    RenderOptions o = base;
    o.lut2DSize = 256;
    o.lut1DSize = 2048;
    steps.emplace_back(o, edited(bones, 0.8));
    o.theta = 0.02f;
    steps.emplace_back(o, first);
    o.brickSizes = {4, 16, 64};
    steps.emplace_back(o, first);
    o.skip = false;
    steps.emplace_back(o, bones);
    o.skip = true;
    steps.emplace_back(o, bones);
    o.preintegrate = false;
    steps.emplace_back(o, edited(first, 0.5));
    for (std::size_t k = 0; k < steps.size(); ++k) {
        const auto& [opt, tf] = steps[k];
        for (GpuSampler sampler : {GpuSampler::Software, GpuSampler::Hardware}) {
            GpuFrameTimes t;
            RenderStats es, fs;
            std::vector<float> e, f;
            gpu.render(opt, tf, e, sampler, &t, &es);
            CudaRenderer fresh(v);
            fresh.render(opt, tf, f, sampler, nullptr, &fs);
            const char* s = sampler == GpuSampler::Software ? "software" : "hardware";
            ASSERT_EQ(e.size(), f.size());
            EXPECT_EQ(test::maxAbsDiff(e, f), 0.0f) << "step " << k << ", " << s << " sampler";
            EXPECT_EQ(es.samplesTaken, fs.samplesTaken) << "step " << k << ", " << s << " sampler";
            EXPECT_EQ(es.samplesSkipped, fs.samplesSkipped) << "step " << k << ", " << s << " sampler";
            EXPECT_GT(t.prepareMs, 0.0);
            if (sampler == GpuSampler::Software) {
                std::vector<float> c;
                RenderStats cs;
                cpu.render(opt, tf, c, &cs);
                EXPECT_LE(test::meanAbsDiff(e, c), kCpuMeanTolerance) << "step " << k;
                EXPECT_LE(test::maxAbsDiff(e, c), kCpuMaxTolerance) << "step " << k;
                EXPECT_NEAR(double(es.samplesTaken), double(cs.samplesTaken), kCpuSampleTolerance * double(cs.samplesTaken))
                    << "step " << k;
                std::printf("[ gpu      ] edit step %zu: prepare %.3f ms, max |GPU - CPU| = %.3g, samples %llu vs %llu\n",
                            k, t.prepareMs, double(test::maxAbsDiff(e, c)),
                            static_cast<unsigned long long>(es.samplesTaken),
                            static_cast<unsigned long long>(cs.samplesTaken));
            }
        }
    }
}

// ---- The device arithmetic on the host (no GPU needed) --------------------------------------
// gpu_tables_math.h is what the kernels run; here, compiled for the host (the same libm), it must
// give the host functions' values bit for bit. On the device only log1p differs (the 2D table
// bound above); the classification has no transcendental and stays bit-exact there too.

/// integratePiece as the host adds it, from the device's terms.
struct HostPiece {
    const gputables::DevTf& tf;
    gputables::D4 operator()(double x0, double x1) const {
        gputables::D4 sum{0.0, 0.0, 0.0, 0.0};
        for (int t = 0; t < gputables::kPieceTerms; ++t) sum = gputables::add(sum, gputables::pieceTerm(tf, x0, x1, t));
        return sum;
    }
};

bool same(const gputables::D4& a, const Vec4d& b) { return a.x == b.x && a.y == b.y && a.z == b.z && a.w == b.w; }

/// Values that exercise a TF: a grid over its span and beyond, every keypoint and its neighbours.
std::vector<double> probeValues(const TransferFunction& tf) {
    std::vector<double> xs;
    const double lo = tf.xMin() - 300.0, hi = tf.xMax() + 300.0;
    for (int k = 0; k <= 1000; ++k) xs.push_back(lo + (hi - lo) * k / 1000.0);
    for (const TfPoint& p : tf.points()) {
        xs.push_back(p.x);
        xs.push_back(std::nextafter(p.x, -INFINITY));
        xs.push_back(std::nextafter(p.x, INFINITY));
        xs.push_back(p.x - 0.37);
        xs.push_back(p.x + 0.37);
    }
    return xs;
}

TEST(GpuPrepareMirror, TransferFunctionArithmeticEqualsTheHosts) {
    for (const TransferFunction& tf : transferFunctions()) {
        const std::vector<gputables::DevTfPoint> pts = gputables::packPoints(tf);
        const gputables::DevTf d{pts.data(), int(pts.size())};
        const std::vector<double> xs = probeValues(tf);
        std::size_t bad = 0;
        for (double x : xs) {
            const Vec4d t = tf.evaluate(x);
            bad += !same(gputables::evaluate(d, x), t);
            bad += !(gputables::alphaAt(d, x) == t.w);
            bad += !(gputables::extinctionDensity(d, x).w == tf.extinction(x));
            bad += !same(gputables::extinctionIntegral(d, x, HostPiece{d}), tf.extinctionIntegral(x));
        }
        for (std::size_t i = 0; i < xs.size(); i += 7) {
            for (std::size_t j = 0; j < xs.size(); j += 11) {
                bad += !(gputables::tfMaxOpacity(d, xs[i], xs[j]) == tf.maxOpacity(xs[i], xs[j]));
                bad += !(gputables::tfMinOpacity(d, xs[i], xs[j]) == tf.minOpacity(xs[i], xs[j]));
            }
        }
        EXPECT_EQ(bad, 0u) << "TF " << tf.name();
    }
}

TEST(GpuPrepareMirror, PreintegratedTableEqualsBuildLut2D) {
    for (const TransferFunction& tf : transferFunctions()) {
        const std::vector<gputables::DevTfPoint> pts = gputables::packPoints(tf);
        const gputables::DevTf d{pts.data(), int(pts.size())};
        for (const auto& [lo, hi, n] : {std::tuple{-1024.0, 3071.0, 64}, std::tuple{tf.xMin() - 10.0, tf.xMax() + 10.0, 37},
                                        std::tuple{-1000.0, 1988.0, 2}}) {
            const TfLut2D host = buildLut2D(tf, lo, hi, n);
            const std::size_t un = static_cast<std::size_t>(n);
            std::vector<double> xs(un);
            std::vector<gputables::D4> prefix(un), diag(un);
            for (int k = 0; k < n; ++k) {
                xs[std::size_t(k)] = gputables::gridX(lo, hi, n, k);
                prefix[std::size_t(k)] = gputables::extinctionIntegral(d, xs[std::size_t(k)], HostPiece{d});
                diag[std::size_t(k)] = gputables::extinctionDensity(d, xs[std::size_t(k)]);
            }
            std::size_t bad = 0;
            for (int i = 0; i < n; ++i) {
                for (int j = 0; j < n; ++j) {
                    const Vec4f e = gputables::table2DEntry(xs.data(), prefix.data(), diag.data(), i, j);
                    const Vec4f& h = host.rgba[std::size_t(i) * std::size_t(n) + std::size_t(j)];
                    bad += !(e.x == h.x && e.y == h.y && e.z == h.z && e.w == h.w);
                }
            }
            EXPECT_EQ(bad, 0u) << "TF " << tf.name() << ", n " << n;
        }
    }
}

TEST(GpuPrepareMirror, BrickClassificationEqualsTheCpuBackends) {
    const Volume v = test::makeCtLikeVolume({96, 100, 80});
    CpuRenderer cpu(v, 0);
    const auto vr = v.valueRange();
    std::size_t compared = 0;
    for (const TransferFunction& tf : transferFunctions()) {
        const std::vector<gputables::DevTfPoint> pts = gputables::packPoints(tf);
        const gputables::DevTf d{pts.data(), int(pts.size())};
        for (const auto& [name, o] : optionCases(v)) {
            if (!o.skip) continue;
            const FrameParams h = cpu.prepareFrame(o, tf);
            // GpuTables' inputs: the host's 1D table, and the range table's sparse tables over it.
            const TfLut1D lut = buildLut1D(tf, std::min(tf.xMin(), vr[0]), std::max(tf.xMax(), vr[1]), o.lut1DSize);
            ASSERT_EQ(lut.view().lo, h.tf1d.lo);
            ASSERT_EQ(lut.view().scale, h.tf1d.scale);
            constexpr int B = gputables::kRangeBins;
            std::vector<float> stMax(std::size_t(gputables::kRangeLevels) * B), stMin(stMax.size());
            for (int b = 0; b < B; ++b) {
                int e0 = 0, e1 = 0;
                gputables::binEntries(b, int(lut.rgba.size()), e0, e1);
                float mx = lut.rgba[std::size_t(e0)].w, mn = mx;
                for (int e = e0; e <= e1; ++e) {
                    mx = std::max(mx, lut.rgba[std::size_t(e)].w);
                    mn = std::min(mn, lut.rgba[std::size_t(e)].w);
                }
                stMax[std::size_t(b)] = mx;
                stMin[std::size_t(b)] = mn;
            }
            for (int l = 1; l < gputables::kRangeLevels; ++l) {
                const int span = 1 << (l - 1);
                for (int b = 0; b + 2 * span <= B; ++b) {
                    stMax[std::size_t(l * B + b)] = std::max(stMax[std::size_t((l - 1) * B + b)], stMax[std::size_t((l - 1) * B + b + span)]);
                    stMin[std::size_t(l * B + b)] = std::min(stMin[std::size_t((l - 1) * B + b)], stMin[std::size_t((l - 1) * B + b + span)]);
                }
            }
            gputables::RangeMap map;
            map.lo = lut.lo;
            map.scale = double(int(lut.rgba.size()) - 1) / (lut.hi - lut.lo);
            map.entries = int(lut.rgba.size());
            const double widen = o.preintegrate ? (lut.hi - lut.lo) / double(o.lut2DSize - 1) : 0.0;
            std::size_t badOcc = 0, badMin = 0;
            for (int l = 0; l < h.numSkipLevels; ++l) {
                const SkipLevelView& hv = h.skipLevels[l];
                const std::size_t n = std::size_t(hv.nbx) * std::size_t(hv.nby) * std::size_t(hv.nbz);
                for (std::size_t i = 0; i < n; ++i) {
                    const gputables::BrickClassification c = gputables::classifyBrick(
                        d, map, stMax.data(), stMin.data(), widen, o.theta, hv.minMax[2 * i], hv.minMax[2 * i + 1]);
                    badOcc += c.occupancy != hv.occupancy[i];
                    badMin += !(c.minOpacity == hv.minOpacity[i]);
                }
                compared += n;
            }
            EXPECT_EQ(badOcc, 0u) << "TF " << tf.name() << ", " << name;
            EXPECT_EQ(badMin, 0u) << "TF " << tf.name() << ", " << name;
        }
    }
    std::printf("[ mirror   ] %zu brick classifications compared\n", compared);
}

double percentile(std::vector<double> v, double q) {
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, std::size_t(q * double(v.size() - 1) + 0.5))];
}

/// Issue 5's TF-edit cost on a 512³ int16 volume at default options (1D 4096, 2D 512², bricks 8
/// and 64), shaded, pre-integrated: prepareMs of the frame after an edit (target ≤ 0.2 ms; the
/// benchmark reports it on the real torso). Reported here; asserted only against a loose bound.
TEST(GpuPrepare, TfEditCostOn512Cubed) {
    VX_REQUIRE_GPU();
    const int n = 512;
    Volume v({n, n, n}, ScalarType::Int16);
    {
        auto& vox = v.voxels<std::int16_t>();
        std::size_t i = 0;
        for (int z = 0; z < n; ++z)
            for (int y = 0; y < n; ++y)
                for (int x = 0; x < n; ++x, ++i) {
                    const double dx = x - 255.5, dy = y - 255.5, dz = z - 255.5;
                    const double r2 = (dx * dx + dy * dy) / (200.0 * 200.0) + dz * dz / (240.0 * 240.0);
                    const int noise = int((std::uint32_t(x * 73856093u ^ y * 19349663u ^ z * 83492791u) >> 24) % 31) - 15;
                    int hu = r2 > 1.0 ? -1000 : r2 > 0.85 ? -100 : 40;
                    const double bx = dx - 40.0, by = dy + 60.0;
                    if (bx * bx + by * by < 30.0 * 30.0) hu = 1200;
                    vox[i] = std::int16_t(hu + noise);
                }
    }
    v.invalidateRange();
    CudaRenderer gpu(v);
    RenderOptions o;
    o.width = o.height = 512;
    o.projection = projectionForNamedView({30, 10, 1.0}, v.dims, v.indexToPatient, o.width, o.height);
    o.preintegrate = true;
    o.shade = true;
    TransferFunction tf({{-1024, 0, 0, 0, 0},
                         {150, 0, 0, 0, 0},
                         {250, 0.03, 0.0255, 0.021, 0.0165},
                         {700, 0.5, 0.48, 0.465, 0.425},
                         {3071, 0.95, 0.95, 0.95, 0.95}});
    std::vector<float> img;
    GpuFrameTimes t;
    gpu.render(o, tf, img, GpuSampler::Software, &t);  // warm-up: tables and classification built once
    std::vector<double> edit, same;
    for (int k = 0; k < 21; ++k) {
        gpu.render(o, edited(tf, k % 2 == 0 ? 0.97 : 1.0 / 0.97), img, GpuSampler::Software, &t);
        edit.push_back(t.prepareMs);
        tf = edited(tf, k % 2 == 0 ? 0.97 : 1.0 / 0.97);
        gpu.render(o, tf, img, GpuSampler::Software, &t);  // the same TF again: nothing to rebuild
        same.push_back(t.prepareMs);
    }
    std::printf("[ gpu      ] TF edit on 512^3 (1D 4096, 2D 512^2, bricks 8 and 64): prepareMs median %.3f, p95 %.3f, "
                "max %.3f ms (target <= 0.2); without an edit %.3f ms\n",
                percentile(edit, 0.5), percentile(edit, 0.95), percentile(edit, 1.0), percentile(same, 0.5));
    EXPECT_LT(percentile(edit, 0.5), 5.0);  // a sanity bound only: the figure is the benchmark's
}

}  // namespace
}  // namespace vx
