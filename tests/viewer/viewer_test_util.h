#pragma once
// What the viewer's state tests share: a volume geometry, and the check of a bad script line.
#include <gtest/gtest.h>

#include <string>

#include "state/script.h"
#include "state/view_state.h"

namespace vx::viewer::test {

/// Anisotropic and translated, its slice axis running inferior → superior (as a CT's).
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

/// A script that parseScript must refuse: the line it names and what its sentence says.
struct BadScriptLine {
    const char* text;
    int line;
    const char* says;
};

/// parseScript(c.text) throws a ScriptError for line c.line, "line N: …" holding c.says.
inline void expectScriptError(const BadScriptLine& c) {
    try {
        parseScript(c.text);
        ADD_FAILURE() << "no error for: " << c.text;
    } catch (const ScriptError& e) {
        EXPECT_EQ(e.line(), c.line) << c.text;
        EXPECT_NE(std::string(e.what()).find("line " + std::to_string(c.line) + ": "),
                  std::string::npos)
            << e.what();
        EXPECT_NE(std::string(e.what()).find(c.says), std::string::npos) << e.what();
    }
}

}  // namespace vx::viewer::test
