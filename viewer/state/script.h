#pragma once
// The viewer's script language (`voxcast-viewer --script FILE`): one command a line, `#` starts a
// comment. Parsed in full before anything runs, so a bad line is reported (with its number) before
// the viewer acts on any line. What only the open series can tell (a label it does not have) is an
// error when the line runs.
//
//   open SERIES_ID        a series of the catalog (its id or SeriesInstanceUID; `*`: the first one)
//   view AZ EL [ZOOM]     the named view of DESIGN.md §3, degrees
//   rotate DAZ DEL        turn the camera about the focal point, degrees
//   clip axial|coronal|sagittal FRACTION   add a quick plane (view_state.h: quickPlane)
//   clip off              remove every clip plane
//   wheel X Y STEPS       mouse-wheel STEPS notches (negative: backward) at (X, Y), fractions of the
//                         3D view from its top-left corner: moves the clip plane under the cursor
//   preset NAME           a transfer-function preset of data/presets (or a voxcast.tf/1 file path)
//   mode composite|mip|minip|average
//   set shade|preintegrate|jitter on|off ; set step VOXELS
//   segment show|hide ID  show or hide the label ID of the series' label map (0: the background)
//   segment solo ID       only ID shown: every other label hidden, the background too
//   segment all           every label shown, the background included; no segment in focus
//   segment colour on|off each segment in its colour (the panel's swatch), or the TF's colours
//   navigate ID           one-click navigation to segment ID (the server's Navigate, else
//                         view_state.h's navigateTo): a camera that frames it, one clip plane in
//                         front of it, the others faded; waits for the server's answer
//   wait MS               let the event loop run for MS milliseconds
//   screenshot PATH       the whole window as PNG, once the still frame of the current state arrived
//   quit
#include <stdexcept>
#include <string>
#include <vector>

#include "vx/net/client.h"

namespace vx::viewer {

struct ScriptCommand {
    enum class Kind {
        Open,
        View,
        Rotate,
        Clip,
        ClipOff,
        Wheel,
        Preset,
        Mode,
        Set,
        Segment,
        Navigate,
        Wait,
        Screenshot,
        Quit
    };
    Kind kind = Kind::Quit;
    int line = 0;              ///< 1-based line in the file
    std::string word;          ///< series id, plane axis, preset name, setting name, path;
                               ///< show, hide, solo, all or colour of `segment`
    std::vector<double> args;  ///< the numbers, in order (a label id: a whole number ≥ 0)
    net::Mode mode = net::Mode::Composite;
    bool flag = false;         ///< on/off of `set` and `segment colour`
};

/// A bad line: what() is "line N: sentence".
class ScriptError : public std::runtime_error {
public:
    ScriptError(int line, const std::string& message)
        : std::runtime_error("line " + std::to_string(line) + ": " + message), mLine(line) {}
    int line() const { return mLine; }

private:
    int mLine;
};

/// Parses a whole script. Throws ScriptError on the first bad line.
std::vector<ScriptCommand> parseScript(const std::string& text);
/// "composite", "mip", "minip", "average" (also the protocol's names "maximum", "minimum").
/// Throws std::invalid_argument otherwise.
net::Mode parseModeName(const std::string& name);

}  // namespace vx::viewer
