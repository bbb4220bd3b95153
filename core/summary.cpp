#include "summary.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace vsi {

void summariseResiduals(const std::vector<vsi_residual> &res, vsi_summary &s) {
    // No data (no point, no ray hit): 0, what the solver's summary has
    // always written, so that the outputs stay byte-identical.
    const double none = 0.0;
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

} // namespace vsi
