#include "vx/volume/phantom.h"

#include <algorithm>
#include <cmath>
#include <random>

namespace vx {
namespace {

// Hounsfield units of the tissues, typical clinical values.
constexpr double kAir = -1000, kLung = -850, kFat = -100, kSoft = 40, kLiver = 60, kKidney = 30;
constexpr double kContrast = 300, kCancellous = 250, kCortical = 1200, kCouch = -300;

double sq(double v) { return v * v; }

}  // namespace

Volume makeCtPhantom(const PhantomOptions& o) {
    Volume vol(o.dims, ScalarType::Int16);
    const int w = o.dims[0], h = o.dims[1], d = o.dims[2];
    const Vec3d s = o.spacingMm;
    // Axial, head first supine: x → patient left, y → posterior, z → superior; centred on 0.
    vol.indexToPatient = Mat4d::identity();
    for (int i = 0; i < 3; ++i) vol.indexToPatient.m[i][i] = s[i];
    vol.indexToPatient.m[0][3] = -0.5 * (w - 1) * s.x;
    vol.indexToPatient.m[1][3] = -0.5 * (h - 1) * s.y;
    vol.indexToPatient.m[2][3] = -0.5 * (d - 1) * s.z;
    vol.spacing = s;
    vol.modality = "CT";
    vol.description = "Voxcast CT phantom";

    const double hx = 0.5 * (w - 1) * s.x, hy = 0.5 * (h - 1) * s.y, hz = 0.5 * (d - 1) * s.z;
    const double bodyA = 0.80 * hx, bodyB = 0.62 * hy;  // body ellipse semi-axes, mm
    auto& v = vol.voxels<std::int16_t>();
    std::mt19937 rng(o.seed);
    std::normal_distribution<double> noise(0.0, o.noiseSigmaHu);
    for (int z = 0; z < d; ++z) {
        const double pz = z * s.z - hz;        // mm, superior positive
        const double t = (pz + hz) / (2 * hz);  // 0 inferior … 1 superior
        for (int y = 0; y < h; ++y) {
            const double py = y * s.y - hy;  // posterior positive
            for (int x = 0; x < w; ++x) {
                const double px = x * s.x - hx;  // patient left positive
                double hu = kAir;
                const double body = sq(px / bodyA) + sq((py + 0.05 * hy) / bodyB);
                const double couchTop = 0.05 * hy + bodyB + 6.0;
                if (py > couchTop && py < couchTop + 12.0 && std::abs(px) < 0.95 * hx) hu = kCouch;
                if (body <= 1.0) {
                    const double inner = sq(px / (bodyA - 15)) + sq((py + 0.05 * hy) / (bodyB - 15));
                    hu = inner <= 1.0 ? kSoft : kFat;
                    // Lungs in the superior third, either side of the midline.
                    if (t > 0.62) {
                        for (double side : {-1.0, 1.0}) {
                            const double lung = sq((px - side * 0.42 * bodyA) / (0.32 * bodyA)) +
                                                sq((py + 0.1 * bodyB) / (0.62 * bodyB)) +
                                                sq((t - 0.9) / 0.3);
                            if (lung <= 1.0) hu = kLung;
                        }
                    }
                    // Liver (patient right = negative x), kidneys either side of the spine.
                    if (sq((px + 0.38 * bodyA) / (0.36 * bodyA)) + sq((py + 0.05 * bodyB) / (0.5 * bodyB)) +
                            sq((t - 0.52) / 0.14) <= 1.0)
                        hu = kLiver;
                    for (double side : {-1.0, 1.0})
                        if (sq((px - side * 0.36 * bodyA) / (0.1 * bodyA)) + sq((py - 0.45 * bodyB) / (0.16 * bodyB)) +
                                sq((t - 0.38) / 0.1) <= 1.0)
                            hu = kKidney;
                    // Aorta (contrast) left of the spine, with a renal branch to each kidney.
                    if (sq(px - 0.06 * bodyA) + sq(py - 0.3 * bodyB) <= sq(11.0)) hu = kContrast;
                    if (std::abs(pz - (0.38 * 2 * hz - hz)) < 3.5 && std::abs(py - 0.38 * bodyB) < 3.5 &&
                        std::abs(px) < 0.3 * bodyA)
                        hu = kContrast;
                    // Spine: a vertebral body (cancellous with a cortical shell) every 30 mm.
                    const double vy = py - 0.62 * bodyB;
                    const double r = std::sqrt(sq(px) + sq(vy));
                    const double phase = std::fmod(pz + 1000.0, 30.0);
                    if (phase < 25.0 && r <= 16.0) hu = r > 13.0 ? kCortical : kCancellous;
                    // Ribs: thin bone arcs in the superior half, every 25 mm.
                    if (t > 0.5 && std::fmod(pz + 1000.0, 25.0) < 7.0 && inner > 0.72 && inner <= 0.86 && py < 0.5 * bodyB)
                        hu = kCortical;
                }
                if (hu > kAir) hu += noise(rng);
                v[(static_cast<std::size_t>(z) * h + y) * w + x] =
                    static_cast<std::int16_t>(std::clamp(std::round(hu), -1024.0, 3071.0));
            }
        }
    }
    vol.invalidateRange();
    vol.id = "phantom:" + std::to_string(w) + "x" + std::to_string(h) + "x" + std::to_string(d) + "-" +
             std::to_string(o.seed);
    return vol;
}

}  // namespace vx
