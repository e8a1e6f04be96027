#pragma once
// Where the tests find the real CT data, and how they skip without it.
#include <cstdlib>
#include <filesystem>
#include <string>

#include <unistd.h>

#include <gtest/gtest.h>

namespace vx::test {

namespace fs = std::filesystem;

/// shared/data (NRRD, NIfTI, label maps are read from there directly).
inline fs::path sharedDataDir() { return fs::path(VX_SHARED_DIR) / "data"; }
/// The DICOM archives of shared/data, unpacked into the build tree by the unpack_test_data fixture.
inline fs::path unpackedDataDir() { return fs::path(VX_TEST_DATA_DIR); }

inline bool haveSharedData() { return fs::is_directory(sharedDataDir()); }

/// Makes a scratch folder under the system temp dir, removed when the object dies.
struct TempDir {
    fs::path path;
    explicit TempDir(const std::string& name) {
        path = fs::temp_directory_path() / ("voxcast-test-" + name + "-" + std::to_string(::getpid()));
        fs::remove_all(path);
        fs::create_directories(path);
    }
    ~TempDir() {
        std::error_code ec;
        fs::remove_all(path, ec);
    }
};

}  // namespace vx::test

/// Skips the test, with a message saying why, where shared/ is absent (a user's clone). CI always has
/// it: .ci/run fails before the tests if it is missing.
#define VX_REQUIRE_SHARED_DATA()                                                                   \
    do {                                                                                           \
        if (!::vx::test::haveSharedData())                                                         \
            GTEST_SKIP() << "shared test data not found at " << ::vx::test::sharedDataDir()        \
                         << " (a clone without ../shared); set -DVOXCAST_SHARED_DIR to run this";  \
    } while (0)
