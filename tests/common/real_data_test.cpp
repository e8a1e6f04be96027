// The loaders on the real CT data sets of shared/data, checked against the facts in their READMEs.
#include <algorithm>
#include <fstream>
#include <map>
#include <sstream>

#include <gtest/gtest.h>

#include "support/test_data.h"
#include "vx/io/dicom_series.h"
#include "vx/io/volume_io.h"

namespace fs = std::filesystem;

namespace vx {
namespace {

using test::sharedDataDir;
using test::unpackedDataDir;

/// The q-quantile as the README's numpy figures take it (the order statistic at q·(n−1); every
/// figure quoted is an integer HU value shared by many voxels, so interpolation does not matter).
double quantile(std::vector<std::int16_t> v, double q) {
    const auto k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1));
    std::nth_element(v.begin(), v.begin() + static_cast<long>(k), v.end());
    return v[k];
}

void expectAxial(const Volume& v, Vec3d spacing, Vec3d origin) {
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c)
            EXPECT_NEAR(v.indexToPatient.m[r][c], r == c ? spacing[r] : 0.0, 1e-9) << r << "," << c;
    for (int r = 0; r < 3; ++r) EXPECT_NEAR(v.indexToPatient.m[r][3], origin[r], 1e-6) << r;
    for (int r = 0; r < 3; ++r) EXPECT_NEAR(v.spacing[r], spacing[r], 1e-9);
}

TEST(RealData, TorsoDicomSeries) {
    VX_REQUIRE_SHARED_DATA();
    const Volume v = loadVolume(unpackedDataDir() / "ct_torso_pancreas_dicom" / "dicom");
    EXPECT_EQ(v.dims, (std::array<int, 3>{512, 512, 134}));
    EXPECT_EQ(v.type(), ScalarType::Int16);
    EXPECT_EQ(v.modality, "CT");
    EXPECT_EQ(v.seriesInstanceUid, "1.3.6.1.4.1.14519.5.2.1.302382790855582445722435410442490497846");
    EXPECT_EQ(v.id, v.seriesInstanceUid);
    EXPECT_EQ(v.description, "PANCREAS DI, iDose (3)");
    // z from 85.91 (slice 0, most inferior after sorting by position) to 484.91 mm, 3.0 mm apart.
    EXPECT_NEAR(transformPoint(v.indexToPatient, Vec3d{0, 0, 133}).z, 484.91, 1e-6);
    expectAxial(v, {1.07421875, 1.07421875, 3.0}, {v.indexToPatient.m[0][3], v.indexToPatient.m[1][3], 85.91});
    EXPECT_EQ(v.valueRange()[0], -1000.0);
    EXPECT_EQ(v.valueRange()[1], 1988.0);
    const auto& hu = v.voxels<std::int16_t>();
    EXPECT_NEAR(quantile(hu, 0.01), -1000, 1);
    EXPECT_NEAR(quantile(hu, 0.50), -988, 1);
    EXPECT_NEAR(quantile(hu, 0.99), 282, 1);
}

TEST(RealData, AbdomenDicomSeriesAndItsLabelMap) {
    VX_REQUIRE_SHARED_DATA();
    const Volume v = loadVolume(unpackedDataDir() / "ct_abdomen_organs_dicom_seg" / "dicom");
    EXPECT_EQ(v.dims, (std::array<int, 3>{512, 512, 20}));
    EXPECT_EQ(v.seriesInstanceUid, "1.2.826.0.1.3680043.8.498.25425488593286833088198021981891783486");
    expectAxial(v, {0.9765625, 0.9765625, 2.0}, {-249.51171875, -437.51171875, -804.5});
    EXPECT_NEAR(transformPoint(v.indexToPatient, Vec3d{0, 0, 19}).z, -766.5, 1e-9);
    EXPECT_EQ(v.valueRange()[0], -1024.0);
    EXPECT_EQ(v.valueRange()[1], 1839.0);

    // The label map lies on the DICOM grid; its per-label voxel counts and mean HU (labels.csv)
    // check geometry, slice order and the rescale at once.
    const Volume labels = loadLabelMap(sharedDataDir() / "ct_abdomen_organs_dicom_seg" / "labels.nrrd", v);
    ASSERT_EQ(labels.type(), ScalarType::UInt8);
    std::map<int, std::pair<std::size_t, double>> perLabel;  // label → (count, HU sum)
    const auto& l = labels.voxels<std::uint8_t>();
    const auto& hu = v.voxels<std::int16_t>();
    for (std::size_t i = 0; i < l.size(); ++i) {
        auto& e = perLabel[l[i]];
        ++e.first;
        e.second += hu[i];
    }
    std::ifstream csv(sharedDataDir() / "ct_abdomen_organs_dicom_seg" / "labels.csv");
    std::string line;
    std::getline(csv, line);  // header
    int rows = 0;
    while (std::getline(csv, line)) {
        std::stringstream ss(line);
        std::string id, name, count, mean;
        std::getline(ss, id, ',');
        std::getline(ss, name, ',');
        std::getline(ss, count, ',');
        std::getline(ss, mean, ',');
        const auto& e = perLabel[std::stoi(id)];
        EXPECT_EQ(e.first, std::stoul(count)) << name;
        EXPECT_NEAR(e.second / static_cast<double>(e.first), std::stod(mean), 0.051) << name;  // csv: 0.1 HU
        ++rows;
    }
    EXPECT_EQ(rows, 31);
}

TEST(RealData, NiftiLabelMapIsTheNrrdOneInAnotherAxisOrder) {
    VX_REQUIRE_SHARED_DATA();
    const fs::path dir = sharedDataDir() / "ct_abdomen_organs_dicom_seg";
    const Volume nrrd = loadNrrd(dir / "labels.nrrd");
    const Volume nii = loadNifti(dir / "labels_totalsegmentator.nii.gz");
    ASSERT_EQ(nii.dims, nrrd.dims);
    // LAS NIfTI: its j axis runs anterior, the DICOM grid's posterior; every voxel must sit at the same
    // patient point with the same label.
    const int h = nrrd.dims[1];
    const auto& a = nrrd.voxels<std::uint8_t>();
    const auto& b = nii.voxels<std::uint8_t>();
    std::size_t mismatches = 0;
    for (int k = 0; k < nrrd.dims[2]; ++k)
        for (int j = 0; j < h; ++j)
            for (int i = 0; i < nrrd.dims[0]; ++i) {
                const std::size_t ia = (static_cast<std::size_t>(k) * h + j) * nrrd.dims[0] + i;
                const std::size_t ib = (static_cast<std::size_t>(k) * h + (h - 1 - j)) * nrrd.dims[0] + i;
                mismatches += a[ia] != b[ib];
            }
    EXPECT_EQ(mismatches, 0u);
    for (Vec3d p : {Vec3d{0, 0, 0}, Vec3d{511, 0, 19}, Vec3d{100, 300, 7}}) {
        const Vec3d q{p.x, h - 1 - p.y, p.z};
        EXPECT_LT(length(transformPoint(nrrd.indexToPatient, p) - transformPoint(nii.indexToPatient, q)), 1e-4);
    }
    EXPECT_NE(nii.id, nrrd.id);
    EXPECT_EQ(nii.id.rfind("nifti:", 0), 0u);
}

TEST(RealData, HeadNrrd) {
    VX_REQUIRE_SHARED_DATA();
    const Volume v = loadVolume(sharedDataDir() / "ct_head_vtk_headsq" / "head.nrrd");
    EXPECT_EQ(v.dims, (std::array<int, 3>{256, 256, 94}));
    EXPECT_EQ(v.type(), ScalarType::Int16);
    expectAxial(v, {0.9375, 0.9375, 1.5}, {0, 0, 0});
    EXPECT_EQ(v.valueRange()[0], 0.0);
    EXPECT_EQ(v.valueRange()[1], 4095.0);
    const auto& raw = v.voxels<std::int16_t>();
    EXPECT_NEAR(quantile(raw, 0.01), 0, 1);
    EXPECT_NEAR(quantile(raw, 0.50), 132, 1);
    EXPECT_NEAR(quantile(raw, 0.99), 2416, 1);
    // Stable id: the same file gives the same id.
    EXPECT_EQ(v.id, fileContentId(sharedDataDir() / "ct_head_vtk_headsq" / "head.nrrd", "nrrd"));
}

TEST(RealData, Jpeg2000SeriesIsRefusedByName) {
    VX_REQUIRE_SHARED_DATA();
    try {
        loadVolume(unpackedDataDir() / "ct_abdomen_organs_dicom_seg" / "dicom_jpeg2000_original");
        FAIL() << "a JPEG 2000 series must not load";
    } catch (const LoadError& e) {
        const std::string m = e.what();
        EXPECT_NE(m.find("JPEG 2000"), std::string::npos) << m;
        EXPECT_NE(m.find("1.2.840.10008.1.2.4.90"), std::string::npos) << m;
        EXPECT_NE(m.find("dicom_jpeg2000_original/CT."), std::string::npos) << m;  // names the file
    }
}

TEST(RealData, TruncatedSliceIsNamed) {
    VX_REQUIRE_SHARED_DATA();
    test::TempDir tmp("truncated");
    const fs::path src = unpackedDataDir() / "ct_abdomen_organs_dicom_seg" / "dicom";
    for (const auto& e : fs::directory_iterator(src)) fs::copy_file(e.path(), tmp.path / e.path().filename());
    // Cut one slice in the middle of its pixel data.
    fs::path victim;
    for (const auto& e : fs::directory_iterator(tmp.path)) victim = std::max(victim, e.path());
    fs::resize_file(victim, fs::file_size(victim) / 2);
    try {
        loadVolume(tmp.path);
        FAIL() << "a truncated slice must not load";
    } catch (const LoadError& e) {
        EXPECT_NE(std::string(e.what()).find(victim.filename().string()), std::string::npos) << e.what();
    }
}

}  // namespace
}  // namespace vx
