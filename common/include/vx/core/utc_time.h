#pragma once
/// @file utc_time.h
/// Wall-clock time in UTC as text, for logs, log-file names and benchmark JSON. Host only.

#include <ctime>
#include <string>

namespace vx {

/// `t` in UTC as ISO 8601 ("2026-12-13T16:56:37Z"), or with `compact` as in file names
/// ("20261213T165637Z").
inline std::string utcTimestamp(std::time_t t = std::time(nullptr), bool compact = false) {
    char buf[32];
    std::tm tm{};
    gmtime_r(&t, &tm);
    std::strftime(buf, sizeof buf, compact ? "%Y%m%dT%H%M%SZ" : "%Y-%m-%dT%H:%M:%SZ", &tm);
    return buf;
}

}  // namespace vx
