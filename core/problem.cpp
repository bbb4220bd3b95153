// The problem model behind vsi.h: constraints (validated on entry), the
// parameter table, versions and the thread-local error message.
#include "internal.hpp"
#include "error.hpp"

#include <openvdb/version.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <iterator>
#include <new>
#include <sstream>
#include <type_traits>

namespace vsi {

namespace {
thread_local std::string tlsError;

// One row a parameter: name, bounds, default, integer?, help. The program's
// --help and the report take names and defaults from here.
const ParamSpec kParams[VSI_PARAM_COUNT_] = {
    {"alpha", 1e-6, 1e6, 0.1, false, "smoothing weight alpha of (12)"},
    {"resolution", 8, 4096, 96, true, "voxels across the domain's longest side"},
    {"voxel_size", 0, 1e12, 0, false, "voxel size h in world units (0: from resolution)"},
    {"band_half_width", 3, 32, 4, true, "narrow-band half-width in voxels"},
    {"ball_radius", 0.5, 16, 3, false, "radius of the normal balls B_eps, voxels"},
    {"point_width", 0.5, 8, 1, false, "std. dev. of the point Gaussians, voxels"},
    {"weight_normal", 0, 1e6, 1, false, "weight of E_N in (13)"},
    {"weight_point", 0, 1e6, 1, false, "weight of E_P in (13)"},
    {"max_iterations", 0, 1e8, 4000, true, "iteration cap of the flow (14), per level"},
    {"tolerance", 0, 1, 2e-4, false, "equilibrium: mean interface speed, voxels/iteration"},
    {"init", 0, VSI_INIT_COUNT_ - 1, VSI_INIT_AUTO, true, "initial surface (vsi_init)"},
    {"convect", -1, 1, 0, false, "constant c of the passive convection (16)"},
    {"smoothing", 0, VSI_SMOOTH_COUNT_ - 1, VSI_SMOOTH_AUTO, true,
     "smoothing term (vsi_smoothing)"},
    {"point_term", 0, VSI_POINT_TERM_COUNT_ - 1, VSI_POINT_SAMPLE, true,
     "point term (vsi_point_term)"},
    {"threads", 0, 1024, 0, true, "worker threads (0: all cores)"},
    {"record_every", 1, 1e6, 10, true, "energies recorded every N iterations"},
    {"init_iterations", 0, 1e7, 3000, true, "cap of Zhao's flow (15)"},
    {"domain_margin", 0, 10, 0.25, false, "domain margin, fraction of the constraints' extent"},
    {"cfl", 0.01, 100, 0.8, false, "fraction of the explicit stability limit (> 1 is unstable)"},
    {"memory_limit_mb", 0, 1e9, 0, false, "refuse problems estimated above this (0: RAM)"},
    {"coarse_resolution", 0, 4096, 48, true,
     "coarse-to-fine: coarser levels down to this (0: off)"},
    {"max_stages", 1, 64, 1, true, "largest stage count of an RKL1 flow iteration (1: explicit)"},
    {"curvature_variation", 0, 1e6, 0.005, false,
     "bending: weight beta of the curvature variation (0: the thin plate)"},
    {"normal_scale", 0, 180, 10, false,
     "bending: robust scale of the normals, degrees (0: the paper's quadratic)"},
};

// One name per enumerator, indexed by its value: the program's choices and
// help, the report and the .vdb metadata all read these (vsi_*_name).
const char *const kInitNames[] = {"auto", "zhao", "sphere", "box", "plane", "user"};
const char *const kSmoothingNames[] = {"auto", "area", "volume", "bending"};
const char *const kPointTermNames[] = {"kernel", "paper", "zhao", "sample"};
const char *const kKindNames[] = {"point", "normal", "specular", "contour"};
const char *const kClipNames[] = {"none", "hull"};
const char *const kFaultNames[] = {"none", "not_finite", "unstable", "energy", "vanished"};
static_assert(std::size(kInitNames) == VSI_INIT_COUNT_, "one name per vsi_init");
static_assert(std::size(kSmoothingNames) == VSI_SMOOTH_COUNT_, "one name per vsi_smoothing");
static_assert(std::size(kPointTermNames) == VSI_POINT_TERM_COUNT_, "one name per vsi_point_term");
static_assert(std::size(kKindNames) == VSI_CONSTRAINT_KIND_COUNT_, "one name per constraint kind");
static_assert(std::size(kClipNames) == VSI_CLIP_COUNT_, "one name per vsi_clip");
static_assert(std::size(kFaultNames) == VSI_FAULT_COUNT_, "one name per vsi_fault");

constexpr double kMaxAbs = 1e15;

// The value of an enum argument from a C caller, who may pass any int: in
// C++ loading a value outside the enum's range is undefined behaviour, so
// read its bytes (docs/robustness.md, fuzz findings).
template <typename E> long long enumArg(const E &e) {
    std::underlying_type_t<E> v;
    std::memcpy(&v, &e, sizeof v);
    return static_cast<long long>(v);
}

// names[e], or NULL when e is out of range.
template <typename E, size_t N> const char *enumName(const char *const (&names)[N], const E &e) {
    const long long v = enumArg(e);
    return (v >= 0 && v < static_cast<long long>(N)) ? names[v] : nullptr;
}

// Validates a 3-vector argument; returns an error message or "".
std::string checkVec(const char *what, const double *v, bool nonzero) {
    if (!v) return std::string(what) + " is NULL";
    for (int i = 0; i < 3; ++i) {
        if (!std::isfinite(v[i])) {
            std::ostringstream s;
            s << what << " has a non-finite component (" << v[i] << ")";
            return s.str();
        }
        if (std::fabs(v[i]) > kMaxAbs) {
            std::ostringstream s;
            s << what << " component " << v[i] << " exceeds 1e15 in magnitude";
            return s.str();
        }
    }
    if (nonzero) {
        const double n = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
        // Relative to the largest component, so that 1e-300 vectors are
        // refused but small well-formed ones are not: |v| must be normal.
        if (!(n > 1e-12)) return std::string(what) + " has zero length";
    }
    return "";
}

} // namespace

vsi_status setError(vsi_status s, const std::string &msg) {
    tlsError = msg;
    return s;
}
void clearError() { tlsError.clear(); }

vsi_status setErrorNoThrow(vsi_status s, const char *fn, const char *what,
                           const char *detail) noexcept {
    try {
        tlsError = fn ? std::string(fn) + ": " : std::string();
        tlsError += what;
        tlsError += detail;
    } catch (...) {}
    return s;
}

const ParamSpec &paramSpec(vsi_param key) { return kParams[key]; }

void setInitGrid(vsi_problem &p, openvdb::FloatGrid::Ptr grid) {
    p.initGrid = std::move(grid);
    // The latest call chooses the initial surface: a .vdb replaces a function.
    p.initFn = nullptr;
    p.initUser = nullptr;
    p.params.v[VSI_PARAM_INIT] = VSI_INIT_USER;
}

Params::Params() {
    for (int i = 0; i < VSI_PARAM_COUNT_; ++i) v[i] = kParams[i].def;
}

// v / |v| for the vectors checkVec accepted (|v| > 1e-12), computed as
// Vec3::normalize() does; normalize() itself leaves vectors shorter than its
// 1e-7 tolerance unscaled (docs/robustness.md, fuzz findings).
static Vec3 unitVec(const Vec3 &v) { return v * (1.0 / v.length()); }

// Validates a ray constraint and fills c (direction normalised). 'vec' is
// the kind's third vector; the target normal follows eqs. (1) and (2).
static vsi_status makeRay(vsi_constraint_kind kind, const double o[3], const double d[3],
                          const double vec[3], Constraint &c) {
    const char *vecName = kind == VSI_NORMAL     ? "normal"
                          : kind == VSI_SPECULAR ? "light"
                                                 : "tangent";
    std::string e = checkVec("ray origin", o, false);
    if (e.empty()) e = checkVec("ray direction", d, true);
    if (e.empty()) e = checkVec(vecName, vec, true);
    if (!e.empty()) return setError(VSI_ERR_INVALID_ARGUMENT, e);
    c.kind = kind;
    c.position = Vec3(o[0], o[1], o[2]);
    const Vec3 r = unitVec(Vec3(d[0], d[1], d[2]));
    const Vec3 v = unitVec(Vec3(vec[0], vec[1], vec[2]));
    c.direction = r;
    c.raw = Vec3(vec[0], vec[1], vec[2]);
    const double kParallel = 1e-6; // radians: sin of the smallest angle accepted
    Vec3 n;
    if (kind == VSI_NORMAL) {
        n = v;
        if (std::fabs(n.dot(r)) < kParallel)
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "normal is perpendicular to the ray: a ray cannot meet a surface "
                            "along its own tangent plane");
    } else if (kind == VSI_SPECULAR) {
        // eq. (1): N = (l - r)/|l - r|, l the unit direction to the light.
        if (v.cross(r).length() < kParallel && v.dot(r) > 0)
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "light is parallel to the ray: no specular normal (l - r = 0)");
        if (v.cross(r).length() < kParallel)
            // l = -r: light behind the camera; N = -r, well defined (a flash).
            n = -r;
        else {
            n = v - r;
            n.normalize();
        }
    } else { // contour, eq. (2): N = (t x r)/|t x r|
        n = v.cross(r);
        if (n.length() < kParallel)
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "tangent is parallel to the ray: the contour plane is undefined");
        n.normalize();
    }
    c.normal = n;
    return VSI_OK;
}

} // namespace vsi

using namespace vsi;

extern "C" {

int vsi_version_number(void) { return VSI_VERSION_NUMBER; }
const char *vsi_version_string(void) { return VSI_VERSION_STRING; }
const char *vsi_openvdb_version(void) { return OPENVDB_LIBRARY_VERSION_STRING; }
const char *vsi_openvdb_file_version(void) {
    static const std::string s = std::to_string(openvdb::OPENVDB_FILE_VERSION);
    return s.c_str();
}

const char *vsi_last_error(void) { return tlsError.c_str(); }

const char *vsi_status_string(vsi_status status) {
    switch (enumArg(status)) {
    case VSI_OK: return "ok";
    case VSI_ERR_INVALID_ARGUMENT: return "invalid argument";
    case VSI_ERR_OUT_OF_MEMORY: return "out of memory";
    case VSI_ERR_IO: return "i/o error";
    case VSI_ERR_NUMERICAL: return "numerical fault";
    case VSI_ERR_INTERNAL: return "internal error";
    }
    return "unknown status";
}

vsi_problem *vsi_problem_new(void) {
    try {
        return new vsi_problem_s();
    } catch (...) {
        setError(VSI_ERR_OUT_OF_MEMORY, "out of memory");
        return nullptr;
    }
}

void vsi_problem_free(vsi_problem *p) { delete p; }

static vsi_status pushConstraint(vsi_problem *p, const Constraint &c, size_t *index) {
    p->constraints.push_back(c);
    if (index) *index = p->constraints.size() - 1;
    return VSI_OK;
}

vsi_status vsi_add_point(vsi_problem *p, const double xyz[3], size_t *index) {
    return guarded([&] {
        if (!p) return setError(VSI_ERR_INVALID_ARGUMENT, "problem is NULL");
        std::string e = checkVec("point", xyz, false);
        if (!e.empty()) return setError(VSI_ERR_INVALID_ARGUMENT, e);
        Constraint c;
        c.kind = VSI_POINT;
        c.position = Vec3(xyz[0], xyz[1], xyz[2]);
        return pushConstraint(p, c, index);
    });
}

static vsi_status addRay(vsi_problem *p, vsi_constraint_kind k, const double o[3],
                         const double d[3], const double v[3], size_t *index) {
    return guarded([&] {
        if (!p) return setError(VSI_ERR_INVALID_ARGUMENT, "problem is NULL");
        Constraint c;
        vsi_status s = makeRay(k, o, d, v, c);
        if (s != VSI_OK) return s;
        return pushConstraint(p, c, index);
    });
}

vsi_status vsi_add_normal(vsi_problem *p, const double o[3], const double d[3], const double n[3],
                          size_t *index) {
    return addRay(p, VSI_NORMAL, o, d, n, index);
}
vsi_status vsi_add_specular(vsi_problem *p, const double o[3], const double d[3], const double l[3],
                            size_t *index) {
    return addRay(p, VSI_SPECULAR, o, d, l, index);
}
vsi_status vsi_add_contour(vsi_problem *p, const double o[3], const double d[3], const double t[3],
                           size_t *index) {
    return addRay(p, VSI_CONTOUR, o, d, t, index);
}

vsi_status vsi_set_domain(vsi_problem *p, const double mn[3], const double mx[3]) {
    return guarded([&] {
        if (!p) return setError(VSI_ERR_INVALID_ARGUMENT, "problem is NULL");
        std::string e = checkVec("domain min", mn, false);
        if (e.empty()) e = checkVec("domain max", mx, false);
        if (!e.empty()) return setError(VSI_ERR_INVALID_ARGUMENT, e);
        for (int i = 0; i < 3; ++i)
            if (!(mn[i] < mx[i]))
                return setError(VSI_ERR_INVALID_ARGUMENT,
                                std::string("domain min must be below max on every axis (axis ") +
                                    "xyz"[i] + ")");
        p->hasDomain = true;
        p->domainMin = Vec3(mn[0], mn[1], mn[2]);
        p->domainMax = Vec3(mx[0], mx[1], mx[2]);
        return VSI_OK;
    });
}

size_t vsi_constraint_count(const vsi_problem *p) { return p ? p->constraints.size() : 0; }

static void toInfo(const Constraint &c, vsi_constraint_info *out) {
    out->kind = c.kind;
    for (int i = 0; i < 3; ++i) {
        out->position[i] = c.position[i];
        out->direction[i] = c.direction[i];
        out->normal[i] = c.normal[i];
    }
}

vsi_status vsi_get_constraint(const vsi_problem *p, size_t i, vsi_constraint_info *out) {
    return guarded([&] {
        if (!p || !out) return setError(VSI_ERR_INVALID_ARGUMENT, "NULL argument");
        if (i >= p->constraints.size())
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "constraint index " + std::to_string(i) + " out of range (" +
                                std::to_string(p->constraints.size()) + " constraints)");
        toInfo(p->constraints[i], out);
        return VSI_OK;
    });
}

vsi_status vsi_set_param(vsi_problem *p, vsi_param keyArg, double value) {
    return guarded([&] {
        if (!p) return setError(VSI_ERR_INVALID_ARGUMENT, "problem is NULL");
        const long long key = enumArg(keyArg);
        if (key < 0 || key >= VSI_PARAM_COUNT_)
            return setError(VSI_ERR_INVALID_ARGUMENT, "unknown parameter " + std::to_string(key));
        const ParamSpec &s = kParams[key];
        std::ostringstream m;
        if (!std::isfinite(value)) {
            m << s.name << " must be a finite number";
            return setError(VSI_ERR_INVALID_ARGUMENT, m.str());
        }
        if (value < s.lo || value > s.hi) {
            m << s.name << " = " << value << " is out of range [" << s.lo << ", " << s.hi << "]";
            return setError(VSI_ERR_INVALID_ARGUMENT, m.str());
        }
        if (s.integer && value != std::floor(value)) {
            m << s.name << " must be a whole number, got " << value;
            return setError(VSI_ERR_INVALID_ARGUMENT, m.str());
        }
        if (key == VSI_PARAM_INIT && value == VSI_INIT_USER && !p->initFn && !p->initGrid)
            return setError(VSI_ERR_INVALID_ARGUMENT,
                            "init = user needs vsi_set_init_function or vsi_set_init_vdb first");
        p->params.v[key] = value;
        return VSI_OK;
    });
}

double vsi_get_param(const vsi_problem *p, vsi_param keyArg) {
    const long long key = enumArg(keyArg);
    if (!p || key < 0 || key >= VSI_PARAM_COUNT_) return NAN;
    return p->params.v[key];
}

vsi_status vsi_param_bounds(vsi_param keyArg, double *lo, double *hi, double *def) {
    const long long key = enumArg(keyArg);
    if (key < 0 || key >= VSI_PARAM_COUNT_)
        return setError(VSI_ERR_INVALID_ARGUMENT, "unknown parameter " + std::to_string(key));
    if (lo) *lo = kParams[key].lo;
    if (hi) *hi = kParams[key].hi;
    if (def) *def = kParams[key].def;
    return VSI_OK;
}

const char *vsi_param_name(vsi_param keyArg) {
    const long long key = enumArg(keyArg);
    if (key < 0 || key >= VSI_PARAM_COUNT_) return nullptr;
    return kParams[key].name;
}

void vsi_reset_params(vsi_problem *p) {
    if (p) p->params = Params();
}

vsi_status vsi_set_init_function(vsi_problem *p, vsi_sdf_fn fn, void *user) {
    if (!p) return setError(VSI_ERR_INVALID_ARGUMENT, "problem is NULL");
    p->initFn = fn;
    p->initUser = user;
    if (fn) {
        p->initGrid.reset();
        p->params.v[VSI_PARAM_INIT] = VSI_INIT_USER;
    } else if (p->params.v[VSI_PARAM_INIT] == VSI_INIT_USER && !p->initGrid) {
        p->params.v[VSI_PARAM_INIT] = VSI_INIT_AUTO;
    }
    return VSI_OK;
}

double vsi_init_vdb_voxel_size(const vsi_problem *p) {
    return (p && p->initGrid) ? p->initGrid->voxelSize()[0] : 0.0;
}

const char *vsi_init_name(vsi_init v) { return enumName(kInitNames, v); }
const char *vsi_smoothing_name(vsi_smoothing v) { return enumName(kSmoothingNames, v); }
const char *vsi_point_term_name(vsi_point_term v) { return enumName(kPointTermNames, v); }
const char *vsi_constraint_kind_name(vsi_constraint_kind v) { return enumName(kKindNames, v); }
const char *vsi_clip_name(vsi_clip v) { return enumName(kClipNames, v); }
const char *vsi_fault_name(vsi_fault v) { return enumName(kFaultNames, v); }

const char *vsi_stop_reason_string(vsi_stop_reason reason) {
    switch (enumArg(reason)) {
    case VSI_STOP_CONVERGED: return "converged";
    case VSI_STOP_MAX_ITERATIONS: return "max_iterations";
    case VSI_STOP_CANCELLED: return "cancelled";
    case VSI_STOP_FAULT: return "fault";
    case VSI_STOP_SETTLED: return "settled";
    }
    return "unknown";
}

} // extern "C"
