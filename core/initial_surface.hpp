// The initial surfaces (vsi_init), one table entry each: how each is built.
#pragma once

#include "internal.hpp"
#include "narrowband/narrowband.hpp"

#include <string>
#include <vector>

namespace vsi {

/// What a start is built from: the problem, its points and rays, the
/// domain, and the grid's voxel size, band half-width and index box.
struct InitContext {
    const vsi_problem &problem;
    const std::vector<Vec3> &points;
    const std::vector<size_t> &rays; // constraint indices of the ray constraints
    Vec3 domainMin, domainMax;
    double h;
    int halfWidth;
    nb::CoordBBox box;
};

struct InitialSurface {
    vsi_init id; // its name: vsi_init_name (core/problem.cpp's table)
    /// The sampled start, or null with *error set (an invalid argument).
    openvdb::FloatGrid::Ptr (*build)(const InitContext &c, std::string *error);
    /// Then moved onto the points by Zhao's flow (15) before the main flow.
    bool zhaoFlow;
};

/// The entry of `id`, or null (AUTO is resolved by the solver first).
const InitialSurface *findInitialSurface(vsi_init id);

} // namespace vsi
