#pragma once
/// @file load_error.h
/// The one exception type the loaders throw: its message names the file and says what is wrong,
/// so the CLI and the server can pass it on unchanged.

#include <functional>
#include <stdexcept>
#include <string>

namespace vx {

class LoadError : public std::runtime_error {
public:
    using std::runtime_error::runtime_error;
};

/// Progress of a long load: fraction in [0, 1] and a short description of the current step.
using ProgressFn = std::function<void(double fraction, const std::string& step)>;

/// Warnings that do not stop a load (e.g. a gantry tilt kept as a sheared geometry).
using WarningFn = std::function<void(const std::string& message)>;

struct LoadCallbacks {
    ProgressFn progress;
    WarningFn warning;
    void report(double f, const std::string& s) const { if (progress) progress(f, s); }
    void warn(const std::string& m) const { if (warning) warning(m); }
};

}  // namespace vx
