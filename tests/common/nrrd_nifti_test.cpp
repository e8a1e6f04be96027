// NRRD and NIfTI: orientation to LPS, round trips, label maps, and bad files.
#include <fstream>

#include <nifti2_io.h>
#include <gtest/gtest.h>

#include "support/test_data.h"
#include "vx/io/volume_io.h"
#include "vx/volume/phantom.h"

namespace fs = std::filesystem;

namespace vx {
namespace {

using test::TempDir;

/// Writes a 4×3×2 int16 NIfTI whose sform (RAS) is `ras`, voxel value = index.
void writeNifti(const fs::path& file, const double ras[3][4], int sformCode, int qformCode = 0) {
    const int64_t dims[8] = {3, 4, 3, 2, 1, 1, 1, 1};
    nifti_image* nim = nifti_make_new_nim(dims, DT_INT16, 1);
    auto* data = static_cast<std::int16_t*>(nim->data);
    for (int i = 0; i < 24; ++i) data[i] = static_cast<std::int16_t>(i);
    nim->sform_code = sformCode;
    nim->qform_code = qformCode;
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) nim->sto_xyz.m[r][c] = ras[r][c];
    nim->pixdim[1] = nim->dx = 2.0;
    nim->pixdim[2] = nim->dy = 3.0;
    nim->pixdim[3] = nim->dz = 4.0;
    nim->xyz_units = NIFTI_UNITS_MM;
    nifti_set_filenames(nim, file.c_str(), 0, 1);
    nifti_image_write(nim);
    nifti_image_free(nim);
}

TEST(Nifti, SformInRasBecomesLps) {
    TempDir tmp("nifti");
    const double ras[3][4] = {{-2, 0, 0, 100}, {0, 3, 0, -50}, {0, 0, 4, 7}};  // an LAS-like grid
    writeNifti(tmp.path / "v.nii.gz", ras, NIFTI_XFORM_SCANNER_ANAT);
    const Volume v = loadVolume(tmp.path / "v.nii.gz");
    EXPECT_EQ(v.dims, (std::array<int, 3>{4, 3, 2}));
    // LPS = (−x, −y, z) of RAS.
    const double lps[3][4] = {{2, 0, 0, -100}, {0, -3, 0, 50}, {0, 0, 4, 7}};
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) EXPECT_DOUBLE_EQ(v.indexToPatient.m[r][c] + 0.0, lps[r][c]) << r << c;
    EXPECT_DOUBLE_EQ(v.spacing.y, 3.0);
    EXPECT_EQ(v.at(3, 2, 1), 23.0);
}

TEST(Nifti, WithoutSformOrQformUsesPixdimAndWarns) {
    TempDir tmp("nifti0");
    const double none[3][4] = {};
    writeNifti(tmp.path / "v.nii", none, 0, 0);
    std::string warnings;
    LoadCallbacks cb;
    cb.warning = [&](const std::string& w) { warnings += w; };
    const Volume v = loadNifti(tmp.path / "v.nii", cb);
    EXPECT_DOUBLE_EQ(v.indexToPatient.m[0][0], 2.0);
    EXPECT_DOUBLE_EQ(v.indexToPatient.m[2][2], 4.0);
    EXPECT_NE(warnings.find("neither sform nor qform"), std::string::npos);
}

TEST(Nifti, TruncatedFileIsRefused) {
    TempDir tmp("nifti-trunc");
    const double ras[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};
    writeNifti(tmp.path / "v.nii", ras, 1);
    fs::resize_file(tmp.path / "v.nii", 360);  // header, no voxels
    EXPECT_THROW(loadVolume(tmp.path / "v.nii"), LoadError);
}

TEST(Nrrd, RasSpaceDirectionsBecomeLps) {
    TempDir tmp("nrrd");
    const fs::path f = tmp.path / "v.nrrd";
    {
        std::ofstream out(f, std::ios::binary);
        out << "NRRD0004\ntype: short\ndimension: 3\nspace: right-anterior-superior\nsizes: 2 2 2\n"
               "space directions: (0,-1.5,0) (1.5,0,0) (0,0,2.5)\nkinds: domain domain domain\n"
               "endian: little\nencoding: raw\nspace origin: (10,20,30)\n\n";
        const std::int16_t v[8] = {-1000, 0, 1, 2, 3, 4, 5, 3071};
        out.write(reinterpret_cast<const char*>(v), sizeof v);
    }
    const Volume v = loadVolume(f);
    const double lps[3][4] = {{0, -1.5, 0, -10}, {1.5, 0, 0, -20}, {0, 0, 2.5, 30}};
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 4; ++c) EXPECT_DOUBLE_EQ(v.indexToPatient.m[r][c] + 0.0, lps[r][c]) << r << c;
    EXPECT_EQ(v.valueRange()[0], -1000.0);
    EXPECT_EQ(v.valueRange()[1], 3071.0);
    EXPECT_EQ(v.id.rfind("nrrd:", 0), 0u);
}

TEST(Nrrd, SaveLoadRoundTripKeepsVoxelsAndGeometry) {
    TempDir tmp("nrrd-rt");
    PhantomOptions o;
    o.dims = {24, 20, 12};
    const Volume a = makeCtPhantom(o);
    saveNrrd(a, tmp.path / "p.nrrd");
    const Volume b = loadVolume(tmp.path / "p.nrrd");
    EXPECT_EQ(b.voxels<std::int16_t>(), a.voxels<std::int16_t>());
    EXPECT_TRUE(sameGrid(a, b, 1e-9));
    EXPECT_EQ(b.modality, "CT");
    // The id follows the content, not the name.
    fs::copy_file(tmp.path / "p.nrrd", tmp.path / "copy.nrrd");
    EXPECT_EQ(loadVolume(tmp.path / "copy.nrrd").id, b.id);
}

TEST(Nrrd, GarbageAndFourDimensionalFilesAreRefused) {
    TempDir tmp("nrrd-bad");
    std::ofstream(tmp.path / "junk.nrrd") << "this is not a volume";
    EXPECT_THROW(loadVolume(tmp.path / "junk.nrrd"), LoadError);
    {
        std::ofstream out(tmp.path / "4d.nrrd", std::ios::binary);
        out << "NRRD0004\ntype: uchar\ndimension: 4\nsizes: 3 2 2 2\nencoding: raw\n\n";
        out << std::string(24, '\1');
    }
    try {
        loadVolume(tmp.path / "4d.nrrd");
        FAIL();
    } catch (const LoadError& e) {
        EXPECT_NE(std::string(e.what()).find("4 axes"), std::string::npos) << e.what();
    }
    std::ofstream(tmp.path / "x.bin") << "0123456789";
    EXPECT_THROW(loadVolume(tmp.path / "x.bin"), LoadError);
}

TEST(LabelMap, MustLieOnTheVolumeGrid) {
    TempDir tmp("labels");
    PhantomOptions o;
    o.dims = {10, 10, 6};
    const Volume ct = makeCtPhantom(o);
    Volume labels(ct.dims, ScalarType::UInt8);
    labels.indexToPatient = ct.indexToPatient;
    labels.voxels<std::uint8_t>()[5] = 3;
    saveNrrd(labels, tmp.path / "l.nrrd");
    EXPECT_EQ(loadLabelMap(tmp.path / "l.nrrd", ct).voxels<std::uint8_t>()[5], 3);
    labels.indexToPatient.m[0][3] += 5.0;  // shifted 5 mm
    saveNrrd(labels, tmp.path / "shifted.nrrd");
    EXPECT_THROW(loadLabelMap(tmp.path / "shifted.nrrd", ct), LoadError);
    EXPECT_THROW(loadLabelMap(tmp.path / "l.nrrd", makeCtPhantom({{10, 10, 7}})), LoadError);
    saveNrrd(ct, tmp.path / "ct.nrrd");  // int16 HU with negative values: not labels
    EXPECT_THROW(loadLabelMap(tmp.path / "ct.nrrd", ct), LoadError);
}

}  // namespace
}  // namespace vx
