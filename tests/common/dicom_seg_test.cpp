// DICOM SEG (dcmseg): label maps written as a SEG and read back, on synthetic series and the real
// abdomen CT with its 31-label map; overlapping, fractional, foreign, truncated and corrupt SEGs.
#include "vx/io/dicom_seg.h"

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcitem.h>
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>

#include "support/synthetic_dicom.h"
#include "support/test_data.h"
#include "vx/io/volume_io.h"
#include "vx/volume/segment_stats.h"

namespace fs = std::filesystem;

namespace vx {
namespace {

using test::SyntheticSeries;
using test::TempDir;

/// A label map on the grid of `ct` filled by f(x, y, z).
Volume labelsOn(const Volume& ct, ScalarType type, const std::function<int(int, int, int)>& f) {
    Volume l(ct.dims, type);
    l.indexToPatient = ct.indexToPatient;
    l.spacing = ct.spacing;
    for (int z = 0; z < ct.dims[2]; ++z)
        for (int y = 0; y < ct.dims[1]; ++y)
            for (int x = 0; x < ct.dims[0]; ++x) {
                const std::size_t i = (std::size_t(z) * ct.dims[1] + y) * ct.dims[0] + x;
                if (type == ScalarType::UInt8)
                    l.voxels<std::uint8_t>()[i] = std::uint8_t(f(x, y, z));
                else
                    l.voxels<std::uint16_t>()[i] = std::uint16_t(f(x, y, z));
            }
    return l;
}

std::vector<std::uint16_t> asU16(const Volume& v) {
    std::vector<std::uint16_t> out(v.voxelCount());
    for (std::size_t i = 0; i < out.size(); ++i)
        out[i] = v.type() == ScalarType::UInt8 ? v.voxels<std::uint8_t>()[i]
                                               : v.voxels<std::uint16_t>()[i];
    return out;
}

/// Edits a SEG file's dataset in place (with dcmdata, as a foreign writer might have made it).
void editSeg(const fs::path& file, const std::function<void(DcmDataset&)>& edit) {
    DcmFileFormat ff;
    ASSERT_TRUE(ff.loadFile(file.c_str()).good());
    edit(*ff.getDataset());
    ASSERT_TRUE(ff.saveFile(file.c_str(), EXS_LittleEndianExplicit).good());
}

/// The per-frame functional group item `seq` of frame `f`.
DcmItem* perFrame(DcmDataset& ds, unsigned long f, const DcmTagKey& seq) {
    DcmItem* frame = nullptr;
    DcmItem* inner = nullptr;
    if (ds.findAndGetSequenceItem(DCM_PerFrameFunctionalGroupsSequence, frame, long(f)).good() &&
        frame)
        frame->findAndGetSequenceItem(seq, inner, 0);
    return inner;
}

struct SyntheticCase {
    TempDir tmp{"seg"};
    SyntheticSeries series;
    Volume ct;
    SyntheticCase(bool oblique = false) {
        if (oblique) {
            const double a = 30 * M_PI / 180, b = 20 * M_PI / 180;
            series.base.rowDir = {std::cos(a), std::sin(a), 0};
            series.base.colDir = normalize(
                Vec3d{-std::sin(a) * std::cos(b), std::cos(a) * std::cos(b), std::sin(b)});
        }
        series.write(tmp.path / "ct");
        ct = loadVolume(tmp.path / "ct");
    }
    fs::path ctDir() const { return tmp.path / "ct"; }
};

TEST(DicomSeg, RoundTripKeepsLabelsNamesAndColours) {
    for (bool oblique : {false, true}) {
        SyntheticCase c(oblique);
        // Three segments, one absent from a slice, labels not 1, 2, 3 (they ride in the Tracking
        // ID).
        const Volume labels = labelsOn(c.ct, ScalarType::UInt8, [](int x, int y, int z) {
            if (x < 2 && y < 3) return 3;
            if (x >= 4 && z != 2) return 200;
            return (x + y + z) % 5 == 0 ? 7 : 0;
        });
        std::vector<SegmentStats> stats = segmentStatistics(labels);
        ASSERT_EQ(stats.size(), 3u);
        stats[0].name = "box";
        stats[0].colour = {0.9, 0.2, 0.1};
        stats[2].name = "column";
        const fs::path seg = c.tmp.path / "seg.dcm";
        saveDicomSeg(labels, c.ctDir(), seg, stats);
        EXPECT_TRUE(isDicomSegFile(seg));
        EXPECT_FALSE(isDicomSegFile(c.ctDir() / "img1.dcm"));
        std::vector<LabelName> names;
        const Volume back = loadLabelMap(seg, c.ct, {}, &names);
        EXPECT_EQ(back.type(), ScalarType::UInt8);
        EXPECT_TRUE(sameGrid(back, c.ct));
        EXPECT_EQ(asU16(back), asU16(labels)) << "oblique " << oblique;
        ASSERT_EQ(names.size(), 3u);
        EXPECT_EQ(names[0].label, 3);
        EXPECT_EQ(names[0].name, "box");
        EXPECT_EQ(names[1].name, "label 7");
        EXPECT_EQ(names[2].label, 200);
        EXPECT_EQ(names[2].name, "column");
        // CIELab in 16 bits and back: well within one step of an 8-bit colour.
        ASSERT_TRUE(names[0].hasColour);
        EXPECT_NEAR(names[0].colour.x, 0.9, 2e-3);
        EXPECT_NEAR(names[0].colour.y, 0.2, 2e-3);
        EXPECT_NEAR(names[0].colour.z, 0.1, 2e-3);
        EXPECT_NEAR(names[1].colour.x, labelColour(7).x, 2e-3);
    }
}

TEST(DicomSeg, LabelsPast255ComeBackAsUint16) {
    SyntheticCase c;
    const Volume labels = labelsOn(c.ct, ScalarType::UInt16, [](int x, int, int z) {
        return x == 1 ? 1000 : (z == 3 ? 2 : 0);
    });
    const fs::path seg = c.tmp.path / "seg.dcm";
    saveDicomSeg(labels, c.ctDir(), seg);
    const Volume back = loadLabelMap(seg, c.ct);
    EXPECT_EQ(back.type(), ScalarType::UInt16);
    EXPECT_EQ(asU16(back), asU16(labels));
}

TEST(DicomSeg, ForeignSegmentNumbersAreTheLabels) {
    // A SEG from another writer has no Voxcast Tracking IDs: its segment numbers are the labels.
    SyntheticCase c;
    const Volume labels =
        labelsOn(c.ct, ScalarType::UInt8, [](int x, int, int) { return x < 3 ? 40 : 90; });
    const fs::path seg = c.tmp.path / "seg.dcm";
    saveDicomSeg(labels, c.ctDir(), seg);
    editSeg(seg, [](DcmDataset& ds) {
        for (long i = 0; i < 2; ++i) {
            DcmItem* s = nullptr;
            ASSERT_TRUE(ds.findAndGetSequenceItem(DCM_SegmentSequence, s, i).good());
            s->findAndDeleteElement(DCM_TrackingID);
            s->findAndDeleteElement(DCM_TrackingUID);
        }
    });
    const Volume back = loadLabelMap(seg, c.ct);
    EXPECT_EQ(back.at(0, 0, 0), 1.0);
    EXPECT_EQ(back.at(5, 7, 4), 2.0);
}

TEST(DicomSeg, OverlappingSegmentsTheLaterWinsWithAWarning) {
    SyntheticCase c;
    // Label 4 on slice 1 and label 9 on slice 2, the same 2 × 3 pixels; then 9's frame is moved
    // onto slice 1, where both claim those pixels.
    const Volume labels = labelsOn(c.ct, ScalarType::UInt8, [](int x, int y, int z) {
        if (x < 2 && y < 3) return z == 1 ? 4 : (z == 2 ? 9 : 0);
        return 0;
    });
    const fs::path seg = c.tmp.path / "seg.dcm";
    saveDicomSeg(labels, c.ctDir(), seg);
    editSeg(seg, [](DcmDataset& ds) {
        OFString slice1;
        ASSERT_TRUE(perFrame(ds, 0, DCM_PlanePositionSequence)
                        ->findAndGetOFStringArray(DCM_ImagePositionPatient, slice1)
                        .good());
        ASSERT_TRUE(perFrame(ds, 1, DCM_PlanePositionSequence)
                        ->putAndInsertOFStringArray(DCM_ImagePositionPatient, slice1)
                        .good());
    });
    std::string warnings;
    LoadCallbacks cb;
    cb.warning = [&](const std::string& w) { warnings += w; };
    const Volume back = loadLabelMap(seg, c.ct, cb);
    EXPECT_NE(warnings.find("6 voxels belong to more than one segment"), std::string::npos)
        << warnings;
    EXPECT_EQ(back.at(1, 2, 1), 9.0) << "the later segment (9, number 2) wins";
    EXPECT_EQ(back.at(1, 2, 2), 0.0);
}

TEST(DicomSeg, UnsupportedOrForeignSegsAreClearErrors) {
    SyntheticCase c;
    const Volume labels =
        labelsOn(c.ct, ScalarType::UInt8, [](int x, int, int) { return x < 3 ? 1 : 2; });
    const fs::path good = c.tmp.path / "good.dcm";
    saveDicomSeg(labels, c.ctDir(), good);
    auto variant = [&](const std::string& name, const std::function<void(DcmDataset&)>& edit) {
        const fs::path p = c.tmp.path / name;
        fs::copy_file(good, p, fs::copy_options::overwrite_existing);
        editSeg(p, edit);
        return p;
    };
    auto expectError = [&](const fs::path& file, const Volume& grid, const std::string& expect) {
        try {
            (void)loadLabelMap(file, grid);
            ADD_FAILURE() << file << " loaded";
        } catch (const LoadError& e) {
            EXPECT_NE(std::string(e.what()).find(expect), std::string::npos) << e.what();
        }
    };
    expectError(
        variant("fractional.dcm",
                [](DcmDataset& ds) { ds.putAndInsertString(DCM_SegmentationType, "FRACTIONAL"); }),
        c.ct, "FRACTIONAL");
    // Segmenting another series: named by its UID, or (with no UID to compare) by geometry.
    expectError(
        variant(
            "other.dcm",
            [](DcmDataset& ds) {
                DcmItem* ref = nullptr;
                ASSERT_TRUE(ds.findAndGetSequenceItem(DCM_ReferencedSeriesSequence, ref, 0).good());
                ref->putAndInsertString(DCM_SeriesInstanceUID, "1.2.826.0.1.3680043.8.498.4242");
            }),
        c.ct, "segments series 1.2.826.0.1.3680043.8.498.4242, not the volume's series");
    TempDir otherTmp("seg-other");
    SyntheticSeries shifted;
    shifted.base.seriesUid = "1.2.826.0.1.3680043.8.498.77";
    shifted.origin = shifted.origin + Vec3d{0, 0, 1.0};  // between the SEG's slices
    shifted.write(otherTmp.path);
    expectError(good, loadVolume(otherTmp.path), "segments series");
    Volume noUid = loadVolume(otherTmp.path);
    noUid.seriesInstanceUid.clear();
    expectError(good, noUid, "on no slice of the volume's grid");
    SyntheticSeries wider;
    wider.base.cols = 7;
    TempDir widerTmp("seg-wider");
    wider.write(widerTmp.path);
    Volume widerCt = loadVolume(widerTmp.path);
    widerCt.seriesInstanceUid.clear();
    expectError(good, widerCt, "frames of 6x8 pixels, the volume's slices are 7x8");
    expectError(
        variant(
            "tilted.dcm",
            [](DcmDataset& ds) {
                DcmItem* shared = nullptr;
                DcmItem* ori = nullptr;
                ASSERT_TRUE(ds.findAndGetSequenceItem(DCM_SharedFunctionalGroupsSequence, shared, 0)
                                .good());
                ASSERT_TRUE(
                    shared->findAndGetSequenceItem(DCM_PlaneOrientationSequence, ori, 0).good());
                ori->putAndInsertString(DCM_ImageOrientationPatient, "1\\0\\0\\0\\0.8\\0.6");
            }),
        c.ct, "orientation differs");
    expectError(variant("nosegment.dcm",
                        [](DcmDataset& ds) {
                            perFrame(ds, 0, DCM_SegmentIdentificationSequence)
                                ->putAndInsertUint16(DCM_ReferencedSegmentNumber, 7);
                        }),
                c.ct, "names no segment");
    // A SEG is a label map, not a volume.
    try {
        (void)loadVolume(good);
        ADD_FAILURE() << "a SEG loaded as a volume";
    } catch (const LoadError& e) {
        EXPECT_NE(std::string(e.what()).find("DICOM SEG"), std::string::npos) << e.what();
    }
}

TEST(DicomSeg, TruncatedOrCorruptFilesAreErrorsNotCrashes) {
    SyntheticCase c;
    const Volume labels =
        labelsOn(c.ct, ScalarType::UInt8, [](int x, int y, int) { return (x + y) % 3; });
    const fs::path good = c.tmp.path / "good.dcm";
    saveDicomSeg(labels, c.ctDir(), good);
    std::ifstream in(good, std::ios::binary);
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    ASSERT_GT(bytes.size(), 2000u);
    int errors = 0;
    auto attempt = [&](const std::string& name, const std::string& content) {
        const fs::path p = c.tmp.path / name;
        std::ofstream(p, std::ios::binary) << content;
        try {
            const Volume v = loadLabelMap(p, c.ct);
            // A flip inside the pixel data changes labels without breaking the file: then it loads.
            EXPECT_EQ(v.dims, c.ct.dims) << name;
        } catch (const LoadError& e) {
            ++errors;
            EXPECT_NE(std::string(e.what()).find(p.string()), std::string::npos)
                << "names the file: " << e.what();
        }
    };
    for (std::size_t cut : {std::size_t(140), std::size_t(600), bytes.size() / 2, bytes.size() - 40,
                            bytes.size() - 1})
        attempt("cut" + std::to_string(cut) + ".dcm", bytes.substr(0, cut));
    EXPECT_EQ(errors, 5) << "every truncation is refused";
    errors = 0;
    int corrupt = 0;
    for (std::size_t at = 132; at + 64 < bytes.size(); at += bytes.size() / 23) {
        std::string broken = bytes;
        for (std::size_t i = at; i < at + 64; ++i) broken[i] = char(0xA5 ^ (i * 37));
        attempt("corrupt" + std::to_string(at) + ".dcm", broken);
        ++corrupt;
    }
    EXPECT_GE(errors, corrupt / 2)
        << "most damage to the header is refused (the rest lies in pixel data)";
    EXPECT_FALSE(isDicomSegFile(c.tmp.path / "cut140.dcm")) << "too short to say";
}

TEST(DicomSeg, WritingRefusesALabelMapOffTheCtGrid) {
    SyntheticCase c;
    Volume labels = labelsOn(c.ct, ScalarType::UInt8, [](int, int, int) { return 1; });
    labels.indexToPatient.m[2][3] += 1.0;  // a millimetre off along z
    EXPECT_THROW(saveDicomSeg(labels, c.ctDir(), c.tmp.path / "x.dcm"), LoadError);
    const Volume empty = labelsOn(c.ct, ScalarType::UInt8, [](int, int, int) { return 0; });
    EXPECT_THROW(saveDicomSeg(empty, c.ctDir(), c.tmp.path / "x.dcm"), LoadError);
    EXPECT_THROW(saveDicomSeg(c.ct, c.ctDir(), c.tmp.path / "x.dcm"), LoadError)
        << "int16 is no label map";
}

TEST(DicomSegAbdomen, RoundTripOfThe31LabelMap) {
    VX_REQUIRE_SHARED_DATA();
    const fs::path dicom = test::unpackedDataDir() / "ct_abdomen_organs_dicom_seg" / "dicom";
    const fs::path dir = test::sharedDataDir() / "ct_abdomen_organs_dicom_seg";
    if (!fs::is_directory(dicom)) GTEST_SKIP() << "the abdomen CT is not unpacked under " << dicom;
    const Volume ct = loadVolume(dicom);
    const Volume labels = loadLabelMap(dir / "labels.nrrd", ct);
    std::vector<SegmentStats> stats = segmentStatistics(labels);
    readLabelNames(dir / "labels.csv", stats);
    ASSERT_EQ(stats.size(), 31u);
    TempDir tmp("seg-abdomen");
    const fs::path seg = tmp.path / "abdomen_seg.dcm";
    saveDicomSeg(labels, dicom, seg, stats);
    std::vector<LabelName> names;
    const Volume back = loadLabelMap(seg, ct, {}, &names);
    EXPECT_EQ(back.type(), ScalarType::UInt8);
    const auto& a = labels.voxels<std::uint8_t>();
    const auto& b = back.voxels<std::uint8_t>();
    ASSERT_EQ(a.size(), b.size());
    std::size_t differ = 0;
    for (std::size_t i = 0; i < a.size(); ++i) differ += a[i] != b[i];
    EXPECT_EQ(differ, 0u) << "voxel for voxel";
    ASSERT_EQ(names.size(), stats.size());
    for (std::size_t i = 0; i < names.size(); ++i) {
        EXPECT_EQ(names[i].label, stats[i].label);
        EXPECT_EQ(names[i].name, stats[i].name);
    }
    // The SEG references the CT series, patient and study: it names the CT's series UID.
    DcmFileFormat ff;
    ASSERT_TRUE(ff.loadFile(seg.c_str()).good());
    DcmItem* ref = nullptr;
    ASSERT_TRUE(
        ff.getDataset()->findAndGetSequenceItem(DCM_ReferencedSeriesSequence, ref, 0).good());
    OFString uid;
    ASSERT_TRUE(ref->findAndGetOFString(DCM_SeriesInstanceUID, uid).good());
    EXPECT_EQ(std::string(uid.c_str()), ct.seriesInstanceUid);
    Volume other = ct;
    other.seriesInstanceUid = "1.2.3.4";
    EXPECT_THROW(loadLabelMap(seg, other), LoadError);
}

}  // namespace
}  // namespace vx
