// Segments (TR §7, docs/SEGMENTS.md): a label volume with per-segment TFs and visibility, smooth
// boundaries, skipping with hidden segments, on synthetic volumes and the real abdomen CT with its
// 31-label map.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <memory>
#include <sstream>
#include <stdexcept>

#include "render_test_util.h"
#include "support/test_data.h"
#include "vx/io/volume_io.h"
#include "vx/kernels/cpu_renderer.h"
#include "vx/kernels/segments.h"
#include "vx/volume/segment_stats.h"

namespace vx {
namespace {

/// A label volume of the dims of `v` filled by f(x, y, z).
Volume makeLabels(const Volume& v, const std::function<int(int, int, int)>& f, ScalarType type = ScalarType::UInt8) {
    Volume l(v.dims, type);
    l.indexToPatient = v.indexToPatient;
    l.spacing = v.spacing;
    std::visit(
        [&](auto& vox) {
            using T = typename std::decay_t<decltype(vox)>::value_type;
            for (int z = 0; z < v.dims[2]; ++z)
                for (int y = 0; y < v.dims[1]; ++y)
                    for (int x = 0; x < v.dims[0]; ++x)
                        vox[(std::size_t(z) * v.dims[1] + y) * v.dims[0] + x] = T(f(x, y, z));
        },
        const_cast<VoxelStorage&>(l.storage()));
    return l;
}

TransferFunction redTf(double a) { return TransferFunction({{-4000, a, a, 0, 0}, {4000, a, a, 0, 0}}); }

/// Any channel differs by more than 1/255.
bool pixelDiffers(const std::vector<float>& a, const std::vector<float>& b, std::size_t px) {
    for (int c = 0; c < 4; ++c)
        if (std::abs(a[4 * px + std::size_t(c)] - b[4 * px + std::size_t(c)]) > 1.0f / 255.0f) return true;
    return false;
}

TEST(SegmentLabels, DenseIndicesFromUint8AndUint16) {
    const Volume v = test::makeInt16Volume({6, 5, 4}, {1, 1, 1}, [](int, int, int) { return 0; });
    for (ScalarType type : {ScalarType::UInt8, ScalarType::UInt16}) {
        const int big = type == ScalarType::UInt16 ? 1000 : 200;
        const Volume l = makeLabels(v, [&](int x, int, int) { return x < 2 ? 0 : (x < 4 ? big : 7); }, type);
        const SegmentLabels s(l);
        ASSERT_EQ(s.labels(), (std::vector<int>{0, 7, big}));
        EXPECT_EQ(s.indexOf(big), 2);
        EXPECT_EQ(s.indexOf(3), -1);
        EXPECT_EQ(s.indices()[0], 0);
        EXPECT_EQ(s.indices()[2], 2);
        EXPECT_EQ(s.indices()[5], 1);
        // One brick of 4 covering x ∈ [0, 4] plus its apron to x = 5: every segment.
        const auto masks = s.brickMasks(4, {2, 1, 1});
        EXPECT_EQ(masks[0][0], 0b111u);
        EXPECT_EQ(masks[1][0], 0b110u);  // x ∈ [3, 5]: labels big and 7
    }
    EXPECT_THROW(SegmentLabels(Volume({2, 2, 2}, ScalarType::Int16)), std::invalid_argument);
}

struct SyntheticScene {
    Volume volume = test::makeInt16Volume({24, 20, 12}, {0.8, 0.8, 1.5}, [](int x, int y, int z) {
        return int(80 + 30 * std::sin(0.4 * x + 0.3 * y) + 10 * test::hashNoise(x, y, z));
    });
    // A box of label 3 and a ball of label 9 in background 0.
    Volume labels = makeLabels(volume, [](int x, int y, int z) {
        if (x >= 4 && x < 11 && y >= 5 && y < 15 && z >= 2 && z < 10) return 3;
        const double dx = x - 16, dy = y - 10, dz = z - 6;
        return dx * dx + dy * dy + dz * dz < 16 ? 9 : 0;
    });
};

TEST(Segments, WithEveryLabelOnTheFrameTfTheImageIsTheUnlabelledOne) {
    // Σ_s W_s·T(v) = T(v) when every segment takes the frame's TF: only rounding differs.
    SyntheticScene sc;
    const TransferFunction tf = test::constantTf(0.05, 0.7);
    CpuRenderer r(sc.volume, 2);
    RenderOptions o;
    o.width = o.height = 48;
    o.projection = projectionForNamedView({30, 20, 1.2}, sc.volume.dims, sc.volume.indexToPatient, 48, 48);
    for (bool pre : {false, true}) {
        for (bool shade : {false, true}) {
            o.preintegrate = pre;
            o.shade = shade;
            std::vector<float> plain, labelled;
            r.clearLabels();
            r.render(o, tf, plain);
            r.setLabels(sc.labels);
            r.render(o, tf, labelled);
            EXPECT_LE(test::maxAbsDiff(plain, labelled), 2e-5f) << "pre " << pre << " shade " << shade;
        }
    }
}

TEST(Segments, BoundariesAreSmoothNotBlocky) {
    // A constant volume, label 1 for x ≥ 8, shown opaque-ish red, the background hidden: seen along
    // z, α rises over one voxel's width (the trilinear weight of label 1), not in one step.
    const Volume v = test::makeInt16Volume({16, 8, 8}, {1, 1, 1}, [](int, int, int) { return 100; });
    const Volume labels = makeLabels(v, [](int x, int, int) { return x >= 8 ? 1 : 0; });
    CpuRenderer r(v, 2);
    r.setLabels(labels);
    RenderOptions o;
    o.width = 150;  // ~10 pixels per voxel in x
    o.height = 4;
    o.projection = test::axisAlignedProjection(v.dims, o.width, o.height);
    o.hiddenLabels = {0};
    o.segmentTfs = {{1, redTf(0.3)}};
    o.ertThreshold = 1.0f;
    std::vector<float> img;
    r.render(o, test::constantTf(0.0), img);
    const int row = 2;
    const float full = img[4 * std::size_t(row * o.width + o.width - 1) + 3];
    EXPECT_GT(full, 0.9f);
    int partial = 0;
    float prev = 0.0f;
    for (int px = 0; px < o.width; ++px) {
        const double x = (px + 0.5) * (v.dims[0] - 1) / o.width;
        const float a = img[4 * std::size_t(row * o.width + px) + 3];
        if (x <= 7.0) {
            EXPECT_EQ(a, 0.0f) << "x " << x << " lies a voxel or more from label 1";
        }
        if (x >= 8.0) {
            EXPECT_NEAR(a, full, 1e-5f) << "x " << x << " lies inside label 1";
        }
        EXPECT_GE(a, prev - 1e-6f) << "α grows toward the segment";
        prev = a;
        if (a > 0.05f * full && a < 0.95f * full) ++partial;  // strictly between: the ramp
    }
    EXPECT_GE(partial, 6) << "α ramps up over the voxel between x = 7 and x = 8";
}

TEST(Segments, HiddenSegmentsSkipLikeEmptySpaceAndSkippingOnEqualsOff) {
    SyntheticScene sc;
    CpuRenderer r(sc.volume, 2);
    r.setLabels(sc.labels);
    const TransferFunction tf = test::constantTf(0.03, 0.6);
    RenderOptions o;
    o.width = o.height = 48;
    o.projection = projectionForNamedView({-40, 15, 1.3}, sc.volume.dims, sc.volume.indexToPatient, 48, 48);
    o.segmentTfs = {{3, redTf(0.2)}};
    o.brickSizes = {4, 16};  // bricks fine enough for a 24 × 20 × 12 volume
    for (bool pre : {false, true}) {
        for (bool shade : {false, true}) {
            o.preintegrate = pre;
            o.shade = shade;
            std::uint64_t takenAllShown = 0;
            for (const std::vector<int>& hidden : {std::vector<int>{}, std::vector<int>{0}, std::vector<int>{0, 9},
                                                   std::vector<int>{3}}) {
                o.hiddenLabels = hidden;
                std::vector<float> on, off;
                RenderStats sOn, sOff;
                o.skip = false;
                r.render(o, tf, off, &sOff);
                o.skip = true;
                r.render(o, tf, on, &sOn);
                EXPECT_LE(test::maxAbsDiff(on, off), 1.0f / 255.0f)
                    << "pre " << pre << " shade " << shade << " hidden " << hidden.size();
                if (hidden.empty()) {
                    takenAllShown = sOn.samplesTaken;
                } else if (hidden[0] == 0) {
                    // The bricks holding only background (and the ball, once hidden) are skipped.
                    EXPECT_LT(sOn.samplesTaken, takenAllShown * 9 / 10) << "hidden " << hidden.size();
                    EXPECT_GT(sOn.samplesSkipped, 0u);
                }
            }
        }
    }
}

TEST(Segments, Float32AgreesWithFloat64) {
    SyntheticScene sc;
    CpuRenderer r(sc.volume, 2);
    r.setLabels(sc.labels);
    const TransferFunction tf = test::constantTf(0.03, 0.6);
    RenderOptions o;
    o.width = o.height = 40;
    o.projection = projectionForNamedView({70, -25, 1.1}, sc.volume.dims, sc.volume.indexToPatient, 40, 40);
    o.segmentTfs = {{3, redTf(0.2)}, {9, TransferFunction({{0, 0, 0, 0, 0}, {200, 0.5, 0.1, 0.4, 0.2}})}};
    o.hiddenLabels = {0};
    for (bool pre : {false, true}) {
        for (bool shade : {false, true}) {
            o.preintegrate = pre;
            o.shade = shade;
            std::vector<float> f32, f64;
            o.float64 = false;
            r.render(o, tf, f32);
            o.float64 = true;
            r.render(o, tf, f64);
            EXPECT_LE(test::maxAbsDiff(f32, f64), 1e-4f) << "pre " << pre << " shade " << shade;
            EXPECT_GT(test::meanAlpha(f64), 0.01);
        }
    }
}

TEST(Segments, BadSegmentOptionsAreClearErrors) {
    SyntheticScene sc;
    CpuRenderer r(sc.volume, 2);
    RenderOptions o;
    o.width = o.height = 8;
    o.projection = projectionForNamedView({0, 0, 1}, sc.volume.dims, sc.volume.indexToPatient, 8, 8);
    const TransferFunction tf = test::constantTf(0.03);
    std::vector<float> img;
    o.hiddenLabels = {3};
    EXPECT_THROW(r.render(o, tf, img), std::invalid_argument) << "no label volume";
    r.setLabels(sc.labels);
    o.hiddenLabels = {4};
    EXPECT_THROW(r.render(o, tf, img), std::invalid_argument) << "label 4 is not in the map";
    o.hiddenLabels = {};
    o.segmentTfs = {{3, TransferFunction({{0, 0.1, 0.1, 0.1, 0.1}}, 2.0)}};
    EXPECT_THROW(r.render(o, tf, img), std::invalid_argument) << "another unitDistance";
    o.segmentTfs = {{3, redTf(0.1)}, {3, redTf(0.2)}};
    EXPECT_THROW(r.render(o, tf, img), std::invalid_argument) << "two TFs for one label";
    EXPECT_THROW(r.setLabels(Volume({3, 3, 3}, ScalarType::UInt8)), std::invalid_argument);
}

TEST(SegmentStatistics, CountBoxAndCentroid) {
    SyntheticScene sc;
    const std::vector<SegmentStats> stats = segmentStatistics(sc.labels);
    ASSERT_EQ(stats.size(), 2u);
    const SegmentStats& box = stats[0];
    EXPECT_EQ(box.label, 3);
    EXPECT_EQ(box.voxels, 7u * 10u * 8u);
    EXPECT_EQ(box.boxMin, (std::array<int, 3>{4, 5, 2}));
    EXPECT_EQ(box.boxMax, (std::array<int, 3>{10, 14, 9}));
    EXPECT_NEAR(box.centroid.x, 7.0, 1e-12);
    EXPECT_NEAR(box.centroid.y, 9.5, 1e-12);
    EXPECT_NEAR(box.centroid.z, 5.5, 1e-12);
    EXPECT_NEAR(box.centroidPatient.z, 5.5 * 1.5, 1e-9);  // spacing 1.5 mm along z
    EXPECT_EQ(stats[1].label, 9);
    EXPECT_NEAR(stats[1].centroid.x, 16.0, 1e-12);  // a ball about (16, 10, 6)
    EXPECT_NE(labelColour(3).x + labelColour(3).y + labelColour(3).z,
              labelColour(9).x + labelColour(9).y + labelColour(9).z);
    EXPECT_EQ(stats[0].name, "label 3");
}

// ---- the real abdomen CT and its 31-label map ----------------------------------------------------

struct Abdomen {
    Volume ct, labels;
};

const Abdomen* abdomen() {
    static const std::unique_ptr<Abdomen> a = []() -> std::unique_ptr<Abdomen> {
        const auto dicom = test::unpackedDataDir() / "ct_abdomen_organs_dicom_seg" / "dicom";
        const auto nrrd = test::sharedDataDir() / "ct_abdomen_organs_dicom_seg" / "labels.nrrd";
        if (!std::filesystem::is_directory(dicom) || !std::filesystem::exists(nrrd)) return nullptr;
        auto p = std::make_unique<Abdomen>();
        p->ct = loadVolume(dicom);
        p->labels = loadLabelMap(nrrd, p->ct);
        return p;
    }();
    return a.get();
}

#define VX_REQUIRE_ABDOMEN()                                                                             \
    VX_REQUIRE_SHARED_DATA();                                                                            \
    if (abdomen() == nullptr)                                                                            \
        GTEST_SKIP() << "the abdomen CT is not unpacked under " << test::unpackedDataDir()               \
                     << " (ctest runs the unpack_test_data fixture first)"

constexpr int kLiver = 5, kSpleen = 1, kStomach = 6;

TEST(SegmentsAbdomen, ToggleChangesItsProjectionAndNothingMoreThanAVoxelOutside) {
    VX_REQUIRE_ABDOMEN();
    const Abdomen& a = *abdomen();
    CpuRenderer r(a.ct, 0);
    r.setLabels(a.labels);
    RenderOptions o;
    o.width = o.height = 192;
    o.projection = test::axisAlignedProjection(a.ct.dims, o.width, o.height);  // along z
    // Soft tissue faint for every segment, the liver its own visible TF: showing and hiding it
    // differs wherever a ray meets it.
    const TransferFunction tf({{-200, 0, 0, 0, 0}, {0, 0.002, 0.001, 0.001, 0.001}, {300, 0.004, 0.004, 0.003, 0.002}});
    o.segmentTfs = {{kLiver, TransferFunction({{-1000, 0.05, 0.05, 0.02, 0.0}, {2000, 0.05, 0.05, 0.02, 0.0}})}};
    std::vector<float> shown, hidden;
    r.render(o, tf, shown);
    o.hiddenLabels = {kLiver};
    r.render(o, tf, hidden);

    // The label map's projection along z: per column (x, y) whether any slice holds the liver.
    const auto& lab = a.labels.voxels<std::uint8_t>();
    const int nx = a.ct.dims[0], ny = a.ct.dims[1], nz = a.ct.dims[2];
    std::vector<std::uint8_t> column(std::size_t(nx) * ny, 0);
    for (int z = 0; z < nz; ++z)
        for (int y = 0; y < ny; ++y)
            for (int x = 0; x < nx; ++x)
                if (lab[(std::size_t(z) * ny + y) * nx + x] == kLiver) column[std::size_t(y) * nx + x] = 1;
    auto anyWithin = [&](double x, double y, double reach) {
        for (int j = std::max(0, int(std::floor(y - reach))); j <= std::min(ny - 1, int(std::ceil(y + reach))); ++j)
            for (int i = std::max(0, int(std::floor(x - reach))); i <= std::min(nx - 1, int(std::ceil(x + reach))); ++i)
                if (std::abs(i - x) <= reach && std::abs(j - y) <= reach && column[std::size_t(j) * nx + i]) return true;
        return false;
    };
    int covered = 0, coveredChanged = 0, changedOutside = 0;
    for (int py = 0; py < o.height; ++py) {
        for (int px = 0; px < o.width; ++px) {
            // The axis-aligned projection's ray (px, py) runs at these continuous x, y.
            const double x = (px + 0.5) * (nx - 1) / o.width, y = (py + 0.5) * (ny - 1) / o.height;
            const bool changed = pixelDiffers(shown, hidden, std::size_t(py * o.width + px));
            // Covered: the four columns around the ray (its cell's corners) all hold the liver.
            const int x0 = int(x), y0 = int(y), x1 = std::min(x0 + 1, nx - 1), y1 = std::min(y0 + 1, ny - 1);
            if (column[std::size_t(y0) * nx + x0] && column[std::size_t(y0) * nx + x1] &&
                column[std::size_t(y1) * nx + x0] && column[std::size_t(y1) * nx + x1]) {
                ++covered;
                coveredChanged += changed;
            }
            // A segment's weight vanishes a voxel away from its voxels.
            if (changed && !anyWithin(x, y, 1.0)) ++changedOutside;
        }
    }
    ASSERT_GT(covered, 1000) << "the liver covers a good part of the image";
    EXPECT_GE(coveredChanged, int(0.98 * covered)) << coveredChanged << " of " << covered;
    EXPECT_EQ(changedOutside, 0);
}

TEST(SegmentsAbdomen, ShowingOneOrganSkipsTheRestAndMatchesSkippingOff) {
    VX_REQUIRE_ABDOMEN();
    const Abdomen& a = *abdomen();
    CpuRenderer r(a.ct, 0);
    r.setLabels(a.labels);
    const TransferFunction tf = TransferFunction::load(test::presetPath("internal"));
    RenderOptions o;
    o.width = o.height = 128;
    o.projection = projectionForNamedView({25, 20, 1.0}, a.ct.dims, a.ct.indexToPatient, 128, 128);
    o.preintegrate = true;
    o.shade = true;
    o.segmentTfs = {{kSpleen, TransferFunction({{-100, 0, 0, 0, 0}, {100, 0.3, 0.1, 0.3, 0.1}})},
                    {kStomach, TransferFunction({{-1000, 0.02, 0.02, 0.02, 0.01}, {500, 0.02, 0.02, 0.02, 0.01}})}};
    RenderStats all;
    std::vector<float> img;
    o.skip = true;
    r.render(o, tf, img, &all);
    // Only the liver: every other label, the background included, hidden.
    const SegmentLabels segments(a.labels);
    for (int label : segments.labels())
        if (label != kLiver) o.hiddenLabels.push_back(label);
    std::vector<float> on, off;
    RenderStats sOn, sOff;
    r.render(o, tf, on, &sOn);
    o.skip = false;
    r.render(o, tf, off, &sOff);
    EXPECT_LE(test::maxAbsDiff(on, off), 1.0f / 255.0f);
    EXPECT_GT(test::meanAlpha(on), 0.01) << "the liver shows";
    EXPECT_LT(sOn.samplesTaken, all.samplesTaken / 2) << "hiding organs makes frames cheaper";
}

TEST(SegmentsAbdomen, StatisticsMatchTheLabelTable) {
    VX_REQUIRE_ABDOMEN();
    const Abdomen& a = *abdomen();
    std::vector<SegmentStats> stats = segmentStatistics(a.labels);
    const auto csv = test::sharedDataDir() / "ct_abdomen_organs_dicom_seg" / "labels.csv";
    readLabelNames(csv, stats);
    EXPECT_EQ(stats.size(), 31u);
    // labels.csv: label,name,voxels,mean_HU.
    std::ifstream in(csv);
    std::string line;
    std::getline(in, line);
    int rows = 0;
    while (std::getline(in, line)) {
        std::stringstream row(line);
        std::string label, name, voxels;
        std::getline(row, label, ',');
        std::getline(row, name, ',');
        std::getline(row, voxels, ',');
        const auto it = std::find_if(stats.begin(), stats.end(), [&](const SegmentStats& s) { return s.label == std::stoi(label); });
        ASSERT_NE(it, stats.end()) << label;
        EXPECT_EQ(it->name, name);
        EXPECT_EQ(it->voxels, std::stoull(voxels)) << name;
        for (int k = 0; k < 3; ++k) {
            EXPECT_LE(it->boxMin[std::size_t(k)], it->centroid[k]);
            EXPECT_GE(it->boxMax[std::size_t(k)], it->centroid[k]);
        }
        ++rows;
    }
    EXPECT_EQ(rows, 31);
    EXPECT_THROW(readLabelNames("/nonexistent.csv", stats), std::invalid_argument);
}

}  // namespace
}  // namespace vx
