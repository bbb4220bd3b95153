// The solver driver: domain, initial surface, convection, the flow (14) to
// equilibrium, result. Data flows one way: problem -> state -> result.
#pragma once

#include "internal.hpp"

namespace vsi {

/// Runs the method on a validated problem. On success (including a cancel)
/// returns VSI_OK and a result; on a numerical fault returns
/// VSI_ERR_NUMERICAL with the last good state in *out.
vsi_status solve(const vsi_problem &p, vsi_progress_fn progress, void *user, vsi_result **out);

} // namespace vsi
