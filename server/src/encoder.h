#pragma once
// The encoder pool (DESIGN.md §5): each encoder thread takes rendered frames from its PULL socket and
// turns them into replies: JPEG for interactive frames, PNG for lossless stills, zstd float32 for
// raw frames.
#include <string>

#include <zmq.hpp>

namespace vx::server {

/// Runs one encoder until the context terminates. Binds `inEndpoint`, pushes Events to
/// `eventEndpoint`. `bound` is called once the PULL socket is bound.
void runEncoder(zmq::context_t& ctx, const std::string& inEndpoint, const std::string& eventEndpoint,
                int stripThreads);

}  // namespace vx::server
