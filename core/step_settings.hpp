// Settings to the flow step's parameters, in one place: the solver's flows,
// its final energies and bench/ all take them from here.
#pragma once

#include "internal.hpp"
#include "narrowband/bending.hpp"
#include "narrowband/narrowband.hpp"

#include <vector>

namespace vsi {

/// E_P's weight as the step takes it, scaled by the domain size L so that
/// (13) is invariant under a change of units (its area terms and its volume
/// term scale differently): wP*L, or wP/L for Zhao's distance term (15).
double scaledPointWeight(const Params &P, double L);

/// The main flow's (14) weights and terms on `interior`, with the smoothing
/// resolved (AUTO already decided). The time step, stages, preconditioning,
/// kappaBar and pointStiffness are the caller's (they follow the state).
nb::StepParams flowStepParams(const Params &P, double L, double h, vsi_smoothing smoothing,
                              const nb::CoordBBox &interior);

/// Zhao's flow (15) alone with weight 1: the initial surface's flow.
nb::StepParams zhaoStepParams(const nb::CoordBBox &interior);

/// The bending model's parameters (narrowband/bending.hpp) on the domain:
/// interior, its rebuild options and the box rays are marched in.
nb::BendingParams bendingParams(const Params &P, double L, double h,
                                const nb::RebuildOptions &rebuild, const nb::CoordBBox &interior,
                                const openvdb::BBoxd &worldBox);

/// One Gaussian kernel (width point_width voxels) per point.
std::vector<nb::PointKernel> pointKernels(const std::vector<Vec3> &points, const Params &P,
                                          double h);

/// The normal term's ball radius (12), world units.
double ballRadius(const Params &P, double h);

} // namespace vsi
