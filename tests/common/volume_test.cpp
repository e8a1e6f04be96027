#include <gtest/gtest.h>

#include "vx/volume/phantom.h"
#include "vx/volume/volume.h"

namespace vx {

TEST(Volume, AllocatesTypedZeroedStorage) {
    Volume v({4, 3, 2}, ScalarType::UInt16);
    EXPECT_EQ(v.type(), ScalarType::UInt16);
    EXPECT_EQ(v.voxelCount(), 24u);
    EXPECT_EQ(v.sizeBytes(), 48u);
    v.voxels<std::uint16_t>()[v.voxelCount() - 1] = 700;
    v.invalidateRange();
    EXPECT_EQ(v.valueRange()[0], 0.0);
    EXPECT_EQ(v.valueRange()[1], 700.0);
    EXPECT_EQ(v.at(3, 2, 1), 700.0);
    const auto view = v.view<std::uint16_t>();
    EXPECT_EQ(view.at(3, 2, 1), 700);
}

TEST(Volume, RejectsNonPositiveDimensionsAndWrongStorage) {
    EXPECT_THROW(Volume({0, 3, 2}, ScalarType::Int16), std::invalid_argument);
    Volume v({2, 2, 2}, ScalarType::Int16);
    EXPECT_THROW(v.setStorage(std::vector<std::int16_t>(7)), std::invalid_argument);
}

TEST(Volume, SameGridComparesGeometry) {
    Volume a({4, 4, 4}, ScalarType::Int16), b({4, 4, 4}, ScalarType::UInt8);
    EXPECT_TRUE(sameGrid(a, b));
    b.indexToPatient.m[2][3] = 0.5;  // shifted half a millimetre
    EXPECT_FALSE(sameGrid(a, b));
    Volume c({4, 4, 5}, ScalarType::Int16);
    EXPECT_FALSE(sameGrid(a, c));
}

TEST(Phantom, HasTheTissuesOfACt) {
    PhantomOptions o;
    o.dims = {96, 96, 64};
    o.spacingMm = {3.7, 3.7, 5.0};
    const Volume v = makeCtPhantom(o);
    EXPECT_EQ(v.type(), ScalarType::Int16);
    EXPECT_EQ(v.modality, "CT");
    // Count voxels per tissue class: air, fat, soft tissue, contrast, bone must all be present.
    std::size_t air = 0, fat = 0, soft = 0, contrast = 0, bone = 0;
    for (std::int16_t hu : v.voxels<std::int16_t>()) {
        if (hu <= -950) ++air;
        else if (hu > -160 && hu < -40) ++fat;
        else if (hu > 0 && hu < 100) ++soft;
        else if (hu > 220 && hu < 380) ++contrast;
        else if (hu > 900) ++bone;
    }
    EXPECT_GT(air, v.voxelCount() / 5);
    EXPECT_GT(fat, 1000u);
    EXPECT_GT(soft, v.voxelCount() / 10);
    EXPECT_GT(contrast, 100u);
    EXPECT_GT(bone, 100u);
    // Deterministic: the same options give the same voxels.
    EXPECT_EQ(makeCtPhantom(o).voxels<std::int16_t>(), v.voxels<std::int16_t>());
}

}  // namespace vx

#include "vx/volume/resample.h"

namespace vx {

TEST(Resample, KeepsTheBoxAndInterpolatesLinearFunctionsExactly) {
    // v = 3x − 2y + 5z + 7 is reproduced exactly by trilinear interpolation.
    Volume v({5, 4, 3}, ScalarType::Float32);
    v.indexToPatient.m[0][0] = 0.5;
    v.indexToPatient.m[2][2] = 3.0;
    v.indexToPatient.m[2][3] = -10;
    v.spacing = {0.5, 1, 3};
    for (int z = 0; z < 3; ++z)
        for (int y = 0; y < 4; ++y)
            for (int x = 0; x < 5; ++x) v.voxels<float>()[(z * 4 + y) * 5 + x] = float(3 * x - 2 * y + 5 * z + 7);
    const Volume r = resampleTrilinear(v, {9, 4, 7});
    EXPECT_NEAR(r.spacing.x, 0.25, 1e-12);
    EXPECT_NEAR(r.spacing.z, 1.0, 1e-12);
    for (int c = 0; c < 8; ++c) {  // the corners stay put
        const Vec3d a{(c & 1) ? 4.0 : 0.0, (c & 2) ? 3.0 : 0.0, (c & 4) ? 2.0 : 0.0};
        const Vec3d b{(c & 1) ? 8.0 : 0.0, (c & 2) ? 3.0 : 0.0, (c & 4) ? 6.0 : 0.0};
        EXPECT_LT(length(transformPoint(v.indexToPatient, a) - transformPoint(r.indexToPatient, b)), 1e-9);
    }
    for (int z = 0; z < 7; ++z)
        for (int x = 0; x < 9; ++x)
            EXPECT_NEAR(r.at(x, 1, z), 3 * (x * 0.5) - 2 + 5 * (z / 3.0) + 7, 1e-5) << x << "," << z;
    EXPECT_EQ(dimsForSpacing(v, 1.0), (std::array<int, 3>{3, 4, 7}));
    EXPECT_THROW(resampleTrilinear(v, {1, 4, 3}), std::invalid_argument);
}

}  // namespace vx
