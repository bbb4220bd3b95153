/*
 * fuzz_api.c — libFuzzer target for the problem-building half of the C API
 * (core/vsi.h): vsi_add_point / _normal / _specular / _contour,
 * vsi_set_domain, vsi_set_param / vsi_get_param / vsi_param_bounds /
 * vsi_param_name / vsi_reset_params, vsi_set_init_function,
 * vsi_get_constraint, vsi_constraint_count, the string functions, NULL
 * handles, and vsi_solve as a validator only (see OP_VALIDATE).
 *
 * The input is a little program: one opcode byte, then its operands. A
 * double operand starts with a selector byte: below NSPECIAL (56) it picks a
 * value from SPECIAL (0, -0, NaN, +-inf, the smallest denormal, DBL_MAX, 1e15
 * and its neighbours, the library's thresholds, ...), up to 0x7F a small
 * integer (-16..55), up to 0xBF a float read from 4 bytes, above that a
 * double read from 8 bytes (any bit pattern). Ray records can take their
 * third vector as s*D + e*W from the direction D, so that lights and
 * tangents (anti)parallel to the ray within the library's 1e-6 rad are
 * reached. A short input ends the program.
 *
 * Against a shadow model the target checks what vsi.h promises: statuses
 * are valid and a failure has a message; an add that vsi.h says must be
 * refused (non-finite, |x| > 1e15, zero length) is refused, one that is
 * clearly valid is accepted, and an accepted one is stored with its origin
 * as given, a unit direction along D and the unit target normal of eqs. (1)
 * and (2); a refused call changes nothing; parameters read back what was
 * set and stay within their bounds; unknown keys are refused.
 *
 * OP_VALIDATE runs vsi_solve with memory_limit_mb forced to 1e-6 (about one
 * byte): the solver's setup (domain inference, voxel size, index range,
 * memory estimate) runs on the fuzzed problem and must refuse it with
 * INVALID_ARGUMENT or OUT_OF_MEMORY before allocating a grid. No full solve
 * is ever run (they take seconds). A progress callback that cancels is
 * passed in case the estimate ever lets a problem through: that is reported.
 */
#include <float.h>
#include <limits.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "vsi.h"
#include "fuzz_api_ops.h"

#include "fuzz_require.h"

/* ---- decoding ------------------------------------------------------------ */

typedef struct in_t {
    const uint8_t *p;
    size_t n;
    int done;
} in_t;

static uint8_t take_u8(in_t *in)
{
    if (in->n == 0) {
        in->done = 1;
        return 0;
    }
    in->n--;
    return *in->p++;
}

static const double SPECIAL[] = {
    0.0, -0.0, 1.0, -1.0, 0.5, -0.5, 2.0, 3.0, 8.0, 96.0, 4096.0, 1e6,
    NAN, -NAN, INFINITY, -INFINITY,
    DBL_MIN, -DBL_MIN, 4.9406564584124654e-324 /* smallest denormal */, -4.9406564584124654e-324,
    2.2250738585072009e-308 /* largest denormal */, DBL_MAX, -DBL_MAX, DBL_EPSILON,
    1e15, -1e15, 1.0000000000000002e15, -1.0000000000000002e15, 999999999999999.9,
    1e-12, 1.0000000000000001e-12, 9.9999999999999998e-13, 1e-11, 1e-9, 1e-8, 1e-7, 1e-6, 1e-3,
    1e-300, 1e-160, 1e150, 1e8, 1e9, 1e12, 0.1, 0.8, 0.25, 1e-6 * 0.5, 2e-6,
    1.0 + 2.220446049250313e-16, 1.0 - 1.1102230246251565e-16, 5.0, 4.0, 48.0, 1e7, 1e-15,
};
enum { NSPECIAL = sizeof SPECIAL / sizeof SPECIAL[0] };

static double take_double(in_t *in)
{
    uint8_t sel = take_u8(in);
    if (sel < NSPECIAL) return SPECIAL[sel];
    if (sel < 0x80) return (double)((int)sel - NSPECIAL - 16); /* small integers */
    if (sel < 0xC0) {
        uint32_t u = 0;
        for (int i = 0; i < 4; i++) u = u << 8 | take_u8(in);
        float f;
        memcpy(&f, &u, sizeof f);
        return f;
    }
    uint64_t u = 0;
    for (int i = 0; i < 8; i++) u = u << 8 | take_u8(in);
    double d;
    memcpy(&d, &u, sizeof d);
    return d;
}

static void take_vec(in_t *in, double v[3])
{
    for (int i = 0; i < 3; i++) v[i] = take_double(in);
}

/* A parameter key: mostly valid ones, sometimes out of range. */
static int take_key(in_t *in)
{
    static const int ODD[] = {-1, VSI_PARAM_COUNT_, VSI_PARAM_COUNT_ + 1, 31, 32, 255, 1000,
                              INT_MAX, INT_MIN, -2};
    uint8_t b = take_u8(in);
    if (b < 0xF0) return b % VSI_PARAM_COUNT_;
    return ODD[(b - 0xF0) % (sizeof ODD / sizeof ODD[0])];
}

/* ---- the shadow model ---------------------------------------------------- */

typedef struct ldv {
    long double x, y, z;
} ldv;

static ldv mk(const double v[3])
{
    ldv r = {v[0], v[1], v[2]};
    return r;
}
static long double dot(ldv a, ldv b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
static long double len(ldv a) { return sqrtl(dot(a, a)); }
static ldv scale(ldv a, long double s)
{
    ldv r = {a.x * s, a.y * s, a.z * s};
    return r;
}
static ldv sub(ldv a, ldv b)
{
    ldv r = {a.x - b.x, a.y - b.y, a.z - b.z};
    return r;
}
static ldv cross(ldv a, ldv b)
{
    ldv r = {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
    return r;
}
static ldv unit(ldv a) { return scale(a, 1.0L / len(a)); }

static int finite_bounded(const double v[3])
{
    for (int i = 0; i < 3; i++)
        if (!isfinite(v[i]) || fabs(v[i]) > 1e15) return 0;
    return 1;
}

/* vsi.h's verdict on a vector: -1 must be refused, 1 clearly fine, 0 near a
 * threshold (either way is allowed). Zero length is |v| <= 1e-12. */
static int vec_verdict(const double v[3], int nonzero)
{
    if (!finite_bounded(v)) return -1;
    if (!nonzero) return 1;
    long double n = len(mk(v));
    if (n == 0) return -1;
    if (n < 1e-13L) return -1;
    if (n < 1e-11L) return 0;
    return 1;
}

typedef struct shadow {
    vsi_problem *p;
    size_t count, points;
    double param[VSI_PARAM_COUNT_];
    double lo[VSI_PARAM_COUNT_], hi[VSI_PARAM_COUNT_], def[VSI_PARAM_COUNT_];
    int has_init_fn;
} shadow;

static double user_sdf(double x, double y, double z, void *user)
{
    (void)user;
    return sqrt(x * x + y * y + z * z) - 1.0;
}

static void shadow_reset_params(shadow *s)
{
    for (int k = 0; k < VSI_PARAM_COUNT_; k++) s->param[k] = s->def[k];
}

static void shadow_new(shadow *s)
{
    memset(s, 0, sizeof *s);
    s->p = vsi_problem_new();
    REQUIRE(s->p != NULL, "vsi_problem_new: %s", vsi_last_error());
    for (int k = 0; k < VSI_PARAM_COUNT_; k++) {
        REQUIRE(vsi_param_bounds((vsi_param)k, &s->lo[k], &s->hi[k], &s->def[k]) == VSI_OK,
                "bounds of %d", k);
        REQUIRE(s->lo[k] <= s->def[k] && s->def[k] <= s->hi[k], "default of %d outside bounds", k);
    }
    shadow_reset_params(s);
}

static void check_params(const shadow *s)
{
    for (int k = 0; k < VSI_PARAM_COUNT_; k++) {
        double v = vsi_get_param(s->p, (vsi_param)k);
        REQUIRE(v == s->param[k], "%s reads %.17g, expected %.17g", vsi_param_name((vsi_param)k), v,
                s->param[k]);
    }
}

static void check_failure(vsi_status st, const char *what)
{
    REQUIRE(st > VSI_OK && st <= VSI_ERR_INTERNAL, "%s: status %d", what, (int)st);
    REQUIRE(st != VSI_ERR_INTERNAL, "%s: internal error: %s", what, vsi_last_error());
    const char *m = vsi_last_error();
    REQUIRE(m && *m, "%s failed (%s) without a message", what, vsi_status_string(st));
}

/* ---- operations ---------------------------------------------------------- */


static void op_point(shadow *s, in_t *in)
{
    double v[3];
    take_vec(in, v);
    size_t idx = (size_t)-7;
    vsi_status st = vsi_add_point(s->p, v, &idx);
    int verdict = vec_verdict(v, 0);
    if (st != VSI_OK) {
        check_failure(st, "add_point");
        REQUIRE(verdict <= 0, "point (%.17g, %.17g, %.17g) refused: %s", v[0], v[1], v[2],
                vsi_last_error());
        REQUIRE(idx == (size_t)-7, "index written on failure");
        REQUIRE(vsi_constraint_count(s->p) == s->count, "refused point changed the count");
        return;
    }
    REQUIRE(verdict >= 0, "point (%.17g, %.17g, %.17g) accepted", v[0], v[1], v[2]);
    REQUIRE(idx == s->count, "index %zu, expected %zu", idx, s->count);
    s->count++;
    s->points++;
    REQUIRE(vsi_constraint_count(s->p) == s->count, "count");
    vsi_constraint_info ci;
    REQUIRE(vsi_get_constraint(s->p, idx, &ci) == VSI_OK, "get: %s", vsi_last_error());
    REQUIRE(ci.kind == VSI_POINT, "kind %d", (int)ci.kind);
    for (int a = 0; a < 3; a++) {
        REQUIRE(ci.position[a] == v[a] || (ci.position[a] == 0 && v[a] == 0), "position[%d]", a);
        REQUIRE(ci.direction[a] == 0 && ci.normal[a] == 0, "point with a direction or normal");
    }
}

static void op_ray(shadow *s, in_t *in, vsi_constraint_kind kind)
{
    double o[3], d[3], w[3];
    take_vec(in, o);
    take_vec(in, d);
    uint8_t mode = take_u8(in);
    if (mode & 1) {
        /* w = sc * d + e * W: near (anti)parallel to the ray. */
        double sc = take_double(in), e = take_double(in), W[3];
        take_vec(in, W);
        for (int a = 0; a < 3; a++) w[a] = sc * d[a] + e * W[a];
    } else {
        take_vec(in, w);
    }
    size_t idx = (size_t)-7;
    vsi_status st = kind == VSI_NORMAL     ? vsi_add_normal(s->p, o, d, w, &idx)
                    : kind == VSI_SPECULAR ? vsi_add_specular(s->p, o, d, w, &idx)
                                           : vsi_add_contour(s->p, o, d, w, &idx);

    /* What vsi.h says about these numbers. */
    int verdict = vec_verdict(o, 0);
    int vd = vec_verdict(d, 1), vw = vec_verdict(w, 1);
    if (vd < verdict) verdict = vd;
    if (vw < verdict) verdict = vw;
    ldv N = {0, 0, 0};
    int flash = 0;
    if (verdict >= 0) {
        ldv r = unit(mk(d)), v = unit(mk(w));
        long double q; /* the quantity the 1e-6 threshold is about */
        if (kind == VSI_NORMAL) {
            q = fabsl(dot(v, r));
            N = v;
        } else if (kind == VSI_SPECULAR) {
            q = len(cross(v, r));
            if (q < 1e-6L && dot(v, r) < 0) {
                flash = 1;
                q = 1; /* l = -r: a flash, N = -r */
                N = scale(r, -1);
            } else {
                N = unit(sub(v, r));
            }
        } else {
            q = len(cross(v, r));
            N = q > 0 ? unit(cross(v, r)) : N;
        }
        if (q < 0.5e-6L) verdict = -1;
        else if (q < 2e-6L && verdict > 0) verdict = 0;
        if (flash) {
            /* Near the flash threshold either N is allowed: check loosely. */
            long double c = len(cross(v, r));
            if (c > 0.5e-6L) verdict = verdict > 0 ? 0 : verdict;
        }
    }
    const char *kn = kind == VSI_NORMAL ? "normal" : kind == VSI_SPECULAR ? "specular" : "contour";
    if (st != VSI_OK) {
        check_failure(st, kn);
        REQUIRE(verdict <= 0,
                "%s O(%.17g %.17g %.17g) D(%.17g %.17g %.17g) V(%.17g %.17g %.17g) refused: %s", kn,
                o[0], o[1], o[2], d[0], d[1], d[2], w[0], w[1], w[2], vsi_last_error());
        REQUIRE(idx == (size_t)-7, "index written on failure");
        REQUIRE(vsi_constraint_count(s->p) == s->count, "refused ray changed the count");
        return;
    }
    REQUIRE(verdict >= 0, "%s O(%.17g %.17g %.17g) D(%.17g %.17g %.17g) V(%.17g %.17g %.17g) accepted",
            kn, o[0], o[1], o[2], d[0], d[1], d[2], w[0], w[1], w[2]);
    REQUIRE(idx == s->count, "index %zu, expected %zu", idx, s->count);
    s->count++;
    REQUIRE(vsi_constraint_count(s->p) == s->count, "count");
    vsi_constraint_info ci;
    REQUIRE(vsi_get_constraint(s->p, idx, &ci) == VSI_OK, "get: %s", vsi_last_error());
    REQUIRE(ci.kind == kind, "kind %d, expected %d", (int)ci.kind, (int)kind);
    for (int a = 0; a < 3; a++) {
        REQUIRE(ci.position[a] == o[a], "origin[%d] %.17g, given %.17g", a, ci.position[a], o[a]);
        REQUIRE(isfinite(ci.direction[a]) && isfinite(ci.normal[a]), "non-finite stored %s", kn);
    }
    ldv r = mk(ci.direction), n = mk(ci.normal);
    REQUIRE(fabsl(len(r) - 1) < 1e-9L,
            "%s D(%.17g %.17g %.17g): stored direction (%.17g %.17g %.17g) has length %.17Lg", kn,
            d[0], d[1], d[2], ci.direction[0], ci.direction[1], ci.direction[2], len(r));
    REQUIRE(fabsl(len(n) - 1) < 1e-9L,
            "%s D(%.17g %.17g %.17g) V(%.17g %.17g %.17g): stored normal (%.17g %.17g %.17g) has "
            "length %.17Lg",
            kn, d[0], d[1], d[2], w[0], w[1], w[2], ci.normal[0], ci.normal[1], ci.normal[2],
            len(n));
    REQUIRE(dot(r, unit(mk(d))) > 1 - 1e-9L, "%s: stored direction is not along D", kn);
    if (verdict > 0)
        REQUIRE(dot(n, N) > 1 - 1e-6L,
                "%s D(%.17g %.17g %.17g) V(%.17g %.17g %.17g): normal (%.17g %.17g %.17g), "
                "expected (%.17Lg %.17Lg %.17Lg)",
                kn, d[0], d[1], d[2], w[0], w[1], w[2], ci.normal[0], ci.normal[1], ci.normal[2],
                N.x, N.y, N.z);
}

static void op_domain(shadow *s, in_t *in)
{
    double mn[3], mx[3];
    take_vec(in, mn);
    if (take_u8(in) & 1) {
        /* max = min + extent: small and inverted boxes */
        double e[3];
        take_vec(in, e);
        for (int a = 0; a < 3; a++) mx[a] = mn[a] + e[a];
    } else {
        take_vec(in, mx);
    }
    int ok = finite_bounded(mn) && finite_bounded(mx);
    for (int a = 0; a < 3; a++)
        if (!(mn[a] < mx[a])) ok = 0;
    vsi_status st = vsi_set_domain(s->p, mn, mx);
    if (ok)
        REQUIRE(st == VSI_OK, "domain (%.17g %.17g %.17g)-(%.17g %.17g %.17g) refused: %s", mn[0],
                mn[1], mn[2], mx[0], mx[1], mx[2], vsi_last_error());
    else {
        REQUIRE(st != VSI_OK, "domain (%.17g %.17g %.17g)-(%.17g %.17g %.17g) accepted", mn[0],
                mn[1], mn[2], mx[0], mx[1], mx[2]);
        check_failure(st, "set_domain");
    }
}

static double take_param_value(in_t *in, const shadow *s, int key)
{
    uint8_t m = take_u8(in);
    int k = key >= 0 && key < VSI_PARAM_COUNT_ ? key : 0;
    switch (m % 8) {
    case 0: return s->lo[k];
    case 1: return s->hi[k];
    case 2: return s->def[k];
    case 3: return nextafter(s->lo[k], -INFINITY);
    case 4: return nextafter(s->hi[k], INFINITY);
    case 5: return floor(s->lo[k] + (s->hi[k] - s->lo[k]) * (take_u8(in) / 255.0));
    default: return take_double(in);
    }
}

static void op_set_param(shadow *s, in_t *in)
{
    int key = take_key(in);
    double v = take_param_value(in, s, key);
    vsi_status st = vsi_set_param(s->p, (vsi_param)key, v);
    int valid = key >= 0 && key < VSI_PARAM_COUNT_;
    if (st != VSI_OK) {
        check_failure(st, "set_param");
        REQUIRE(st == VSI_ERR_INVALID_ARGUMENT, "set_param status %d", (int)st);
        if (valid && isfinite(v) && v >= s->lo[key] && v <= s->hi[key] && v == floor(v) &&
            !(key == VSI_PARAM_INIT && v == VSI_INIT_USER))
            REQUIRE(0, "set_param(%s, %.17g) refused: %s", vsi_param_name((vsi_param)key), v,
                    vsi_last_error());
    } else {
        REQUIRE(valid, "unknown key %d accepted", key);
        REQUIRE(isfinite(v) && v >= s->lo[key] && v <= s->hi[key],
                "set_param(%s, %.17g) accepted outside [%.17g, %.17g]",
                vsi_param_name((vsi_param)key), v, s->lo[key], s->hi[key]);
        REQUIRE(!(key == VSI_PARAM_INIT && v == VSI_INIT_USER) || s->has_init_fn,
                "init = user accepted without an initial surface");
        s->param[key] = v;
    }
    check_params(s);
}

static void op_get_param(shadow *s, in_t *in)
{
    int key = take_key(in);
    double v = vsi_get_param(s->p, (vsi_param)key);
    const char *name = vsi_param_name((vsi_param)key);
    double lo = -1, hi = -1, def = -1;
    vsi_status st = vsi_param_bounds((vsi_param)key, &lo, &hi, &def);
    if (key >= 0 && key < VSI_PARAM_COUNT_) {
        REQUIRE(v == s->param[key], "get_param %d", key);
        REQUIRE(name && *name, "no name for %d", key);
        REQUIRE(st == VSI_OK && lo == s->lo[key] && hi == s->hi[key] && def == s->def[key],
                "bounds of %d", key);
        REQUIRE(vsi_param_bounds((vsi_param)key, NULL, NULL, NULL) == VSI_OK, "bounds to NULLs");
    } else {
        REQUIRE(isnan(v), "unknown key %d reads %.17g", key, v);
        REQUIRE(name == NULL, "unknown key %d has a name", key);
        REQUIRE(st == VSI_ERR_INVALID_ARGUMENT && lo == -1 && hi == -1 && def == -1,
                "bounds of unknown key %d", key);
        check_failure(st, "param_bounds");
    }
}

static void op_get_constraint(shadow *s, in_t *in)
{
    uint8_t b = take_u8(in);
    size_t i = b < 0xF0 ? (s->count ? b % s->count : 0) : s->count + (size_t)(b - 0xF0);
    if (b == 0xFF) i = SIZE_MAX;
    vsi_constraint_info ci;
    vsi_status st = vsi_get_constraint(s->p, i, &ci);
    if (i < s->count)
        REQUIRE(st == VSI_OK, "get_constraint(%zu) of %zu: %s", i, s->count, vsi_last_error());
    else {
        REQUIRE(st == VSI_ERR_INVALID_ARGUMENT, "get_constraint(%zu) of %zu: %d", i, s->count,
                (int)st);
        check_failure(st, "get_constraint");
    }
}

static void op_init_fn(shadow *s, in_t *in)
{
    int set = take_u8(in) & 1;
    REQUIRE(vsi_set_init_function(s->p, set ? user_sdf : NULL, NULL) == VSI_OK, "set_init_function");
    if (set) {
        s->has_init_fn = 1;
        s->param[VSI_PARAM_INIT] = VSI_INIT_USER;
    } else {
        s->has_init_fn = 0;
        if (s->param[VSI_PARAM_INIT] == VSI_INIT_USER) s->param[VSI_PARAM_INIT] = VSI_INIT_AUTO;
    }
    check_params(s);
}

static int cancel_cb(const vsi_progress *info, void *user)
{
    (void)info;
    *(int *)user = 1;
    return 1;
}

static void op_validate(shadow *s, in_t *in)
{
    int with_out = !(take_u8(in) & 1);
    const double limit = 1e-6; /* MiB: about one byte, below any estimate */
    REQUIRE(vsi_set_param(s->p, VSI_PARAM_MEMORY_LIMIT_MB, limit) == VSI_OK, "memory limit: %s",
            vsi_last_error());
    int called = 0;
    vsi_result *r = (vsi_result *)&called; /* must be overwritten with NULL */
    vsi_status st = vsi_solve(s->p, cancel_cb, &called, with_out ? &r : NULL);
    if (st == VSI_OK || st == VSI_ERR_NUMERICAL || called) {
        if (with_out) vsi_result_free(r);
        REQUIRE(0, "vsi_solve went past the memory estimate (status %d, progress %s): %s", (int)st,
                called ? "called" : "not called", vsi_last_error());
    }
    REQUIRE(st == VSI_ERR_INVALID_ARGUMENT || st == VSI_ERR_OUT_OF_MEMORY, "solve status %d: %s",
            (int)st, vsi_last_error());
    check_failure(st, "solve");
    if (with_out) REQUIRE(r == NULL, "solve left *out set on failure");
    if (s->points == 0 && s->param[VSI_PARAM_INIT] != VSI_INIT_USER)
        REQUIRE(st == VSI_ERR_INVALID_ARGUMENT, "no point and no initial surface: %s",
                vsi_last_error());
    REQUIRE(vsi_set_param(s->p, VSI_PARAM_MEMORY_LIMIT_MB, s->param[VSI_PARAM_MEMORY_LIMIT_MB]) ==
                VSI_OK,
            "restore memory limit");
    check_params(s);
}

static void op_nulls(shadow *s, in_t *in)
{
    const double v[3] = {1, 2, 3}, d[3] = {0, 0, -1}, n[3] = {0, 0, 1};
    size_t idx = 77;
    (void)in;
    check_failure(vsi_add_point(NULL, v, &idx), "add_point(NULL)");
    check_failure(vsi_add_point(s->p, NULL, &idx), "add_point(p, NULL)");
    check_failure(vsi_add_normal(NULL, v, d, n, &idx), "add_normal(NULL)");
    check_failure(vsi_add_normal(s->p, NULL, d, n, &idx), "add_normal(O NULL)");
    check_failure(vsi_add_specular(s->p, v, NULL, n, &idx), "add_specular(D NULL)");
    check_failure(vsi_add_contour(s->p, v, d, NULL, &idx), "add_contour(T NULL)");
    check_failure(vsi_set_domain(NULL, v, v), "set_domain(NULL)");
    check_failure(vsi_set_domain(s->p, NULL, v), "set_domain(min NULL)");
    check_failure(vsi_set_domain(s->p, v, NULL), "set_domain(max NULL)");
    check_failure(vsi_set_param(NULL, VSI_PARAM_ALPHA, 1), "set_param(NULL)");
    check_failure(vsi_set_init_function(NULL, user_sdf, NULL), "set_init_function(NULL)");
    REQUIRE(idx == 77, "index written by a failed call");
    REQUIRE(vsi_constraint_count(NULL) == 0, "count(NULL)");
    REQUIRE(isnan(vsi_get_param(NULL, VSI_PARAM_ALPHA)), "get_param(NULL)");
    vsi_constraint_info ci;
    check_failure(vsi_get_constraint(NULL, 0, &ci), "get_constraint(NULL)");
    check_failure(vsi_get_constraint(s->p, 0, NULL), "get_constraint(out NULL)");
    vsi_result *r = (vsi_result *)&idx;
    check_failure(vsi_solve(NULL, NULL, NULL, &r), "solve(NULL)");
    REQUIRE(r == NULL, "solve(NULL) left *out");
    vsi_reset_params(NULL);
    vsi_problem_free(NULL);
    vsi_result_free(NULL);
    REQUIRE(vsi_constraint_count(s->p) == s->count, "count changed by NULL calls");
    check_params(s);
}

static void op_strings(in_t *in)
{
    int v = (int)(int8_t)take_u8(in);
    const char *a = vsi_status_string((vsi_status)v);
    const char *b = vsi_stop_reason_string((vsi_stop_reason)v);
    REQUIRE(a && *a && b && *b, "string of %d", v);
    REQUIRE(vsi_version_number() == VSI_VERSION_NUMBER, "version number");
    REQUIRE(strcmp(vsi_version_string(), VSI_VERSION_STRING) == 0, "version string");
    REQUIRE(vsi_openvdb_version() && vsi_openvdb_file_version(), "openvdb versions");
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    in_t in = {data, size, 0};
    shadow s;
    shadow_new(&s);
    while (!in.done) {
        uint8_t op = take_u8(&in);
        if (in.done) break;
        switch (op % OP_COUNT) {
        case OP_POINT: op_point(&s, &in); break;
        case OP_NORMAL: op_ray(&s, &in, VSI_NORMAL); break;
        case OP_SPECULAR: op_ray(&s, &in, VSI_SPECULAR); break;
        case OP_CONTOUR: op_ray(&s, &in, VSI_CONTOUR); break;
        case OP_DOMAIN: op_domain(&s, &in); break;
        case OP_SET_PARAM: op_set_param(&s, &in); break;
        case OP_GET_PARAM: op_get_param(&s, &in); break;
        case OP_RESET:
            vsi_reset_params(s.p);
            shadow_reset_params(&s);
            /* reset_params does not clear the init function: INIT is AUTO again */
            check_params(&s);
            break;
        case OP_GET_CONSTRAINT: op_get_constraint(&s, &in); break;
        case OP_INIT_FN: op_init_fn(&s, &in); break;
        case OP_VALIDATE: op_validate(&s, &in); break;
        case OP_RENEW:
            vsi_problem_free(s.p);
            shadow_new(&s);
            break;
        case OP_NULLS: op_nulls(&s, &in); break;
        case OP_STRINGS: op_strings(&in); break;
        }
    }
    /* Every input ends with a validation of what it built. */
    op_validate(&s, &in);
    vsi_problem_free(s.p);
    return 0;
}
