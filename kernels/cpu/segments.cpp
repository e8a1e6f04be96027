#include "vx/kernels/segments.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

#include "vx/kernels/cpu_renderer.h"

namespace vx {

namespace {

constexpr int kRangeBins = 256;  // as the CPU backend's range table of the frame TF

void setBit(LabelMask& m, int i) { m[std::size_t(i >> 6)] |= std::uint64_t(1) << (i & 63); }

template <class T>
void collectLabels(const std::vector<T>& voxels, std::vector<int>& labels) {
    std::vector<bool> seen(std::size_t(1) << (8 * sizeof(T)), false);
    for (T v : voxels) seen[std::size_t(v)] = true;
    labels.assign(1, 0);
    for (std::size_t l = 1; l < seen.size(); ++l)
        if (seen[l]) labels.push_back(int(l));
}

}  // namespace

SegmentLabels::SegmentLabels(const Volume& labelMap) : mDims(labelMap.dims) {
    std::visit(
        [&](const auto& voxels) {
            using T = typename std::decay_t<decltype(voxels)>::value_type;
            if constexpr (std::is_same_v<T, std::uint8_t> || std::is_same_v<T, std::uint16_t>) {
                collectLabels(voxels, mLabels);
                if (int(mLabels.size()) > kMaxSegments)
                    throw std::invalid_argument("The label map holds " + std::to_string(mLabels.size() - 1) +
                                                " labels besides 0; at most " + std::to_string(kMaxSegments - 1) +
                                                " are supported.");
                std::vector<std::uint8_t> indexOfLabel(std::size_t(1) << (8 * sizeof(T)), 0);
                for (std::size_t i = 0; i < mLabels.size(); ++i)
                    indexOfLabel[std::size_t(mLabels[i])] = std::uint8_t(i);
                mIndices.resize(voxels.size());
                for (std::size_t i = 0; i < voxels.size(); ++i) mIndices[i] = indexOfLabel[std::size_t(voxels[i])];
            } else {
                throw std::invalid_argument(std::string("A label map must be uint8 or uint16, not ") +
                                            toString(labelMap.type()) + ".");
            }
        },
        labelMap.storage());
}

int SegmentLabels::indexOf(int label) const {
    const auto it = std::lower_bound(mLabels.begin(), mLabels.end(), label);
    return it != mLabels.end() && *it == label ? int(it - mLabels.begin()) : -1;
}

std::vector<LabelMask> SegmentLabels::brickMasks(int b, std::array<int, 3> nb) const {
    const std::size_t count = static_cast<std::size_t>(nb[0]) * nb[1] * nb[2];
    std::vector<LabelMask> masks(count, LabelMask{0, 0, 0, 0});
    const int nx = mDims[0], ny = mDims[1], nz = mDims[2];
    for (int bz = 0; bz < nb[2]; ++bz) {
        // Brick k covers [k·B, (k+1)·B]; its apron adds one voxel on each side (as SkipPyramid).
        const int z0 = std::max(0, bz * b - 1), z1 = std::min(nz - 1, (bz + 1) * b + 1);
        for (int by = 0; by < nb[1]; ++by) {
            const int y0 = std::max(0, by * b - 1), y1 = std::min(ny - 1, (by + 1) * b + 1);
            for (int bx = 0; bx < nb[0]; ++bx) {
                const int x0 = std::max(0, bx * b - 1), x1 = std::min(nx - 1, (bx + 1) * b + 1);
                LabelMask& m = masks[std::size_t((bz * nb[1] + by) * nb[0] + bx)];
                for (int z = z0; z <= z1; ++z) {
                    for (int y = y0; y <= y1; ++y) {
                        const std::uint8_t* row = mIndices.data() + (std::size_t(z) * ny + y) * nx;
                        for (int x = x0; x <= x1; ++x) setBit(m, row[x]);
                    }
                }
            }
        }
    }
    return masks;
}

bool SegmentTables::update(const SegmentLabels& labels, const TransferFunction& tf, const RenderOptions& o,
                           std::array<double, 2> volumeRange) {
    std::vector<TransferFunction> tfs{tf};
    std::vector<int> tableOfIndex(labels.labels().size(), 0);
    std::vector<bool> given(labels.labels().size(), false);
    for (const SegmentTf& s : o.segmentTfs) {
        const int index = labels.indexOf(s.label);
        if (index < 0)
            throw std::invalid_argument("A segment TF names label " + std::to_string(s.label) +
                                        ", which the label map does not hold.");
        if (given[std::size_t(index)])
            throw std::invalid_argument("Label " + std::to_string(s.label) + " has two segment TFs.");
        if (s.tf.unitDistance() != tf.unitDistance())
            throw std::invalid_argument("The TF of label " + std::to_string(s.label) + " has unitDistance " +
                                        std::to_string(s.tf.unitDistance()) + " mm, the frame's TF " +
                                        std::to_string(tf.unitDistance()) + " mm; segment TFs must share it.");
        given[std::size_t(index)] = true;
        const auto it = std::find(tfs.begin(), tfs.end(), s.tf);
        tableOfIndex[std::size_t(index)] = int(it - tfs.begin());
        if (it == tfs.end()) tfs.push_back(s.tf);
    }
    for (int label : o.hiddenLabels) {
        if (labels.indexOf(label) < 0)
            throw std::invalid_argument("Hidden label " + std::to_string(label) +
                                        " is not in the label map.");
    }
    mTableOfIndex = tableOfIndex;
    const int n2 = o.preintegrate ? o.lut2DSize : 0;
    if (tfs == mTfs && mLut1DSize == o.lut1DSize && mLut2DSize == n2 && mVolumeRange == volumeRange) return false;

    // One value range for every table (they share lo, scale and n, frame_params.h): every TF's
    // keypoints and the volume's values, so no pre-integrated segment is cut short by clamping.
    double lo = volumeRange[0], hi = volumeRange[1];
    for (const TransferFunction& t : tfs) {
        lo = std::min(lo, t.xMin());
        hi = std::max(hi, t.xMax());
    }
    mLuts.clear();
    mRanges.clear();
    mEntries1D.clear();
    mEntries2D.clear();
    for (const TransferFunction& t : tfs) {
        mLuts.push_back(buildLut1D(t, lo, hi, o.lut1DSize));
        mRanges.emplace_back(mLuts.back(), kRangeBins);
        mEntries1D.insert(mEntries1D.end(), mLuts.back().rgba.begin(), mLuts.back().rgba.end());
        if (n2 > 0) {
            const TfLut2D t2 = buildLut2D(t, mLuts.back().lo, mLuts.back().hi, n2);
            mEntries2D.insert(mEntries2D.end(), t2.rgba.begin(), t2.rgba.end());
        }
    }
    mLo = mLuts.front().lo;
    mHi = mLuts.front().hi;
    mUnitDistance = float(tf.unitDistance());
    mTfs = std::move(tfs);
    mLut1DSize = o.lut1DSize;
    mLut2DSize = n2;
    mVolumeRange = volumeRange;
    ++mVersion;
    return true;
}

std::array<std::int16_t, kMaxSegments> SegmentTables::segmentTables(const SegmentLabels& labels,
                                                                    const RenderOptions& o) const {
    std::array<std::int16_t, kMaxSegments> table;
    table.fill(-1);
    for (std::size_t i = 0; i < mTableOfIndex.size(); ++i) table[i] = std::int16_t(mTableOfIndex[i]);
    for (int label : o.hiddenLabels) {
        const int index = labels.indexOf(label);
        if (index >= 0) table[std::size_t(index)] = -1;
    }
    return table;
}

TfLut1DView SegmentTables::view1D(const Vec4f* rgba) const {
    TfLut1DView v;
    v.rgba = rgba;
    v.n = mLut1DSize;
    v.lo = mLo;
    v.scale = double(v.n - 1) / (mHi - mLo);
    v.unitDistance = mUnitDistance;
    return v;
}

TfLut2DView SegmentTables::view2D(const Vec4f* rgba) const {
    TfLut2DView v;
    v.rgba = rgba;
    v.n = mLut2DSize;
    v.lo = mLo;
    v.scale = mLut2DSize > 1 ? double(v.n - 1) / (mHi - mLo) : 0.0;
    v.unitDistance = mUnitDistance;
    return v;
}

double SegmentTables::widen(bool preintegrate) const {
    return preintegrate && mLut2DSize > 1 ? (mHi - mLo) / double(mLut2DSize - 1) : 0.0;
}

void SegmentTables::classify(const float* minMax, const std::vector<LabelMask>& masks,
                             const std::array<std::int16_t, kMaxSegments>& table, float theta, double widen,
                             std::vector<std::uint8_t>& occupancy, std::vector<float>& minOpacity) const {
    const std::size_t n = masks.size();
    occupancy.resize(n);
    minOpacity.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
        const double lo = double(minMax[2 * i]) - widen;
        const double hi = double(minMax[2 * i + 1]) + widen;
        double maxAlpha = 0.0, minAlpha = 1.0;
        for (int w = 0; w < 4; ++w) {
            for (std::uint64_t bits = masks[i][std::size_t(w)]; bits != 0; bits &= bits - 1) {
                const int index = w * 64 + __builtin_ctzll(bits);
                const int t = table[std::size_t(index)];
                if (t < 0) {  // hidden: empty
                    minAlpha = 0.0;
                    continue;
                }
                const TransferFunction& tf = mTfs[std::size_t(t)];
                const TfRangeTable& range = mRanges[std::size_t(t)];
                maxAlpha = std::max(maxAlpha, std::max(double(range.maxOpacity(lo, hi)), tf.maxOpacity(lo, hi)));
                minAlpha = std::min(minAlpha, std::min(double(range.minOpacity(lo, hi)), tf.minOpacity(lo, hi)));
            }
        }
        const bool transparent = maxAlpha < double(theta);
        occupancy[i] = transparent ? kBrickTransparent : kBrickVisible;
        minOpacity[i] = transparent ? std::nextafter(float(maxAlpha), 1.0f) : float(minAlpha);
    }
}

}  // namespace vx
