// JPEG frames in strips over a real server (Render.jpeg_strips, protocol 1.2): a client that asks
// gets the frame in strips, decoded to the same image an unstriped client gets; one that does not
// ask gets one JPEG, as before 1.2.
#include <algorithm>

#include <gtest/gtest.h>

#include "server_test_util.h"

namespace vx::test {
namespace {

TEST(ServerJpegStrips, StripedFramesDecodeToTheOneJpegFrame) {
    ServedFolder f("srv-strips");
    writeBallVolume(f.dir.path / "ball.nrrd", {40, 36, 32}, 1);
    TestServer& ts = f.serve();
    net::ClientOptions plainOptions = ts.clientOptions("one-jpeg");
    net::ClientOptions stripOptions = ts.clientOptions("strips");
    stripOptions.jpegStrips = 4;
    net::Client plain(plainOptions), striped(stripOptions);
    const std::string id = plain.listSeries().at(0).id;
    const net::VolumeMeta meta = plain.openVolume(id);
    striped.openVolume(id);
    net::RenderRequest q = viewRequest(meta, 256, 256);
    q.interactive = false;  // never superseded
    q.quality = 95;         // 4:4:4: the strips decode to exactly the one JPEG's pixels
    const net::RenderResult one = plain.render(q);
    const net::RenderResult four = striped.render(q);
    EXPECT_EQ(one.jpegStrips, 1);
    EXPECT_EQ(four.jpegStrips, 4);  // 256 rows: four strips of 64
    ASSERT_EQ(four.rgba8.size(), one.rgba8.size());
    EXPECT_EQ(four.rgba8, one.rgba8);
    // The ball is in the frame (the comparison is not of two black images).
    EXPECT_GT(*std::max_element(one.rgba8.begin(), one.rgba8.end() - 1), 100);
    // Too small to split (fewer than 2 × 64 rows): one JPEG even when asked for strips.
    q.width = q.height = 100;
    q.projection = viewRequest(meta, 100, 100).projection;
    EXPECT_EQ(striped.render(q).jpegStrips, 1);
}

}  // namespace
}  // namespace vx::test
