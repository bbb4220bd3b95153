// The summary's residual fields, one convention for a solve and a re-read .vdb.
#pragma once

#include "internal.hpp"

#include <vector>

namespace vsi {

/// Sets the summary's max point residual, mean and max angle, rays hit and
/// rays total from the residuals. No point gives a point residual of 0, no
/// ray hit angles of 0 (rays_hit tells them apart from a perfect fit).
void summariseResiduals(const std::vector<vsi_residual> &res, vsi_summary &s);

} // namespace vsi
