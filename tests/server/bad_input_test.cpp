// Bad input of every kind (DESIGN.md §5 "Bad input"): each gets an Error reply with its code (or is
// dropped when it cannot be answered), and a well-behaved client is served throughout.
#include <random>

#include "server_test_util.h"
#include "voxcast.pb.h"
#include "vx/net/protocol.h"
#include "wire.h"

namespace vx::test {
namespace {

namespace v1 = voxcast::v1;
using Frames = std::vector<std::vector<std::uint8_t>>;

std::vector<std::uint8_t> bytesOf(const std::string& s) { return {s.begin(), s.end()}; }

class BadInput : public ::testing::Test {
protected:
    void SetUp() override {
        data = std::make_unique<TempDir>("srv-bad");
        writeBallVolume(data->path / "ball.nrrd", {32, 32, 24}, 0);
        server::ServerConfig cfg;
        cfg.dataDir = data->path;
        cfg.devices = {server::DeviceSpec{}};
        cfg.maxImageSide = 512;
        ts = std::make_unique<TestServer>(cfg);
        good = std::make_unique<net::Client>(ts->clientOptions("good"));
        id = good->listSeries().at(0).id;
        meta = good->openVolume(id);
        goodServed();
        // The attacker has a session of its own (for body-level errors) on another socket.
        attacker = std::make_unique<net::Client>(ts->clientOptions("attacker"));
    }

    void goodServed() {
        net::RenderRequest q = viewRequest(meta, 16, 16);
        const net::RenderResult r = good->render(q);
        ASSERT_FALSE(r.superseded);
        ASSERT_EQ(r.rgba8.size(), 16u * 16u * 4u);
    }

    /// Sends raw frames from the attacker; returns the decoded reply (or fails the test).
    v1::Reply send(const Frames& frames) {
        const Frames reply = attacker->exchangeRaw(frames, 60000);
        EXPECT_FALSE(reply.empty()) << "no reply";
        std::vector<wire::Bytes> spans;
        for (const auto& f : reply) spans.emplace_back(f.data(), f.size());
        const wire::DecodedReply d = wire::decodeReply(spans);
        EXPECT_TRUE(d.ok) << d.message;
        return d.reply;
    }

    v1::Reply sendRequest(v1::Request req) {
        if (req.request_id() == 0) req.set_request_id(4242);
        return send({wire::headerBytes(), bytesOf(req.SerializeAsString())});
    }

    void expectError(const v1::Reply& r, v1::ErrorCode code) {
        ASSERT_TRUE(r.has_error()) << r.DebugString();
        EXPECT_EQ(wire::errorName(r.error().code()), wire::errorName(code)) << r.error().message();
        EXPECT_FALSE(r.error().message().empty());
        goodServed();
    }

    v1::Request renderRequest() {
        v1::Request req;
        v1::Render& r = *req.mutable_render();
        r.set_series_id(id);
        const auto q = viewRequest(meta, 16, 16);
        for (int i = 0; i < 16; ++i) r.add_projection(q.projection.m[i / 4][i % 4]);
        r.set_width(16);
        r.set_height(16);
        return req;
    }

    /// The attacker with a session and the series open.
    void attackerSession() {
        attacker->openVolume(id);
    }

    std::unique_ptr<TempDir> data;
    std::unique_ptr<TestServer> ts;
    std::unique_ptr<net::Client> good, attacker;
    std::string id;
    net::VolumeMeta meta;
};

TEST_F(BadInput, RandomBytes) {
    std::mt19937 rng(6);
    for (int i = 0; i < 20; ++i) {
        Frames frames(std::size_t(1 + rng() % 4));
        for (auto& f : frames) {
            f.resize(rng() % 200);
            for (auto& b : f) b = std::uint8_t(rng());
        }
        const v1::Reply r = send(frames);
        ASSERT_TRUE(r.has_error());
    }
    goodServed();
}

TEST_F(BadInput, TruncatedHeader) {
    expectError(send({{'V', 'X', 'C'}, {1, 2, 3}}), v1::ERROR_BAD_HEADER);
}

TEST_F(BadInput, AnotherMajorVersion) {
    auto h = wire::headerBytes();
    h[4] = 2;
    h[5] = 0;  // version 2.0, whatever this build's minor
    const v1::Reply r = send({h, {}});
    expectError(r, v1::ERROR_VERSION);
    EXPECT_NE(r.error().message().find("2.0"), std::string::npos);
}

TEST_F(BadInput, WrongFrameCount) {
    expectError(send({wire::headerBytes()}), v1::ERROR_FRAMES);
    v1::Request ping;
    ping.mutable_ping();
    const auto body = bytesOf(ping.SerializeAsString());
    expectError(send({wire::headerBytes(), body, body}), v1::ERROR_FRAMES);
    Frames many(40, wire::headerBytes());
    expectError(send(many), v1::ERROR_FRAMES);
}

TEST_F(BadInput, TruncatedBody) {
    attackerSession();
    v1::Request req = renderRequest();
    req.set_request_id(9);
    std::string body = req.SerializeAsString();
    body.resize(body.size() / 2);
    expectError(send({wire::headerBytes(), bytesOf(body)}), v1::ERROR_BAD_MESSAGE);
}

TEST_F(BadInput, OversizedBodyFrame) {
    // Above the body limit but under the socket's message limit: answered.
    expectError(send({wire::headerBytes(), std::vector<std::uint8_t>(net::kMaxRequestBodyBytes + 10, 0x08)}),
                v1::ERROR_TOO_LARGE);
}

TEST_F(BadInput, OversizedMessageIsDroppedWithTheConnection) {
    // Above ZMQ_MAXMSGSIZE: libzmq drops the connection; nothing can be answered.
    const Frames reply = attacker->exchangeRaw(
        {wire::headerBytes(), std::vector<std::uint8_t>(std::size_t(net::kMaxMessageBytes) + 1024, 1)}, 1500);
    EXPECT_TRUE(reply.empty());
    goodServed();
}

TEST_F(BadInput, EmptyRequest) {
    expectError(send({wire::headerBytes(), {}}), v1::ERROR_BAD_MESSAGE);
}

TEST_F(BadInput, RequestBeforeHello) {
    expectError(sendRequest(renderRequest()), v1::ERROR_NO_SESSION);
}

TEST_F(BadInput, NanMatrix) {
    attackerSession();
    v1::Request req = renderRequest();
    req.mutable_render()->set_projection(5, std::nan(""));
    expectError(sendRequest(req), v1::ERROR_INVALID_ARGUMENT);
}

TEST_F(BadInput, SingularAndShortMatrices) {
    attackerSession();
    v1::Request req = renderRequest();
    for (int i = 0; i < 16; ++i) req.mutable_render()->set_projection(i, 1.0);
    expectError(sendRequest(req), v1::ERROR_INVALID_ARGUMENT);
    req = renderRequest();
    req.mutable_render()->mutable_projection()->RemoveLast();
    expectError(sendRequest(req), v1::ERROR_INVALID_ARGUMENT);
}

TEST_F(BadInput, AbsurdSizes) {
    attackerSession();
    for (auto [w, h] : {std::pair<std::uint32_t, std::uint32_t>{0, 16}, {16, 0}, {513, 16}, {100000, 100000},
                        {4294967295u, 4294967295u}}) {
        v1::Request req = renderRequest();
        req.mutable_render()->set_width(w);
        req.mutable_render()->set_height(h);
        expectError(sendRequest(req), v1::ERROR_INVALID_ARGUMENT);
    }
}

TEST_F(BadInput, BadSamplingAndCodecFields) {
    attackerSession();
    auto with = [&](auto edit) {
        v1::Request req = renderRequest();
        edit(*req.mutable_render());
        expectError(sendRequest(req), v1::ERROR_INVALID_ARGUMENT);
    };
    with([](v1::Render& r) { r.set_step(-1); });
    with([](v1::Render& r) { r.set_step(std::nanf("")); });
    with([](v1::Render& r) { r.set_step(1e-6f); });
    with([](v1::Render& r) { r.set_ert_threshold(2); });
    with([](v1::Render& r) { r.set_mode(static_cast<v1::Mode>(77)); });
    with([](v1::Render& r) { r.set_codec(static_cast<v1::Codec>(99)); });
    with([](v1::Render& r) { r.set_quality(500); });
}

TEST_F(BadInput, ClipPlanes) {
    attackerSession();
    v1::Request req = renderRequest();
    for (int i = 0; i < 17; ++i) req.mutable_render()->add_clip_planes()->set_a(1);
    expectError(sendRequest(req), v1::ERROR_INVALID_ARGUMENT);
    req = renderRequest();
    req.mutable_render()->add_clip_planes()->set_d(std::numeric_limits<double>::infinity());
    expectError(sendRequest(req), v1::ERROR_INVALID_ARGUMENT);
}

TEST_F(BadInput, UnknownIds) {
    attackerSession();
    v1::Request open;
    open.mutable_open_volume()->set_series_id("1.2.3.does.not.exist");
    expectError(sendRequest(open), v1::ERROR_UNKNOWN_SERIES);
    open.mutable_open_volume()->set_series_id("../../etc/passwd");
    expectError(sendRequest(open), v1::ERROR_UNKNOWN_SERIES);
    open.mutable_open_volume()->set_series_id(std::string(10000, 'x'));
    expectError(sendRequest(open), v1::ERROR_UNKNOWN_SERIES);
    v1::Request req = renderRequest();
    req.mutable_render()->set_tf_id(99);
    expectError(sendRequest(req), v1::ERROR_UNKNOWN_TF);
    req = renderRequest();
    req.mutable_render()->set_series_id("nrrd:0000000000000000");
    expectError(sendRequest(req), v1::ERROR_NOT_OPEN);
}

TEST_F(BadInput, RenderOfASeriesNotOpened) {
    attacker->hello();
    expectError(sendRequest(renderRequest()), v1::ERROR_NOT_OPEN);
}

TEST_F(BadInput, BadTransferFunctions) {
    attackerSession();
    auto tf = [&](std::vector<std::array<double, 5>> pts) {
        v1::Request req;
        auto& s = *req.mutable_set_transfer_function();
        s.set_tf_id(3);
        for (const auto& p : pts) {
            auto* q = s.add_points();
            q->set_x(p[0]);
            q->set_a(p[1]);
            q->set_r(p[2]);
            q->set_g(p[3]);
            q->set_b(p[4]);
        }
        return req;
    };
    expectError(sendRequest(tf({})), v1::ERROR_INVALID_ARGUMENT);                                // no points
    expectError(sendRequest(tf({{100, 0.5, 0, 0, 0}, {0, 0.5, 0, 0, 0}})), v1::ERROR_INVALID_ARGUMENT);  // unsorted
    expectError(sendRequest(tf({{0, 0.2, 0.5, 0, 0}})), v1::ERROR_INVALID_ARGUMENT);             // r > a
    expectError(sendRequest(tf({{std::nan(""), 0.2, 0, 0, 0}})), v1::ERROR_INVALID_ARGUMENT);    // NaN
    expectError(sendRequest(tf({{0, 1.5, 0, 0, 0}})), v1::ERROR_INVALID_ARGUMENT);               // a > 1
    std::vector<std::array<double, 5>> many(std::size_t(net::kMaxTfPoints) + 1);
    for (std::size_t i = 0; i < many.size(); ++i) many[i] = {double(i), 0, 0, 0, 0};
    expectError(sendRequest(tf(many)), v1::ERROR_INVALID_ARGUMENT);
    // A good one is stored and usable.
    const v1::Reply ok = sendRequest(tf({{-1000, 0, 0, 0, 0}, {2000, 0.5, 0.5, 0.4, 0.3}}));
    ASSERT_TRUE(ok.has_tf_stored()) << ok.DebugString();
    v1::Request req = renderRequest();
    req.mutable_render()->set_tf_id(3);
    const Frames reply = attacker->exchangeRaw({wire::headerBytes(), bytesOf(req.SerializeAsString())}, 60000);
    ASSERT_EQ(reply.size(), 3u) << "a Frame reply carries the image in frame 2";
}

TEST_F(BadInput, TooManyStoredTransferFunctions) {
    attackerSession();
    v1::Reply last;
    for (int i = 0; i <= net::kMaxTfsPerSession; ++i) {
        v1::Request req;
        auto& s = *req.mutable_set_transfer_function();
        s.set_tf_id(std::uint32_t(100 + i));
        auto* p = s.add_points();
        p->set_a(0.1);
        last = sendRequest(req);
    }
    expectError(last, v1::ERROR_LIMIT);
}

TEST_F(BadInput, ErrorsAreCountedAndTheServerKeepsItsState) {
    for (int i = 0; i < 5; ++i) send({{1, 2, 3}});
    const auto st = good->stats();
    EXPECT_GE(st["errors"].get<int>(), 5);
    EXPECT_EQ(st["seriesSessions"][id], 1);
    goodServed();
}

}  // namespace
}  // namespace vx::test
