#include "vx/volume/segment_stats.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

namespace vx {

namespace {

std::vector<std::string> splitCsv(const std::string& line) {
    std::vector<std::string> out;
    std::stringstream in(line);
    std::string cell;
    while (std::getline(in, cell, ',')) {
        while (!cell.empty() && (cell.back() == '\r' || cell.back() == ' ')) cell.pop_back();
        while (!cell.empty() && cell.front() == ' ') cell.erase(cell.begin());
        out.push_back(cell);
    }
    return out;
}

}  // namespace

std::vector<SegmentStats> segmentStatistics(const Volume& labelMap) {
    struct Accumulator {
        std::uint64_t voxels = 0;
        std::array<int, 3> lo{0, 0, 0}, hi{0, 0, 0};
        double sx = 0, sy = 0, sz = 0;
    };
    std::map<int, Accumulator> acc;
    const auto& d = labelMap.dims;
    std::visit(
        [&](const auto& voxels) {
            using T = typename std::decay_t<decltype(voxels)>::value_type;
            if constexpr (std::is_same_v<T, std::uint8_t> || std::is_same_v<T, std::uint16_t>) {
                std::size_t i = 0;
                for (int z = 0; z < d[2]; ++z) {
                    for (int y = 0; y < d[1]; ++y) {
                        for (int x = 0; x < d[0]; ++x, ++i) {
                            const int label = voxels[i];
                            if (label == 0) continue;
                            Accumulator& a = acc[label];
                            if (a.voxels == 0) {
                                a.lo = a.hi = {x, y, z};
                            } else {
                                a.lo = {std::min(a.lo[0], x), std::min(a.lo[1], y), std::min(a.lo[2], z)};
                                a.hi = {std::max(a.hi[0], x), std::max(a.hi[1], y), std::max(a.hi[2], z)};
                            }
                            ++a.voxels;
                            a.sx += x;
                            a.sy += y;
                            a.sz += z;
                        }
                    }
                }
            } else {
                throw std::invalid_argument(std::string("A label map must be uint8 or uint16, not ") +
                                            toString(labelMap.type()) + ".");
            }
        },
        labelMap.storage());
    std::vector<SegmentStats> out;
    for (const auto& [label, a] : acc) {
        SegmentStats s;
        s.label = label;
        s.name = "label " + std::to_string(label);
        s.colour = labelColour(label);
        s.voxels = a.voxels;
        s.boxMin = a.lo;
        s.boxMax = a.hi;
        const double n = double(a.voxels);
        s.centroid = Vec3d{a.sx / n, a.sy / n, a.sz / n};
        const Mat4d& m = labelMap.indexToPatient;
        for (int r = 0; r < 3; ++r)
            s.centroidPatient[r] = m.m[r][0] * s.centroid.x + m.m[r][1] * s.centroid.y + m.m[r][2] * s.centroid.z + m.m[r][3];
        out.push_back(s);
    }
    return out;
}

Vec3d labelColour(int label) {
    // Hues a golden-ratio turn apart never repeat and stay far apart for neighbouring labels.
    const double h = std::fmod(0.1 + 0.61803398874989485 * double(label), 1.0) * 6.0;
    const double s = 0.65, v = 0.95;
    const int sector = int(h) % 6;
    const double f = h - std::floor(h);
    const double p = v * (1 - s), q = v * (1 - s * f), t = v * (1 - s * (1 - f));
    switch (sector) {
        case 0: return {v, t, p};
        case 1: return {q, v, p};
        case 2: return {p, v, t};
        case 3: return {p, q, v};
        case 4: return {t, p, v};
        default: return {v, p, q};
    }
}

void applyLabelNames(const std::vector<LabelName>& names, std::vector<SegmentStats>& stats) {
    for (const LabelName& n : names)
        for (SegmentStats& s : stats) {
            if (s.label != n.label) continue;
            if (!n.name.empty()) s.name = n.name;
            if (n.hasColour) s.colour = n.colour;
        }
}

void readLabelNames(const std::filesystem::path& csv, std::vector<SegmentStats>& stats) {
    std::ifstream in(csv);
    if (!in) throw std::invalid_argument(csv.string() + ": cannot open the label table");
    std::string line;
    if (!std::getline(in, line)) throw std::invalid_argument(csv.string() + ": the label table is empty");
    const std::vector<std::string> header = splitCsv(line);
    auto column = [&](const char* name) {
        const auto it = std::find(header.begin(), header.end(), name);
        return it == header.end() ? -1 : int(it - header.begin());
    };
    const int labelCol = column("label"), nameCol = column("name");
    const int rCol = column("r"), gCol = column("g"), bCol = column("b");
    if (labelCol < 0 || nameCol < 0)
        throw std::invalid_argument(csv.string() + ": the header must name the columns label and name");
    const bool colours = rCol >= 0 && gCol >= 0 && bCol >= 0;
    int lineNo = 1;
    while (std::getline(in, line)) {
        ++lineNo;
        if (line.empty() || line == "\r") continue;
        const std::vector<std::string> cells = splitCsv(line);
        const int need = std::max({labelCol, nameCol, colours ? std::max({rCol, gCol, bCol}) : 0});
        if (int(cells.size()) <= need)
            throw std::invalid_argument(csv.string() + ":" + std::to_string(lineNo) + ": too few columns");
        int label = 0;
        std::array<double, 3> rgb{0, 0, 0};
        try {
            std::size_t used = 0;
            label = std::stoi(cells[std::size_t(labelCol)], &used);
            if (used != cells[std::size_t(labelCol)].size()) throw std::invalid_argument("label");
            if (colours) {
                const int cols[3] = {rCol, gCol, bCol};
                for (int c = 0; c < 3; ++c) rgb[std::size_t(c)] = std::stod(cells[std::size_t(cols[c])]);
            }
        } catch (const std::exception&) {
            throw std::invalid_argument(csv.string() + ":" + std::to_string(lineNo) + ": not a number where one belongs");
        }
        for (SegmentStats& s : stats) {
            if (s.label != label) continue;
            s.name = cells[std::size_t(nameCol)];
            if (colours) {
                const double scale = std::max({rgb[0], rgb[1], rgb[2]}) > 1.0 ? 1.0 / 255.0 : 1.0;
                s.colour = Vec3d{std::clamp(rgb[0] * scale, 0.0, 1.0), std::clamp(rgb[1] * scale, 0.0, 1.0),
                                 std::clamp(rgb[2] * scale, 0.0, 1.0)};
            }
        }
    }
}

}  // namespace vx
