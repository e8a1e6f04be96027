#pragma once
// The volume geometry the viewer's state tests share: anisotropic and translated, its slice axis
// running inferior → superior (as a CT's).
#include <string>

#include "state/view_state.h"

namespace vx::viewer::test {

inline VolumeGeometry torsoLikeVolume(const std::string& seriesId = "test-series") {
    VolumeGeometry g;
    g.seriesId = seriesId;
    g.modality = "CT";
    g.dims = {64, 48, 20};
    Mat4d m = Mat4d::identity();
    m.m[0][0] = 0.8;
    m.m[1][1] = 0.8;
    m.m[2][2] = 3.0;
    m.m[0][3] = -25;
    m.m[1][3] = -40;
    m.m[2][3] = 100;
    g.indexToPatient = m;
    g.valueMin = -1000;
    g.valueMax = 2000;
    return g;
}

}  // namespace vx::viewer::test
