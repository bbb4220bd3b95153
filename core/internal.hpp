// Internal C++ model behind vsi.h: the problem, the parameters and the
// result. Shared by core/ and the io/ writers; never installed.
#pragma once

#include "error.hpp"
#include "vsi.h"

#include <openvdb/openvdb.h>

#include <array>
#include <functional>
#include <string>
#include <vector>

namespace vsi {

using Vec3 = openvdb::Vec3d;

struct Constraint {
    vsi_constraint_kind kind = VSI_POINT;
    Vec3 position{0.0};  // point, or ray origin O
    Vec3 direction{0.0}; // unit r (rays)
    Vec3 normal{0.0};    // unit N_i (rays)
    Vec3 raw{0.0};       // the vector as given: normal, light or tangent
};

struct ParamSpec {
    const char *name;
    double lo, hi, def;
    bool integer;
    const char *help;
};
const ParamSpec &paramSpec(vsi_param key);

struct Params {
    std::array<double, VSI_PARAM_COUNT_> v{};
    Params();
    double operator[](vsi_param k) const { return v[k]; }
};

} // namespace vsi

struct vsi_problem_s {
    std::vector<vsi::Constraint> constraints;
    bool hasDomain = false;
    vsi::Vec3 domainMin{0.0}, domainMax{0.0};
    vsi::Params params;
    vsi_sdf_fn initFn = nullptr;
    void *initUser = nullptr;
    openvdb::FloatGrid::Ptr initGrid; // from vsi_set_init_vdb
    bool refinement = false;          // initGrid is a coarser level's rest (solve)
};

struct vsi_result_s {
    openvdb::FloatGrid::Ptr grid;             // final phi: level set "surface"
    std::vector<vsi::Constraint> constraints; // copy of the problem's
    vsi::Params params;                       // as used (AUTO values resolved in summary)
    vsi_summary summary{};
    std::vector<vsi_energy_record> energies;
    std::vector<vsi_residual> residuals; // one per constraint
};

namespace vsi {
// Residuals of every constraint against a phi grid (rays marched from O).
std::vector<vsi_residual> computeResiduals(const openvdb::FloatGrid &phi,
                                           const std::vector<Constraint> &cs);

// Makes `grid` the problem's initial surface (VSI_INIT_USER), replacing an
// initial function: vsi_set_init_vdb (io/vdb_io.cpp) reads it, this sets it.
void setInitGrid(vsi_problem &p, openvdb::FloatGrid::Ptr grid);

// A vsi_*_name result for writing: "unknown" for NULL.
inline const char *nameOrUnknown(const char *name) { return name ? name : "unknown"; }
} // namespace vsi
