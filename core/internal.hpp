// Internal C++ model behind vsi.h: the problem, the parameters and the
// result. Shared by core/ and the io/ writers; never installed.
#pragma once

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
    Vec3 position{0.0};   // point, or ray origin O
    Vec3 direction{0.0};  // unit r (rays)
    Vec3 normal{0.0};     // unit N_i (rays)
    Vec3 raw{0.0};        // the vector as given: normal, light or tangent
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
};

struct vsi_result_s {
    openvdb::FloatGrid::Ptr grid;             // final phi: level set "surface"
    std::vector<vsi::Constraint> constraints; // copy of the problem's
    vsi::Params params;                       // as used (AUTO values resolved in summary)
    vsi_summary summary{};
    std::vector<vsi_energy_record> energies;
    std::vector<vsi_residual> residuals;      // one per constraint
};

namespace vsi {
// Thread-local last error (vsi_last_error). Returns the status for chaining.
vsi_status setError(vsi_status s, const std::string &msg);
void clearError();

// Residuals of every constraint against a phi grid (rays marched from O).
std::vector<vsi_residual> computeResiduals(const openvdb::FloatGrid &phi,
                                           const std::vector<Constraint> &cs);

// ---- shared by the io/ writers (implemented in io/vdb_io.cpp) ----
// Creates a temporary file beside `path`, runs `write` on its name and renames
// it onto `path` when `write` returns ""; otherwise removes it. `write`
// returns what went wrong; a std::exception it throws counts as a failure
// with its what() as the reason (std::bad_alloc and non-standard exceptions
// are rethrown, the temporary removed). On failure the error is set to
// "cannot write '<path>': <reason>" and VSI_ERR_IO returned.
vsi_status writeThroughTemp(const std::string &path,
                            const std::function<std::string(const std::string &tmp)> &write);
// Runs an entry point's body so that no exception crosses the C boundary:
// std::bad_alloc -> VSI_ERR_OUT_OF_MEMORY, others -> VSI_ERR_INTERNAL,
// with the message prefixed by `fn`.
vsi_status guarded(const char *fn, const std::function<vsi_status()> &body);
// The lower-case extension of a path, with the dot (".ply"); "" if none.
std::string fileExtension(const std::string &path);
// Static lower-case names ("zhao", "volume", "specular"; "unknown" if out of range).
const char *initName(int v);
const char *smoothingName(int v);
const char *kindName(int v);
} // namespace vsi
