#pragma once
// Writes small synthetic DICOM series with DCMTK, so the loader's geometry and bad-input handling
// can be tested on exactly the cases that matter (oblique, tilted, missing, duplicated, mixed).
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcdeftag.h>
#include <dcmtk/dcmdata/dcfilefo.h>
#include <dcmtk/dcmdata/dcuid.h>

#include "vx/core/math.h"

namespace vx::test {

struct SyntheticSlice {
    std::filesystem::path file;
    std::string seriesUid = "1.2.826.0.1.3680043.8.498.1";
    std::string modality = "CT";
    int rows = 8, cols = 6;
    Vec3d rowDir{1, 0, 0}, colDir{0, 1, 0};  ///< ImageOrientationPatient
    Vec3d position;                           ///< ImagePositionPatient
    double rowSpacing = 0.8, colSpacing = 0.7;  ///< PixelSpacing [between rows, between columns]
    int instanceNumber = 1;
    double slope = 1, intercept = -1024;
    int bitsStored = 12, pixelRepresentation = 0;
    std::vector<std::uint16_t> pixels;  ///< rows × cols stored values, row-major
};

inline std::string decimal(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.10g", v);
    return buf;
}

inline void writeSlice(const SyntheticSlice& s) {
    DcmFileFormat ff;
    DcmDataset* ds = ff.getDataset();
    char uid[100];
    ds->putAndInsertString(DCM_SOPClassUID, UID_CTImageStorage);
    ds->putAndInsertString(DCM_SOPInstanceUID, dcmGenerateUniqueIdentifier(uid, SITE_INSTANCE_UID_ROOT));
    ds->putAndInsertString(DCM_StudyInstanceUID, "1.2.826.0.1.3680043.8.498.9");
    ds->putAndInsertString(DCM_SeriesInstanceUID, s.seriesUid.c_str());
    ds->putAndInsertString(DCM_Modality, s.modality.c_str());
    ds->putAndInsertString(DCM_SeriesDescription, "synthetic");
    ds->putAndInsertString(DCM_InstanceNumber, std::to_string(s.instanceNumber).c_str());
    ds->putAndInsertUint16(DCM_Rows, static_cast<Uint16>(s.rows));
    ds->putAndInsertUint16(DCM_Columns, static_cast<Uint16>(s.cols));
    ds->putAndInsertUint16(DCM_SamplesPerPixel, 1);
    ds->putAndInsertString(DCM_PhotometricInterpretation, "MONOCHROME2");
    ds->putAndInsertUint16(DCM_BitsAllocated, 16);
    ds->putAndInsertUint16(DCM_BitsStored, static_cast<Uint16>(s.bitsStored));
    ds->putAndInsertUint16(DCM_HighBit, static_cast<Uint16>(s.bitsStored - 1));
    ds->putAndInsertUint16(DCM_PixelRepresentation, static_cast<Uint16>(s.pixelRepresentation));
    ds->putAndInsertString(DCM_PixelSpacing, (decimal(s.rowSpacing) + "\\" + decimal(s.colSpacing)).c_str());
    const std::string iop = decimal(s.rowDir.x) + "\\" + decimal(s.rowDir.y) + "\\" + decimal(s.rowDir.z) + "\\" +
                            decimal(s.colDir.x) + "\\" + decimal(s.colDir.y) + "\\" + decimal(s.colDir.z);
    ds->putAndInsertString(DCM_ImageOrientationPatient, iop.c_str());
    const std::string ipp = decimal(s.position.x) + "\\" + decimal(s.position.y) + "\\" + decimal(s.position.z);
    ds->putAndInsertString(DCM_ImagePositionPatient, ipp.c_str());
    ds->putAndInsertString(DCM_RescaleSlope, decimal(s.slope).c_str());
    ds->putAndInsertString(DCM_RescaleIntercept, decimal(s.intercept).c_str());
    std::vector<std::uint16_t> px = s.pixels;
    px.resize(static_cast<std::size_t>(s.rows) * static_cast<std::size_t>(s.cols));
    ds->putAndInsertUint16Array(DCM_PixelData, px.data(), static_cast<unsigned long>(px.size()));
    const OFCondition c = ff.saveFile(s.file.c_str(), EXS_LittleEndianExplicit);
    if (c.bad()) throw std::runtime_error("cannot write " + s.file.string() + ": " + c.text());
}

/// A series of `n` slices along `normal` = rowDir × colDir, spaced `step` mm, written into `folder`
/// in the order given by `order` (default: reversed, with InstanceNumber scrambled, so neither file
/// names nor InstanceNumber can be what sorts them). Stored value at (x, y, slice k) is
/// 1024 + 10·k + (x + 2·y) % 7, so the loaded HU is 10·k + (x + 2·y) % 7.
struct SyntheticSeries {
    SyntheticSlice base;
    int slices = 5;
    double step = 2.5;
    Vec3d origin{-10, 20, 30};
    Vec3d stepVector() const { return normalize(cross(base.rowDir, base.colDir)) * step; }
    static std::uint16_t storedValue(int x, int y, int k) { return static_cast<std::uint16_t>(1024 + 10 * k + (x + 2 * y) % 7); }

    /// Writes the series; `edit` may change each slice before it is written (return false to skip it).
    void write(const std::filesystem::path& folder,
               const std::function<bool(int k, SyntheticSlice&)>& edit = nullptr) const {
        std::filesystem::create_directories(folder);
        for (int k = 0; k < slices; ++k) {
            SyntheticSlice s = base;
            s.position = origin + stepVector() * static_cast<double>(k);
            s.instanceNumber = (k * 3) % slices + 1;
            s.file = folder / ("img" + std::to_string(slices - k) + ".dcm");  // names run against position
            s.pixels.resize(static_cast<std::size_t>(s.rows * s.cols));
            for (int y = 0; y < s.rows; ++y)
                for (int x = 0; x < s.cols; ++x) s.pixels[static_cast<std::size_t>(y * s.cols + x)] = storedValue(x, y, k);
            if (edit && !edit(k, s)) continue;
            writeSlice(s);
        }
    }
};

}  // namespace vx::test
