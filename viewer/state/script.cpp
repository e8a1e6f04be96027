#include "script.h"

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "view_state.h"

namespace vx::viewer {

namespace {
double parseNumber(const std::string& word, int line) {
    char* end = nullptr;
    const double v = std::strtod(word.c_str(), &end);
    if (word.empty() || end != word.c_str() + word.size() || !std::isfinite(v))
        throw ScriptError(line, "'" + word + "' is not a number");
    return v;
}

/// A label id: a whole number in [0, 65535] (uint16 label maps).
double parseLabel(const std::string& word, int line) {
    const double v = parseNumber(word, line);
    if (v != std::round(v) || v < 0 || v > 65535)
        throw ScriptError(line, "a segment ID is a whole number in [0, 65535], not '" + word + "'");
    return v;
}

bool parseOnOff(const std::string& word, int line) {
    if (word == "on") return true;
    if (word == "off") return false;
    throw ScriptError(line, "expected on or off, not '" + word + "'");
}
}  // namespace

net::Mode parseModeName(const std::string& name) {
    if (name == "composite") return net::Mode::Composite;
    if (name == "mip" || name == "maximum") return net::Mode::Maximum;
    if (name == "minip" || name == "minimum") return net::Mode::Minimum;
    if (name == "average") return net::Mode::Average;
    throw std::invalid_argument("unknown mode '" + name + "' (composite, mip, minip or average)");
}

std::vector<ScriptCommand> parseScript(const std::string& text) {
    std::vector<ScriptCommand> commands;
    std::istringstream in(text);
    std::string rawLine;
    int lineNo = 0;
    while (std::getline(in, rawLine)) {
        ++lineNo;
        const auto hash = rawLine.find('#');
        if (hash != std::string::npos) rawLine.erase(hash);
        std::istringstream words(rawLine);
        std::vector<std::string> w;
        for (std::string s; words >> s;) w.push_back(s);
        if (w.empty()) continue;
        const std::string& verb = w[0];
        const std::size_t nArgs = w.size() - 1;
        auto expectArgs = [&](std::size_t lo, std::size_t hi, const char* usage) {
            if (nArgs < lo || nArgs > hi) throw ScriptError(lineNo, std::string("usage: ") + usage);
        };
        ScriptCommand c;
        c.line = lineNo;
        auto numbersFrom = [&](std::size_t first) {
            for (std::size_t i = first; i < w.size(); ++i) c.args.push_back(parseNumber(w[i], lineNo));
        };
        if (verb == "open") {
            expectArgs(1, 1, "open SERIES_ID");
            c.kind = ScriptCommand::Kind::Open;
            c.word = w[1];
        } else if (verb == "view") {
            expectArgs(2, 3, "view AZ EL [ZOOM]");
            c.kind = ScriptCommand::Kind::View;
            numbersFrom(1);
            if (c.args.size() == 3 && !(c.args[2] > 0)) throw ScriptError(lineNo, "ZOOM must be above zero");
        } else if (verb == "rotate") {
            expectArgs(2, 2, "rotate DAZ DEL");
            c.kind = ScriptCommand::Kind::Rotate;
            numbersFrom(1);
        } else if (verb == "clip") {
            if (nArgs == 1 && w[1] == "off") {
                c.kind = ScriptCommand::Kind::ClipOff;
            } else {
                expectArgs(2, 2, "clip axial|coronal|sagittal FRACTION, or clip off");
                c.kind = ScriptCommand::Kind::Clip;
                try {
                    parseQuickPlane(w[1]);
                } catch (const std::invalid_argument& e) {
                    throw ScriptError(lineNo, e.what());
                }
                c.word = w[1];
                numbersFrom(2);
                if (c.args[0] < 0 || c.args[0] > 1) throw ScriptError(lineNo, "FRACTION must lie in [0, 1]");
            }
        } else if (verb == "wheel") {
            expectArgs(3, 3, "wheel X Y STEPS");
            c.kind = ScriptCommand::Kind::Wheel;
            numbersFrom(1);
            if (c.args[0] < 0 || c.args[0] > 1 || c.args[1] < 0 || c.args[1] > 1)
                throw ScriptError(lineNo, "X and Y are fractions of the view, in [0, 1]");
            if (c.args[2] != std::round(c.args[2])) throw ScriptError(lineNo, "STEPS must be a whole number");
        } else if (verb == "preset") {
            expectArgs(1, 1, "preset NAME");
            c.kind = ScriptCommand::Kind::Preset;
            c.word = w[1];
        } else if (verb == "mode") {
            expectArgs(1, 1, "mode composite|mip|minip|average");
            c.kind = ScriptCommand::Kind::Mode;
            try {
                c.mode = parseModeName(w[1]);
            } catch (const std::invalid_argument& e) {
                throw ScriptError(lineNo, e.what());
            }
        } else if (verb == "set") {
            expectArgs(2, 2, "set shade|preintegrate|jitter on|off, or set step VOXELS");
            c.kind = ScriptCommand::Kind::Set;
            c.word = w[1];
            if (c.word == "step") {
                numbersFrom(2);
                if (!(c.args[0] >= 0.05 && c.args[0] <= 8))
                    throw ScriptError(lineNo, "the step must lie in [0.05, 8] voxels");
            } else if (c.word == "shade" || c.word == "preintegrate" || c.word == "jitter") {
                c.flag = parseOnOff(w[2], lineNo);
            } else {
                throw ScriptError(lineNo, "unknown setting '" + c.word + "' (shade, preintegrate, jitter, step)");
            }
        } else if (verb == "segment") {
            const char* usage = "segment show|hide|solo ID, segment all, or segment colour on|off";
            c.kind = ScriptCommand::Kind::Segment;
            if (nArgs >= 1 && w[1] == "all") {
                expectArgs(1, 1, "segment all");
                c.word = w[1];
            } else if (nArgs >= 1 && w[1] == "colour") {
                expectArgs(2, 2, "segment colour on|off");
                c.word = w[1];
                c.flag = parseOnOff(w[2], lineNo);
            } else {
                expectArgs(2, 2, usage);
                if (w[1] != "show" && w[1] != "hide" && w[1] != "solo")
                    throw ScriptError(lineNo,
                                      "unknown segment action '" + w[1] + "' (" + usage + ")");
                c.word = w[1];
                c.args.push_back(parseLabel(w[2], lineNo));
            }
        } else if (verb == "navigate") {
            expectArgs(1, 1, "navigate ID");
            c.kind = ScriptCommand::Kind::Navigate;
            c.args.push_back(parseLabel(w[1], lineNo));
            if (c.args[0] == 0)
                throw ScriptError(lineNo, "navigate takes a segment, not the background 0");
        } else if (verb == "wait") {
            expectArgs(1, 1, "wait MS");
            c.kind = ScriptCommand::Kind::Wait;
            numbersFrom(1);
            if (c.args[0] < 0) throw ScriptError(lineNo, "MS must not be negative");
        } else if (verb == "screenshot") {
            expectArgs(1, 1, "screenshot PATH");
            c.kind = ScriptCommand::Kind::Screenshot;
            c.word = w[1];
        } else if (verb == "quit") {
            expectArgs(0, 0, "quit");
            c.kind = ScriptCommand::Kind::Quit;
        } else {
            throw ScriptError(lineNo, "unknown command '" + verb + "'");
        }
        commands.push_back(std::move(c));
    }
    return commands;
}

}  // namespace vx::viewer
