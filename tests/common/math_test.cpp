#include <gtest/gtest.h>

#include "vx/core/math.h"

namespace vx {

TEST(Math, InverseOfAffineRoundTrips) {
    Mat4d m = Mat4d::identity();
    m.m[0][0] = 0.7; m.m[0][1] = 0.2; m.m[0][3] = -250;
    m.m[1][0] = -0.1; m.m[1][1] = 0.9; m.m[1][3] = 12;
    m.m[2][2] = 3.0; m.m[2][3] = 85.91;
    Mat4d inv;
    ASSERT_TRUE(invert(m, inv));
    const Mat4d p = m * inv;
    for (int i = 0; i < 4; ++i)
        for (int j = 0; j < 4; ++j) EXPECT_NEAR(p.m[i][j], i == j ? 1.0 : 0.0, 1e-12);
}

TEST(Math, SingularAndNonFiniteMatricesAreRejected) {
    Mat4d zero{};
    Mat4d inv;
    EXPECT_FALSE(invert(zero, inv));
    Mat4d nan = Mat4d::identity();
    nan.m[1][2] = std::nan("");
    EXPECT_FALSE(invert(nan, inv));
    Mat4d inf = Mat4d::identity();
    inf.m[0][0] = INFINITY;
    EXPECT_FALSE(invert(inf, inv));
}

TEST(Math, ProjectPointDehomogenises) {
    Mat4d m = Mat4d::identity();
    m.m[3][2] = 1.0;  // w = z + 1
    const Vec3d p = projectPoint(m, Vec3d{2, 4, 1});
    EXPECT_DOUBLE_EQ(p.x, 1.0);
    EXPECT_DOUBLE_EQ(p.y, 2.0);
    EXPECT_DOUBLE_EQ(p.z, 0.5);
}

TEST(Math, NormalizeOfZeroIsZeroNotNan) {
    const Vec3f n = normalize(Vec3f{0, 0, 0});
    EXPECT_EQ(n.x, 0.0f);
    EXPECT_EQ(n.y, 0.0f);
    EXPECT_EQ(n.z, 0.0f);
}

}  // namespace vx
