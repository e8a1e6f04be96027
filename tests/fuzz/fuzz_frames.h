#pragma once
// The fuzz input format: a sequence of frames, each a little-endian u16 length then its bytes; the
// bytes after the last complete frame form one more frame. Shared by the fuzz target and the seed
// writer so the corpus always matches the target.
#include <cstddef>
#include <cstdint>
#include <span>
#include <vector>

namespace vx::fuzz {

inline std::vector<std::span<const std::uint8_t>> splitFrames(const std::uint8_t* data, std::size_t size) {
    std::vector<std::span<const std::uint8_t>> frames;
    std::size_t pos = 0;
    while (size - pos >= 2 && frames.size() < 16) {
        const std::size_t n = std::size_t(data[pos]) | (std::size_t(data[pos + 1]) << 8);
        pos += 2;
        if (n > size - pos) break;
        frames.emplace_back(data + pos, n);
        pos += n;
    }
    if (pos < size) frames.emplace_back(data + pos, size - pos);
    return frames;
}

inline std::vector<std::uint8_t> joinFrames(const std::vector<std::vector<std::uint8_t>>& frames) {
    std::vector<std::uint8_t> out;
    for (const auto& f : frames) {
        out.push_back(std::uint8_t(f.size() & 0xff));
        out.push_back(std::uint8_t(f.size() >> 8));
        out.insert(out.end(), f.begin(), f.end());
    }
    return out;
}

}  // namespace vx::fuzz
