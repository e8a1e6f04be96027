// The DICOM loader on synthetic series written by the test itself: sorting, oblique and tilted
// geometry, rescale, and every kind of bad series the loader must refuse with a clear error.
#include <cmath>
#include <fstream>

#include <gtest/gtest.h>

#include "support/synthetic_dicom.h"
#include "support/test_data.h"
#include "vx/io/dicom_series.h"
#include "vx/io/volume_io.h"

namespace fs = std::filesystem;

namespace vx {
namespace {

using test::SyntheticSeries;
using test::SyntheticSlice;
using test::TempDir;

/// Expects loadVolume(folder) to throw a LoadError whose message contains every one of `parts`.
void expectLoadError(const fs::path& folder, std::initializer_list<std::string> parts) {
    try {
        loadVolume(folder);
        ADD_FAILURE() << folder << " loaded, but it should have been refused";
    } catch (const LoadError& e) {
        const std::string m = e.what();
        for (const auto& p : parts) EXPECT_NE(m.find(p), std::string::npos) << "'" << p << "' not in: " << m;
    }
}

TEST(DicomSynthetic, SortsByPositionNotByNameOrInstanceNumber) {
    TempDir tmp("sort");
    SyntheticSeries s;
    s.write(tmp.path);
    const Volume v = loadVolume(tmp.path);
    ASSERT_EQ(v.dims, (std::array<int, 3>{6, 8, 5}));
    for (int k = 0; k < 5; ++k)
        for (int y = 0; y < 8; ++y)
            for (int x = 0; x < 6; ++x) ASSERT_EQ(v.at(x, y, k), 10 * k + (x + 2 * y) % 7) << x << "," << y << "," << k;
    EXPECT_NEAR(v.spacing.x, 0.7, 1e-9);  // PixelSpacing[1]: between columns
    EXPECT_NEAR(v.spacing.y, 0.8, 1e-9);  // PixelSpacing[0]: between rows
    EXPECT_NEAR(v.spacing.z, 2.5, 1e-9);
    EXPECT_EQ(v.type(), ScalarType::Int16);
}

TEST(DicomSynthetic, ObliqueSeriesKeepsItsTrueGeometry) {
    TempDir tmp("oblique");
    SyntheticSeries s;
    // Rows tilted 30° about the patient's S axis, columns 20° out of the axial plane.
    const double a = 30 * M_PI / 180, b = 20 * M_PI / 180;
    s.base.rowDir = {std::cos(a), std::sin(a), 0};
    s.base.colDir = normalize(Vec3d{-std::sin(a) * std::cos(b), std::cos(a) * std::cos(b), std::sin(b)});
    s.write(tmp.path);
    const Volume v = loadVolume(tmp.path);
    // Each voxel's patient position is IPP(slice) + x·colSpacing·rowDir + y·rowSpacing·colDir.
    const Vec3d n = normalize(cross(s.base.rowDir, s.base.colDir));
    for (int k : {0, 2, 4})
        for (int y : {0, 7})
            for (int x : {0, 5}) {
                const Vec3d expected = s.origin + n * (2.5 * k) + s.base.rowDir * (0.7 * x) + s.base.colDir * (0.8 * y);
                EXPECT_LT(length(transformPoint(v.indexToPatient, Vec3d(x, y, k)) - expected), 1e-6);
            }
    Mat4d inv;
    EXPECT_TRUE(invert(v.indexToPatient, inv));
    // Right-handed volume space: index z runs along rowDir × colDir.
    EXPECT_GT(dot(cross(column3(v.indexToPatient, 0), column3(v.indexToPatient, 1)), column3(v.indexToPatient, 2)), 0);
}

TEST(DicomSynthetic, GantryTiltIsKeptAsAShearWithAWarning) {
    TempDir tmp("tilt");
    SyntheticSeries s;
    s.write(tmp.path, [&](int k, SyntheticSlice& sl) {
        sl.position.y += 0.5 * k;  // each slice shifted posteriorly: a tilted gantry
        return true;
    });
    std::string warnings;
    LoadCallbacks cb;
    cb.warning = [&](const std::string& w) { warnings += w; };
    const Volume v = loadVolume(tmp.path, "", cb);
    EXPECT_NE(warnings.find("gantry tilt"), std::string::npos) << warnings;
    EXPECT_NEAR(v.indexToPatient.m[1][2], 0.5, 1e-9);
    EXPECT_NEAR(v.indexToPatient.m[2][2], 2.5, 1e-9);
}

TEST(DicomSynthetic, MissingSliceNamesTheGap) {
    TempDir tmp("missing");
    SyntheticSeries s;
    s.slices = 7;
    s.write(tmp.path, [](int k, SyntheticSlice&) { return k != 3; });
    // Slices k = 2 and 4 are written as img5.dcm and img3.dcm (names run against position).
    expectLoadError(tmp.path, {"spacing varies", "img5.dcm", "img3.dcm"});
}

TEST(DicomSynthetic, DuplicatedSliceIsRefused) {
    TempDir tmp("duplicate");
    SyntheticSeries s;
    s.write(tmp.path);
    SyntheticSlice dup = s.base;
    dup.position = s.origin + s.stepVector() * 2.0;
    dup.file = tmp.path / "copy.dcm";
    test::writeSlice(dup);
    expectLoadError(tmp.path, {"duplicated", "copy.dcm"});
}

TEST(DicomSynthetic, MixedOrientationsAreRefused) {
    TempDir tmp("orient");
    SyntheticSeries s;
    s.write(tmp.path, [](int k, SyntheticSlice& sl) {
        if (k == 1) sl.rowDir = normalize(Vec3d{1, 0.1, 0});
        if (k == 1) sl.colDir = normalize(cross(Vec3d{0, 0, 1}, sl.rowDir));
        return true;
    });
    expectLoadError(tmp.path, {"mixes orientations", "img4.dcm"});
}

TEST(DicomSynthetic, MixedSizesAreRefused) {
    TempDir tmp("sizes");
    SyntheticSeries s;
    s.write(tmp.path, [](int k, SyntheticSlice& sl) {
        if (k == 3) sl.rows = 9;
        return true;
    });
    expectLoadError(tmp.path, {"mixes image sizes", "img2.dcm"});
}

TEST(DicomSynthetic, NonDicomFileIsNamed) {
    TempDir tmp("nondicom");
    SyntheticSeries s;
    s.write(tmp.path);
    std::ofstream(tmp.path / "notes.txt") << "patient moved during slice 3\n";
    expectLoadError(tmp.path, {"notes.txt"});
}

TEST(DicomSynthetic, EmptyFolderIsRefused) {
    TempDir tmp("empty");
    expectLoadError(tmp.path, {"no files"});
}

TEST(DicomSynthetic, MissingPathIsRefused) {
    expectLoadError("/nonexistent/voxcast/series", {"no such file"});
}

TEST(DicomSynthetic, SingleSliceIsNotAVolume) {
    TempDir tmp("single");
    SyntheticSeries s;
    s.slices = 1;
    s.write(tmp.path);
    expectLoadError(tmp.path, {"single slice"});
}

TEST(DicomSynthetic, SeveralSeriesAreListedAndChosenByUid) {
    TempDir tmp("multi");
    SyntheticSeries a, b;
    b.base.seriesUid = "1.2.826.0.1.3680043.8.498.2";
    b.slices = 3;
    a.write(tmp.path / "a");
    b.write(tmp.path / "b");
    const auto entries = scanDicomFolder(tmp.path);
    ASSERT_EQ(entries.size(), 2u);
    expectLoadError(tmp.path, {"2 series", a.base.seriesUid, b.base.seriesUid});
    const Volume vb = loadDicomSeries(tmp.path, b.base.seriesUid);
    EXPECT_EQ(vb.dims[2], 3);
    EXPECT_EQ(vb.id, b.base.seriesUid);
    EXPECT_EQ(loadVolumes(tmp.path).size(), 2u);
    EXPECT_THROW(loadDicomSeries(tmp.path, "9.9.9"), LoadError);
}

TEST(DicomSynthetic, MrKeepsItsStoredRangeInAWideEnoughType) {
    TempDir tmp("mr");
    SyntheticSeries s;
    s.base.modality = "MR";
    s.base.intercept = 0;
    s.base.bitsStored = 16;
    s.write(tmp.path, [](int, SyntheticSlice& sl) {
        sl.pixels[0] = 60000;  // beyond int16
        return true;
    });
    const Volume v = loadVolume(tmp.path);
    EXPECT_EQ(v.type(), ScalarType::UInt16);
    EXPECT_EQ(v.valueRange()[1], 60000.0);
    EXPECT_EQ(v.at(1, 0, 2), SyntheticSeries::storedValue(1, 0, 2));
}

TEST(DicomSynthetic, SignedPixelsAndFractionalRescale) {
    TempDir tmp("signed");
    SyntheticSeries s;
    s.base.modality = "PT";
    s.base.pixelRepresentation = 1;
    s.base.bitsStored = 12;
    s.base.slope = 0.25;
    s.base.intercept = 0;
    s.write(tmp.path, [](int, SyntheticSlice& sl) {
        sl.pixels[0] = 0x0FFF;  // −1 in 12-bit two's complement
        return true;
    });
    const Volume v = loadVolume(tmp.path);
    EXPECT_EQ(v.type(), ScalarType::Float32);
    EXPECT_FLOAT_EQ(static_cast<float>(v.at(0, 0, 0)), -0.25f);
    EXPECT_FLOAT_EQ(static_cast<float>(v.at(1, 0, 0)), 0.25f * SyntheticSeries::storedValue(1, 0, 0));
}

}  // namespace
}  // namespace vx
