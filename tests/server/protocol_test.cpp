// Unit tests of the protocol's framing, request validation, placement and the image codecs.
#include <cmath>
#include <random>

#include <gtest/gtest.h>

#include "placement.h"
#include "validate.h"
#include "vx/core/thread_pool.h"
#include "vx/net/image_codec.h"
#include "vx/net/protocol.h"
#include "vx/server/server.h"
#include "wire.h"

namespace vx::server {
namespace {

namespace v1 = voxcast::v1;

wire::DecodedRequest decode(const std::vector<std::vector<std::uint8_t>>& frames) {
    std::vector<wire::Bytes> spans;
    for (const auto& f : frames) spans.emplace_back(f.data(), f.size());
    return wire::decodeRequest(spans);
}

std::vector<std::uint8_t> body(const v1::Request& r) {
    const std::string s = r.SerializeAsString();
    return {s.begin(), s.end()};
}

TEST(Wire, HeaderIsMagicAndVersion) {
    const auto h = wire::headerBytes();
    ASSERT_EQ(h.size(), net::kHeaderBytes);
    EXPECT_EQ(std::string(h.begin(), h.begin() + 4), "VXCP");
    EXPECT_EQ(h[4], net::kProtocolMajor);
    EXPECT_EQ(h[5], net::kProtocolMinor);
}

TEST(Wire, DecodesAGoodRequestAndNamesEachProblem) {
    v1::Request r;
    r.set_request_id(17);
    r.mutable_ping();
    auto d = decode({wire::headerBytes(), body(r)});
    ASSERT_TRUE(d.ok) << d.message;
    EXPECT_EQ(d.request.request_id(), 17u);
    EXPECT_EQ(decode({}).code, v1::ERROR_FRAMES);
    EXPECT_EQ(decode({{'V', 'X', 'C', 'P', 1}}).code, v1::ERROR_BAD_HEADER);
    auto h2 = wire::headerBytes();
    h2[4] = 9;
    EXPECT_EQ(decode({h2, body(r)}).code, v1::ERROR_VERSION);
    auto minor = wire::headerBytes();
    minor[5] = 7;  // a newer minor version of the same major is accepted
    EXPECT_TRUE(decode({minor, body(r)}).ok);
    EXPECT_EQ(decode({wire::headerBytes()}).code, v1::ERROR_FRAMES);
    EXPECT_EQ(decode({wire::headerBytes(), body(r), {}}).code, v1::ERROR_FRAMES);
    EXPECT_EQ(decode({wire::headerBytes(), {0xff, 0xff, 0xff}}).code, v1::ERROR_BAD_MESSAGE);
    EXPECT_EQ(decode({wire::headerBytes(), {}}).code, v1::ERROR_BAD_MESSAGE);
    EXPECT_EQ(decode({wire::headerBytes(), std::vector<std::uint8_t>(net::kMaxRequestBodyBytes + 1)}).code,
              v1::ERROR_TOO_LARGE);
}

TEST(Wire, RandomFramesNeverCrashTheDecoder) {
    std::mt19937 rng(1);
    for (int i = 0; i < 2000; ++i) {
        std::vector<std::vector<std::uint8_t>> frames(std::size_t(rng() % 4));
        for (auto& f : frames) {
            f.resize(rng() % 64);
            for (auto& b : f) b = std::uint8_t(rng());
        }
        if (!frames.empty() && rng() % 2) frames[0] = wire::headerBytes();
        const auto d = decode(frames);
        if (!d.ok) {
            EXPECT_FALSE(d.message.empty());
        }
    }
}

v1::Render goodRender() {
    v1::Render r;
    const double p[16] = {2, 0, 0, 10, 0, 2, 0, 10, 0, 0, 0.01, 0.5, 0, 0, 0, 1};
    for (double v : p) r.add_projection(v);
    r.set_width(64);
    r.set_height(32);
    return r;
}

TEST(Validate, FillsDefaultsAndRejectsEachBadField) {
    const RenderLimits lim{256};
    auto ok = toRenderOptions(goodRender(), lim);
    ASSERT_TRUE(std::holds_alternative<RenderOptions>(ok)) << std::get<Invalid>(ok).message;
    const RenderOptions& o = std::get<RenderOptions>(ok);
    EXPECT_EQ(o.width, 64);
    EXPECT_EQ(o.step, 0.5f);
    EXPECT_EQ(o.ertThreshold, 0.99f);
    EXPECT_TRUE(o.skip);
    auto bad = [&](auto edit) {
        v1::Render r = goodRender();
        edit(r);
        const auto v = toRenderOptions(r, lim);
        EXPECT_TRUE(std::holds_alternative<Invalid>(v));
        if (auto* i = std::get_if<Invalid>(&v)) {
            EXPECT_FALSE(i->message.empty());
        }
    };
    bad([](v1::Render& r) { r.set_projection(0, std::nan("")); });
    bad([](v1::Render& r) { r.set_projection(3, INFINITY); });
    bad([](v1::Render& r) { for (int i = 0; i < 16; ++i) r.set_projection(i, 0); });
    bad([](v1::Render& r) { r.clear_projection(); });
    bad([](v1::Render& r) { r.set_width(0); });
    bad([](v1::Render& r) { r.set_height(257); });
    bad([](v1::Render& r) { r.set_step(0.0001f); });
    bad([](v1::Render& r) { r.set_ert_threshold(-1); });
    bad([](v1::Render& r) { r.set_mode(static_cast<v1::Mode>(4)); });
    bad([](v1::Render& r) { r.set_codec(static_cast<v1::Codec>(3)); });
    bad([](v1::Render& r) { r.set_codec(v1::CODEC_RAW_FLOAT); r.set_quality(20); });
    bad([](v1::Render& r) { for (int i = 0; i < 17; ++i) r.add_clip_planes(); });
    bad([](v1::Render& r) { r.add_clip_planes()->set_b(std::nan("")); });
}

TEST(Validate, TransferFunctions) {
    v1::SetTransferFunction s;
    EXPECT_TRUE(std::holds_alternative<Invalid>(toTransferFunction(s)));
    auto* p = s.add_points();
    p->set_x(0);
    p->set_a(0.5);
    p->set_r(0.25);
    EXPECT_TRUE(std::holds_alternative<TransferFunction>(toTransferFunction(s)));
    auto* q = s.add_points();
    q->set_x(-5);  // unsorted
    EXPECT_TRUE(std::holds_alternative<Invalid>(toTransferFunction(s)));
    EXPECT_TRUE(plausibleId("1.2.840.113619"));
    EXPECT_FALSE(plausibleId(""));
    EXPECT_FALSE(plausibleId(std::string("a\0b", 3)));
    EXPECT_FALSE(plausibleId(std::string(300, 'a')));
}

TEST(PlacementLogic, MostFreeMemoryThenLruEvictionSessionsLast) {
    Placement p({100, 70});
    const auto a = p.place("a", {40, 40});
    ASSERT_TRUE(a);
    EXPECT_EQ(a->device, 0);  // 100 free vs 70
    EXPECT_FALSE(a->resident);
    EXPECT_EQ(p.place("b", {40, 40})->device, 1);  // 60 vs 70
    const auto again = p.place("a", {40, 40});
    EXPECT_TRUE(again->resident);
    EXPECT_EQ(again->device, 0);
    const auto c = p.place("c", {40, 40});  // 60 vs 30
    EXPECT_EQ(c->device, 0);
    EXPECT_TRUE(c->evict.empty());
    // Device 0 holds a (with a session) and c (used more recently); d fits only device 0's budget.
    p.addSessions("a", 1);
    p.touch("c");
    const auto d = p.place("d", {40, 71});
    ASSERT_TRUE(d);
    EXPECT_EQ(d->device, 0);
    ASSERT_EQ(d->evict.size(), 1u);
    EXPECT_EQ(d->evict[0], "c") << "a has a session: c goes first although it is newer";
    EXPECT_EQ(p.deviceOf("c"), -1);
    EXPECT_EQ(p.residents(0), (std::vector<std::string>{"a", "d"}));
    EXPECT_FALSE(p.place("huge", {101, 71}).has_value());
    EXPECT_LE(p.used(0), p.budget(0));
    EXPECT_LE(p.used(1), p.budget(1));
    // Without sessions, strict LRU.
    p.addSessions("a", -1);
    p.touch("a");
    const auto e = p.place("e", {70, 71});
    ASSERT_TRUE(e);
    EXPECT_EQ(e->evict, (std::vector<std::string>{"d", "a"}));
}

TEST(PlacementLogic, AResidentThatGrewPastTheBudgetIsEvictedAtTheNextPlacement) {
    Placement p({100});
    p.place("a", {5});
    p.place("b", {30});
    p.grew("b", 1, 90);  // another device: not where b is
    EXPECT_EQ(p.used(0), 35u);
    p.grew("b", 0, 20);  // smaller than recorded: the larger stays
    EXPECT_EQ(p.used(0), 35u);
    p.grew("gone", 0, 50);
    EXPECT_EQ(p.used(0), 35u);
    p.grew("b", 0, 100);  // b's launch buffers grew: 105 of 100
    EXPECT_EQ(p.used(0), 105u);
    // c needs 4, and the device is 5 over: evicting a (5) would make room for c alone, not for
    // the excess too; b goes as well.
    const auto c = p.place("c", {4});
    ASSERT_TRUE(c);
    EXPECT_EQ(c->evict, (std::vector<std::string>{"a", "b"}));
    EXPECT_EQ(p.used(0), 4u);
    // Within the budget again: the next series evicts nothing.
    p.grew("c", 0, 60);
    const auto d = p.place("d", {40});
    ASSERT_TRUE(d);
    EXPECT_TRUE(d->evict.empty());
    EXPECT_EQ(p.used(0), 100u);
}

TEST(PlacementLogic, DeviceListParsing) {
    const auto d = parseDeviceList("cpu,cuda:0,cuda:12");
    ASSERT_EQ(d.size(), 3u);
    EXPECT_EQ(d[0].kind, DeviceKind::Cpu);
    EXPECT_EQ(d[2].kind, DeviceKind::Cuda);
    EXPECT_EQ(d[2].index, 12);
    EXPECT_THROW(parseDeviceList("gpu"), std::invalid_argument);
    EXPECT_THROW(parseDeviceList("cuda:"), std::invalid_argument);
    EXPECT_THROW(parseDeviceList("cpu,"), std::invalid_argument);
}

TEST(Codecs, RoundTrips) {
    const int w = 37, h = 23;
    std::vector<float> f(std::size_t(w * h * 4));
    std::mt19937 rng(3);
    for (std::size_t i = 0; i < f.size(); i += 4) {
        const float a = float(rng() % 1000) / 999.0f;
        f[i + 3] = a;
        for (int k = 0; k < 3; ++k) f[i + std::size_t(k)] = a * float(rng() % 1000) / 999.0f;
    }
    f[0] = std::nanf("");
    f[1] = 2.0f;
    const auto q = net::quantizeRgba8(f);
    EXPECT_EQ(q[0], 0);
    EXPECT_EQ(q[1], 255);
    const auto png = net::encodePngRgba(q, w, h);
    EXPECT_EQ(net::decodePngRgba(png, w, h), q);
    EXPECT_THROW(net::decodePngRgba(png, w + 1, h), std::runtime_error);
    const auto raw = net::encodeRawFloat(f, 3);
    const auto back = net::decodeRawFloat(raw, f.size());
    EXPECT_EQ(std::memcmp(back.data(), f.data(), f.size() * 4), 0);
    EXPECT_THROW(net::decodeRawFloat(raw, f.size() + 1), std::runtime_error);
    const auto jpg = net::encodeJpeg(q, w, h, 95);
    const auto dj = net::decodeJpeg(jpg, w, h);
    ASSERT_EQ(dj.size(), q.size());
    EXPECT_EQ(dj[3], 255);
    EXPECT_THROW(net::decodeJpeg(std::vector<std::uint8_t>{1, 2, 3}, w, h), std::runtime_error);
}

// JPEG strips (Render.jpeg_strips): 4:4:4 strips decode to exactly the one-JPEG frame; at 4:2:0
// only the two rows at each strip edge differ (the decoder's chroma upsampling reads the
// neighbouring chroma row, which a strip does not have), and the error against the source does not
// grow by more than 0.05 dB of PSNR.
TEST(Codecs, JpegStripsDecodeToTheOneJpegFrame) {
    const int w = 512, h = 300;
    std::vector<std::uint8_t> img(std::size_t(w * h * 4));
    std::mt19937 rng(5);
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
            std::uint8_t* p = &img[std::size_t((y * w + x) * 4)];
            const double v = 0.5 + 0.4 * std::sin(x * 0.05) * std::cos(y * 0.07);
            p[0] = std::uint8_t(255 * v);
            p[1] = std::uint8_t(255 * v * v);
            p[2] = std::uint8_t((x * y) % 200 + int(rng() % 40));
            p[3] = 255;
        }
    ThreadPool pool(3);
    for (const int quality : {85, 95}) {
        SCOPED_TRACE("quality " + std::to_string(quality));
        const auto one = net::decodeJpeg(net::encodeJpeg(img, w, h, quality), w, h);
        const auto strips = net::encodeJpegStrips(img, w, h, quality, 4, &pool);
        EXPECT_EQ(strips.stripRows, (std::vector<std::uint32_t>{80, 80, 80, 60}));
        const auto back = net::decodeJpegStrips(strips.bytes, strips.stripBytes, strips.stripRows, w, h, &pool);
        const auto serial = net::decodeJpegStrips(strips.bytes, strips.stripBytes, strips.stripRows, w, h, nullptr);
        EXPECT_EQ(back, serial);
        ASSERT_EQ(back.size(), one.size());
        double seOne = 0, seStrips = 0;
        for (int y = 0; y < h; ++y) {
            const bool edge = y == 79 || y == 80 || y == 159 || y == 160 || y == 239 || y == 240;
            for (int x = 0; x < w; ++x)
                for (int c = 0; c < 4; ++c) {
                    const std::size_t i = std::size_t((y * w + x) * 4 + c);
                    if (quality >= 90 || !edge) {
                        ASSERT_EQ(back[i], one[i]) << "row " << y << " column " << x;
                    }
                    if (c == 3) continue;
                    seOne += std::pow(double(one[i]) - img[i], 2);
                    seStrips += std::pow(double(back[i]) - img[i], 2);
                }
        }
        EXPECT_LE(10 * std::log10(seStrips / seOne), 0.05);
    }
    // Strips are whole MCU rows, ≥ 64 rows each, at most kMaxJpegStrips.
    EXPECT_EQ(net::jpegStripRows(100, 4, 85), (std::vector<std::uint32_t>{100}));
    EXPECT_EQ(net::jpegStripRows(512, 4, 85), (std::vector<std::uint32_t>{128, 128, 128, 128}));
    EXPECT_EQ(net::jpegStripRows(200, 3, 95), (std::vector<std::uint32_t>{72, 72, 56}));
    EXPECT_EQ(net::jpegStripRows(4096, 1000, 85).size(), std::size_t(net::kMaxJpegStrips));
}

// The strips' layout comes from the other end of the wire: every inconsistency is an error.
TEST(Codecs, JpegStripsRejectABadLayout) {
    const int w = 64, h = 256;
    std::vector<std::uint8_t> img(std::size_t(w * h * 4), 128);
    const auto s = net::encodeJpegStrips(img, w, h, 85, 4, nullptr);
    ASSERT_EQ(s.stripRows.size(), 4u);
    using V = std::vector<std::uint32_t>;
    auto decode = [&](const std::vector<std::uint8_t>& bytes, const V& lengths, const V& rows) {
        return net::decodeJpegStrips(bytes, lengths, rows, w, h, nullptr);
    };
    EXPECT_NO_THROW(decode(s.bytes, s.stripBytes, s.stripRows));
    V longer = s.stripBytes;
    longer[1] += 1;
    EXPECT_THROW(decode(s.bytes, longer, s.stripRows), std::runtime_error);  // lengths ≠ data
    V swapped = s.stripBytes;
    std::swap(swapped[0], swapped[1]);
    swapped[0] += 5;
    swapped[1] -= 5;  // same total, strips cut in the wrong places
    EXPECT_THROW(decode(s.bytes, swapped, s.stripRows), std::runtime_error);
    EXPECT_THROW(decode(s.bytes, s.stripBytes, V{64, 64, 64, 63}), std::runtime_error);  // rows ≠ height
    EXPECT_THROW(decode(s.bytes, s.stripBytes, V{128, 64, 64, 0}), std::runtime_error);  // a strip of no rows
    EXPECT_THROW(decode(s.bytes, s.stripBytes, V{64, 64, 64}), std::runtime_error);  // counts differ
    EXPECT_THROW(decode(s.bytes, V{}, V{}), std::runtime_error);
    EXPECT_THROW(decode(s.bytes, V(100, 1), V(100, 1)), std::runtime_error);  // too many strips
    auto corrupt = s.bytes;
    for (std::size_t i = s.stripBytes[0]; i < s.stripBytes[0] + 20; ++i) corrupt[i] = 0;
    EXPECT_THROW(decode(corrupt, s.stripBytes, s.stripRows), std::runtime_error);
}

}  // namespace
}  // namespace vx::server
