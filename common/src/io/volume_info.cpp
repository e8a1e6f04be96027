#include "vx/io/volume_info.h"

namespace vx {

nlohmann::json volumeInfoJson(const Volume& v) {
    nlohmann::json m = nlohmann::json::array();
    for (int r = 0; r < 4; ++r)
        for (int c = 0; c < 4; ++c) m.push_back(v.indexToPatient.m[r][c]);
    const auto range = v.valueRange();
    return {{"dims", {v.dims[0], v.dims[1], v.dims[2]}},
            {"spacing", {v.spacing.x, v.spacing.y, v.spacing.z}},
            {"indexToPatient", m},
            {"valueRange", {range[0], range[1]}},
            {"scalarType", toString(v.type())},
            {"modality", v.modality},
            {"seriesInstanceUid", v.seriesInstanceUid},
            {"id", v.id},
            {"description", v.description}};
}

}  // namespace vx
