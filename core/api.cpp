// The C API of the solve and of the result (vsi.h); residuals.
#include "error.hpp"
#include "internal.hpp"
#include "solver.hpp"
#include "narrowband/narrowband.hpp"

#include <openvdb/tools/Interpolation.h>

#include <algorithm>
#include <cmath>
#include <new>

namespace vsi {

std::vector<vsi_residual> computeResiduals(const openvdb::FloatGrid &phi,
                                           const std::vector<Constraint> &cs) {
    std::vector<vsi_residual> res(cs.size());
    const double h = phi.voxelSize()[0];
    // Rays are clipped to the active voxels' box (grown by the band).
    openvdb::CoordBBox ib = phi.evalActiveVoxelBoundingBox();
    openvdb::BBoxd box(Vec3(ib.min().x(), ib.min().y(), ib.min().z()) * h,
                       Vec3(ib.max().x(), ib.max().y(), ib.max().z()) * h);
    for (size_t i = 0; i < cs.size(); ++i) {
        const Constraint &c = cs[i];
        vsi_residual &r = res[i];
        r = vsi_residual{};
        r.kind = c.kind;
        if (c.kind == VSI_POINT) {
            r.phi_voxels = nb::sample(phi, c.position) / h;
            continue;
        }
        nb::RayHit hit = nb::firstCrossing(phi, c.position, c.direction, box);
        r.hit = hit.hit ? 1 : 0;
        if (!hit.hit) {
            r.angle_deg = NAN;
            r.depth = NAN;
            r.phi_voxels = NAN;
            for (int a = 0; a < 3; ++a) r.hit_position[a] = r.surface_normal[a] = NAN;
            continue;
        }
        r.phi_voxels = 0;
        r.depth = hit.t;
        for (int a = 0; a < 3; ++a) {
            r.hit_position[a] = hit.position[a];
            r.surface_normal[a] = hit.normal[a];
        }
        r.angle_deg = nb::angleTo(hit, c.normal) * 180.0 / M_PI;
    }
    return res;
}

} // namespace vsi

using namespace vsi;

namespace {
// *out = v[i], or an error "WHAT I out of range".
template <typename T>
vsi_status copyAt(const std::vector<T> &v, size_t i, const char *what, T *out) {
    if (i >= v.size())
        return setError(VSI_ERR_INVALID_ARGUMENT,
                        std::string(what) + " " + std::to_string(i) + " out of range");
    *out = v[i];
    return VSI_OK;
}
} // namespace

extern "C" {

vsi_status vsi_solve(const vsi_problem *p, vsi_progress_fn progress, void *user, vsi_result **out) {
    if (out) *out = nullptr;
    if (!p) return setError(VSI_ERR_INVALID_ARGUMENT, "problem is NULL");
    return guarded([&] {
        openvdb::initialize();
        return vsi::solve(*p, progress, user, out);
    });
}

void vsi_result_free(vsi_result *r) { delete r; }

vsi_status vsi_result_summary(const vsi_result *r, vsi_summary *out) {
    if (!r || !out) return setError(VSI_ERR_INVALID_ARGUMENT, "NULL argument");
    *out = r->summary;
    return VSI_OK;
}

size_t vsi_result_energy_count(const vsi_result *r) { return r ? r->energies.size() : 0; }

vsi_status vsi_result_energy(const vsi_result *r, size_t i, vsi_energy_record *out) {
    if (!r || !out) return setError(VSI_ERR_INVALID_ARGUMENT, "NULL argument");
    return guarded([&] { return copyAt(r->energies, i, "energy record", out); });
}

size_t vsi_result_residual_count(const vsi_result *r) { return r ? r->residuals.size() : 0; }

vsi_status vsi_result_residual(const vsi_result *r, size_t i, vsi_residual *out) {
    if (!r || !out) return setError(VSI_ERR_INVALID_ARGUMENT, "NULL argument");
    return guarded([&] { return copyAt(r->residuals, i, "residual", out); });
}

vsi_status vsi_result_sample(const vsi_result *r, const double xyz[3], double *phi) {
    if (!r || !r->grid || !xyz || !phi) return setError(VSI_ERR_INVALID_ARGUMENT, "NULL argument");
    return guarded([&] {
        *phi = nb::sample(*r->grid, Vec3(xyz[0], xyz[1], xyz[2]));
        return VSI_OK;
    });
}

vsi_status vsi_result_index_bounds(const vsi_result *r, int imin[3], int imax[3]) {
    if (!r || !r->grid || !imin || !imax)
        return setError(VSI_ERR_INVALID_ARGUMENT, "NULL argument");
    const openvdb::CoordBBox b = r->grid->evalActiveVoxelBoundingBox();
    for (int a = 0; a < 3; ++a) {
        imin[a] = b.min()[a];
        imax[a] = b.max()[a];
    }
    return VSI_OK;
}

vsi_status vsi_result_copy_dense(const vsi_result *r, const int imin[3], const int imax[3],
                                 float *out) {
    if (!r || !r->grid || !imin || !imax || !out)
        return setError(VSI_ERR_INVALID_ARGUMENT, "NULL argument");
    for (int a = 0; a < 3; ++a)
        if (imax[a] < imin[a]) return setError(VSI_ERR_INVALID_ARGUMENT, "imax below imin");
    return guarded([&] {
        auto acc = r->grid->getConstAccessor();
        const size_t nx = size_t(imax[0] - imin[0] + 1), ny = size_t(imax[1] - imin[1] + 1);
        for (int k = imin[2]; k <= imax[2]; ++k)
            for (int j = imin[1]; j <= imax[1]; ++j)
                for (int i = imin[0]; i <= imax[0]; ++i)
                    out[size_t(i - imin[0]) +
                        nx * (size_t(j - imin[1]) + ny * size_t(k - imin[2]))] =
                        acc.getValue(openvdb::Coord(i, j, k));
        return VSI_OK;
    });
}

} // extern "C"
