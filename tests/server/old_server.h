#pragma once
// A server of an older protocol minor version on a bare ROUTER socket, for the tests that the client
// library sends it nothing it would not understand: it answers Hello with its version, any other
// request with a Pong, and counts what it got.
#include <atomic>
#include <chrono>
#include <string>
#include <thread>
#include <vector>

#include <zmq.hpp>

#include "voxcast.pb.h"

namespace vx::test {

struct OldServer {
    zmq::context_t ctx{1};
    zmq::socket_t sock{ctx, zmq::socket_type::router};
    std::string endpoint;
    int minor = 1;
    std::atomic<int> renders{0};
    std::atomic<int> requests{0};  ///< everything but Hello
    std::atomic<bool> stop{false};
    std::thread thread;
    explicit OldServer(int minorVersion = 1) : minor(minorVersion) {
        sock.set(zmq::sockopt::linger, 0);
        sock.bind("tcp://127.0.0.1:*");
        endpoint = sock.get(zmq::sockopt::last_endpoint);
        thread = std::thread([this] { serve(); });
    }
    ~OldServer() {
        stop = true;
        thread.join();
    }
    OldServer(const OldServer&) = delete;
    OldServer& operator=(const OldServer&) = delete;
    void serve() {
        while (!stop) {
            zmq::pollitem_t item{sock.handle(), 0, ZMQ_POLLIN, 0};
            if (zmq::poll(&item, 1, std::chrono::milliseconds(50)) <= 0) continue;
            std::vector<zmq::message_t> frames;
            do {
                frames.emplace_back();
                (void)sock.recv(frames.back(), zmq::recv_flags::none);
            } while (frames.back().more());
            if (frames.size() != 3) continue;
            voxcast::v1::Request req;
            if (!req.ParseFromArray(frames[2].data(), int(frames[2].size()))) continue;
            voxcast::v1::Reply reply;
            reply.set_request_id(req.request_id());
            if (req.has_hello()) {
                reply.mutable_hello()->set_major(1);
                reply.mutable_hello()->set_minor(std::uint32_t(minor));
            } else {
                ++requests;
                if (req.has_render()) ++renders;
                reply.mutable_pong();
            }
            const std::uint8_t header[6] = {'V', 'X', 'C', 'P', 1, std::uint8_t(minor)};
            const std::string body = reply.SerializeAsString();
            sock.send(frames[0], zmq::send_flags::sndmore);
            sock.send(zmq::buffer(header, 6), zmq::send_flags::sndmore);
            sock.send(zmq::buffer(body), zmq::send_flags::none);
        }
    }
};

}  // namespace vx::test
