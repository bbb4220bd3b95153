#include "summary.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace vsi {

void summariseResiduals(const std::vector<vsi_residual> &res, vsi_summary &s) {
    const double none = std::numeric_limits<double>::quiet_NaN(); // no data
    double maxPhi = 0, sumAngle = 0, maxAngle = 0;
    int points = 0, hit = 0, rays = 0;
    for (const vsi_residual &r : res) {
        if (r.kind == VSI_POINT) {
            ++points;
            maxPhi = std::max(maxPhi, std::fabs(r.phi_voxels));
        } else {
            ++rays;
            if (r.hit) {
                ++hit;
                sumAngle += r.angle_deg;
                maxAngle = std::max(maxAngle, r.angle_deg);
            }
        }
    }
    s.max_point_residual_voxels = points ? maxPhi : none;
    s.mean_angle_deg = hit ? sumAngle / hit : none;
    s.max_angle_deg = hit ? maxAngle : none;
    s.rays_hit = hit;
    s.rays_total = rays;
}

bool zeroSetOpen(const openvdb::FloatGrid &phi, const nb::CoordBBox &interior) {
    const double h = phi.voxelSize()[0];
    for (auto it = phi.tree().cbeginValueOn(); it; ++it) {
        if (std::fabs(*it) >= h) continue;
        const nb::Coord p = it.getCoord();
        for (int a = 0; a < 3; ++a)
            if (p[a] <= interior.min()[a] + 1 || p[a] >= interior.max()[a] - 1) return true;
    }
    return false;
}

double enclosedVolume(const openvdb::FloatGrid &phi, const nb::CoordBBox &interior) {
    return zeroSetOpen(phi, interior) ? std::numeric_limits<double>::quiet_NaN() : nb::volume(phi);
}

nb::CoordBBox domainIndexBox(const double min[3], const double max[3], double h) {
    nb::Coord lo, hi;
    for (int a = 0; a < 3; ++a) {
        lo[a] = int(std::llround(std::clamp(min[a] / h, -1e9, 1e9)));
        hi[a] = int(std::llround(std::clamp(max[a] / h, -1e9, 1e9)));
    }
    return nb::CoordBBox(lo, hi);
}

} // namespace vsi
