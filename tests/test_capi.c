/* The public header from C only: normals of eqs. (1) and (2), refusals
 * with messages, parameters, a small solve end to end, and reproducible
 * writers (the same bytes from 1 and 2 threads without VSI_WRITE_TIMINGS). */
#include "vsi.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static int failures = 0, checks = 0;
#define CHECK(cond, ...)                                                       \
    do {                                                                       \
        ++checks;                                                              \
        if (!(cond)) {                                                         \
            ++failures;                                                        \
            printf("FAIL %s:%d: %s: ", __FILE__, __LINE__, #cond);             \
            printf(__VA_ARGS__);                                               \
            printf("\n");                                                      \
        }                                                                      \
    } while (0)

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void test_normals(void) {
    vsi_problem *p = vsi_problem_new();
    vsi_constraint_info info;
    size_t idx = 99;
    /* Specular: camera looks down -z, light straight up: N = (l - r)/|l - r| = +z. */
    const double o[3] = {0, 0, 5}, d[3] = {0, 0, -2}, l[3] = {0, 0, 1};
    CHECK(vsi_add_specular(p, o, d, l, &idx) == VSI_OK, "%s", vsi_last_error());
    CHECK(idx == 0, "index %zu", idx);
    vsi_get_constraint(p, 0, &info);
    CHECK(fabs(info.normal[2] - 1) < 1e-12 && fabs(info.normal[0]) < 1e-12, "N = %g %g %g",
          info.normal[0], info.normal[1], info.normal[2]);
    CHECK(fabs(info.direction[2] + 1) < 1e-12, "r normalised");
    /* Specular at 45 degrees: r = (1,0,-1)/sqrt2, l = (1,0,1)/sqrt2 -> N = (0,0,1)... */
    const double d2[3] = {1, 0, -1}, l2[3] = {1, 0, 1};
    vsi_add_specular(p, o, d2, l2, NULL);
    vsi_get_constraint(p, 1, &info);
    CHECK(fabs(info.normal[2] - 1) < 1e-12, "N = %g %g %g", info.normal[0], info.normal[1], info.normal[2]);
    /* ... and l = (0,0,1): N = (l - r)/|l - r| with r = (1,0,-1)/sqrt2. */
    const double l3[3] = {0, 0, 3};
    vsi_add_specular(p, o, d2, l3, NULL);
    vsi_get_constraint(p, 2, &info);
    {
        const double s = 1 / sqrt(2.0), n[3] = {-s, 0, 1 + s};
        const double len = sqrt(dot3(n, n)), e[3] = {n[0] / len, n[1] / len, n[2] / len};
        CHECK(dot3(e, info.normal) > 1 - 1e-12, "N = %g %g %g", info.normal[0], info.normal[1], info.normal[2]);
    }
    /* Contour: r = -z, t = +x: N = t x r = x cross -z = +y. */
    const double t[3] = {2, 0, 0};
    CHECK(vsi_add_contour(p, o, d, t, NULL) == VSI_OK, "%s", vsi_last_error());
    vsi_get_constraint(p, 3, &info);
    CHECK(fabs(info.normal[1] - 1) < 1e-12, "N = %g %g %g", info.normal[0], info.normal[1], info.normal[2]);
    /* Flash at the camera: l = -r gives N = -r. */
    const double lf[3] = {0, 0, 1};
    CHECK(vsi_add_specular(p, o, d, lf, NULL) == VSI_OK, "%s", vsi_last_error());
    CHECK(vsi_constraint_count(p) == 5, "count %zu", vsi_constraint_count(p));
    vsi_problem_free(p);
}

static void expect_refused(vsi_status s, const char *needle) {
    CHECK(s == VSI_ERR_INVALID_ARGUMENT, "status %d", (int)s);
    CHECK(strstr(vsi_last_error(), needle) != NULL, "message '%s' lacks '%s'", vsi_last_error(), needle);
}

static void test_refusals(void) {
    vsi_problem *p = vsi_problem_new();
    const double o[3] = {0, 0, 5}, d[3] = {0, 0, -1}, zero[3] = {0, 0, 0};
    const double nanv[3] = {0, NAN, 0}, infv[3] = {INFINITY, 0, 0}, big[3] = {1e300, 0, 0};
    expect_refused(vsi_add_normal(p, o, zero, d, NULL), "ray direction has zero length");
    expect_refused(vsi_add_normal(p, o, d, zero, NULL), "normal has zero length");
    expect_refused(vsi_add_point(p, nanv, NULL), "point has a non-finite component");
    expect_refused(vsi_add_point(p, infv, NULL), "non-finite");
    expect_refused(vsi_add_point(p, big, NULL), "exceeds 1e15");
    const double par[3] = {0, 0, -3}, anti[3] = {0, 0, 2};
    expect_refused(vsi_add_specular(p, o, d, par, NULL), "light is parallel to the ray");
    expect_refused(vsi_add_contour(p, o, d, par, NULL), "tangent is parallel to the ray");
    expect_refused(vsi_add_contour(p, o, d, anti, NULL), "tangent is parallel to the ray");
    const double side[3] = {1, 0, 0};
    expect_refused(vsi_add_normal(p, o, d, side, NULL), "perpendicular to the ray");
    const double mn[3] = {0, 0, 0}, mx[3] = {1, 0, 1};
    expect_refused(vsi_set_domain(p, mn, mx), "axis y");
    expect_refused(vsi_set_param(p, VSI_PARAM_ALPHA, -1), "alpha");
    expect_refused(vsi_set_param(p, VSI_PARAM_RESOLUTION, 64.5), "whole number");
    expect_refused(vsi_set_param(p, VSI_PARAM_TOLERANCE, NAN), "finite");
    CHECK(vsi_constraint_count(p) == 0, "nothing was added");
    vsi_result *r = NULL;
    expect_refused(vsi_solve(p, NULL, NULL, &r), "no point constraint");
    CHECK(r == NULL, "no result on refusal");
    vsi_problem_free(p);
    vsi_problem_free(NULL); /* a no-op */
    vsi_result_free(NULL);
}

static void test_params(void) {
    double lo, hi, def;
    CHECK(vsi_param_bounds(VSI_PARAM_ALPHA, &lo, &hi, &def) == VSI_OK, "bounds");
    CHECK(def > lo && def < hi, "default inside bounds");
    CHECK(strcmp(vsi_param_name(VSI_PARAM_RESOLUTION), "resolution") == 0, "name");
    CHECK(vsi_param_name(VSI_PARAM_COUNT_) == NULL, "unknown key");
    vsi_problem *p = vsi_problem_new();
    CHECK(vsi_get_param(p, VSI_PARAM_ALPHA) == def, "default applied");
    vsi_set_param(p, VSI_PARAM_ALPHA, 2);
    CHECK(vsi_get_param(p, VSI_PARAM_ALPHA) == 2, "set");
    vsi_reset_params(p);
    CHECK(vsi_get_param(p, VSI_PARAM_ALPHA) == def, "reset");
    vsi_problem_free(p);
    CHECK(vsi_version_number() == VSI_VERSION_NUMBER, "run-time and compile-time versions agree");
    CHECK(strcmp(vsi_version_string(), VSI_VERSION_STRING) == 0, "version string");
    CHECK(strlen(vsi_openvdb_version()) > 0, "openvdb version");
}

static void test_solve(void) {
    /* 26 points on a sphere of radius 1 (cube corners, edge and face centres
     * projected), Zhao's start: every point held within half a voxel. */
    vsi_problem *p = vsi_problem_new();
    for (int i = -1; i <= 1; ++i)
        for (int j = -1; j <= 1; ++j)
            for (int k = -1; k <= 1; ++k) {
                if (!i && !j && !k) continue;
                const double n = sqrt((double)(i * i + j * j + k * k));
                const double x[3] = {i / n, j / n, k / n};
                vsi_add_point(p, x, NULL);
            }
    vsi_set_param(p, VSI_PARAM_RESOLUTION, 40);
    vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, 100);
    vsi_result *r = NULL;
    vsi_status s = vsi_solve(p, NULL, NULL, &r);
    CHECK(s == VSI_OK, "%s", vsi_last_error());
    if (r) {
        vsi_summary sm;
        vsi_result_summary(r, &sm);
        CHECK(sm.max_point_residual_voxels < 0.5, "max |phi(y)| = %g voxels", sm.max_point_residual_voxels);
        CHECK(vsi_result_residual_count(r) == 26, "one residual per constraint");
        CHECK(vsi_result_energy_count(r) >= 2, "energies recorded");
        const double c[3] = {0, 0, 0};
        double phi = 0;
        vsi_result_sample(r, c, &phi);
        CHECK(phi < 0, "the centre is inside (phi = %g)", phi);
        vsi_residual res;
        CHECK(vsi_result_residual(r, 26, &res) == VSI_ERR_INVALID_ARGUMENT, "out of range");
    }
    vsi_result_free(r);
    vsi_problem_free(p);
}

/* The whole file, NUL-terminated; *n its size. NULL if unreadable. */
static char *slurp(const char *path, long *n) {
    FILE *f = fopen(path, "rb");
    if (!f) return NULL;
    char *buf = NULL;
    if (fseek(f, 0, SEEK_END) == 0 && (*n = ftell(f)) >= 0 && fseek(f, 0, SEEK_SET) == 0 &&
        (buf = malloc((size_t)*n + 1)) != NULL) {
        if (fread(buf, 1, (size_t)*n, f) != (size_t)*n) {
            free(buf);
            buf = NULL;
        } else {
            buf[*n] = '\0';
        }
    }
    fclose(f);
    return buf;
}

static int same_file(const char *a, const char *b) {
    long na = 0, nb = 0;
    char *x = slurp(a, &na), *y = slurp(b, &nb);
    const int same = x && y && na == nb && memcmp(x, y, (size_t)na) == 0;
    free(x);
    free(y);
    return same;
}

static void test_reproducible_writers(void) {
    /* The same problem solved with 1 and with 2 threads: without
     * VSI_WRITE_TIMINGS the .vdb and the report are the same bytes; with it
     * (what the plain writers do) the report has the timings and threads. */
    const char *vdb[2] = {"test_capi_repro_1.vdb", "test_capi_repro_2.vdb"};
    const char *json[2] = {"test_capi_repro_1.json", "test_capi_repro_2.json"};
    const char *timed = "test_capi_repro_t.json";
    for (int t = 0; t < 2; ++t) {
        vsi_problem *p = vsi_problem_new();
        const double pts[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
        for (int i = 0; i < 6; ++i) vsi_add_point(p, pts[i], NULL);
        const double o[3] = {0, 0, 5}, d[3] = {0.1, 0, -1}, l[3] = {-0.1, 0, 1};
        vsi_add_specular(p, o, d, l, NULL);
        vsi_set_param(p, VSI_PARAM_RESOLUTION, 24);
        vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, 40);
        vsi_set_param(p, VSI_PARAM_THREADS, t + 1);
        vsi_result *r = NULL;
        CHECK(vsi_solve(p, NULL, NULL, &r) == VSI_OK, "%s", vsi_last_error());
        if (r) {
            CHECK(vsi_result_write_vdb_ex(r, vdb[t], 0) == VSI_OK, "%s", vsi_last_error());
            CHECK(vsi_result_write_report_ex(r, json[t], "{\"t\": 0}", 0) == VSI_OK, "%s",
                  vsi_last_error());
            if (t == 0)
                CHECK(vsi_result_write_report(r, timed, NULL) == VSI_OK, "%s", vsi_last_error());
        }
        vsi_result_free(r);
        vsi_problem_free(p);
    }
    CHECK(same_file(vdb[0], vdb[1]), "the .vdb of 1 and 2 threads differ");
    CHECK(same_file(json[0], json[1]), "the reports of 1 and 2 threads differ");
    long n = 0;
    char *rep = slurp(json[0], &n), *rep_t = slurp(timed, &n);
    CHECK(rep && !strstr(rep, "seconds_init") && !strstr(rep, "\"threads\""),
          "a report written with flags 0 holds timings or the thread count");
    CHECK(rep_t && strstr(rep_t, "\"seconds_init\"") && strstr(rep_t, "\"threads\": 1"),
          "vsi_result_write_report lacks the timings or the thread count");
    free(rep);
    free(rep_t);
    for (int t = 0; t < 2; ++t) {
        remove(vdb[t]);
        remove(json[t]);
    }
    remove(timed);
}

/* Equal, or both NaN. */
static int same_value(double a, double b) { return (isnan(a) && isnan(b)) || a == b; }

static double sphere_sdf(double x, double y, double z, void *user) {
    (void)user;
    return sqrt(x * x + y * y + z * z) - 1;
}

/* A solve's residual summary and that of its .vdb re-read against the same
 * problem describe one surface alike: with a ray that hits, with a ray
 * aimed away from the surface (no hit), and without points. */
static void test_summary_reread(void) {
    const char *path = "test_capi_summary.vdb";
    for (int c = 0; c < 3; ++c) {
        vsi_problem *p = vsi_problem_new();
        const double pts[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};
        if (c < 2)
            for (int i = 0; i < 6; ++i) vsi_add_point(p, pts[i], NULL);
        else
            vsi_set_init_function(p, sphere_sdf, NULL);
        const double o[3] = {0, 0, 5}, down[3] = {0.1, 0, -1}, away[3] = {0, 0, 1}, n[3] = {0, 0, 1};
        vsi_add_normal(p, o, c == 1 ? away : down, n, NULL);
        if (c == 2) {
            const double lo[3] = {-1.5, -1.5, -1.5}, hi[3] = {1.5, 1.5, 1.5};
            vsi_set_domain(p, lo, hi);
        }
        vsi_set_param(p, VSI_PARAM_RESOLUTION, 24);
        vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, 20);
        vsi_result *r = NULL, *back = NULL;
        CHECK(vsi_solve(p, NULL, NULL, &r) == VSI_OK, "case %d: %s", c, vsi_last_error());
        if (r) {
            CHECK(vsi_result_write_vdb_ex(r, path, 0) == VSI_OK, "%s", vsi_last_error());
            CHECK(vsi_result_read_vdb(path, p, &back) == VSI_OK, "%s", vsi_last_error());
        }
        if (r && back) {
            vsi_summary a, b;
            vsi_result_summary(r, &a);
            vsi_result_summary(back, &b);
            CHECK(same_value(a.max_point_residual_voxels, b.max_point_residual_voxels),
                  "case %d: point residual %g solved, %g re-read", c, a.max_point_residual_voxels,
                  b.max_point_residual_voxels);
            CHECK(same_value(a.mean_angle_deg, b.mean_angle_deg),
                  "case %d: mean angle %g solved, %g re-read", c, a.mean_angle_deg, b.mean_angle_deg);
            CHECK(same_value(a.max_angle_deg, b.max_angle_deg),
                  "case %d: max angle %g solved, %g re-read", c, a.max_angle_deg, b.max_angle_deg);
            CHECK(a.rays_hit == b.rays_hit && a.rays_total == b.rays_total,
                  "case %d: rays hit %d/%d solved, %d/%d re-read", c, a.rays_hit, a.rays_total,
                  b.rays_hit, b.rays_total);
            CHECK(a.rays_hit == (c == 1 ? 0 : 1), "case %d: rays hit %d", c, a.rays_hit);
            CHECK((c == 1) == isnan(a.mean_angle_deg), "case %d: mean angle %g", c, a.mean_angle_deg);
            CHECK((c == 2) == isnan(a.max_point_residual_voxels), "case %d: point residual %g", c,
                  a.max_point_residual_voxels);
        }
        vsi_result_free(back);
        vsi_result_free(r);
        vsi_problem_free(p);
    }
    remove(path);
}

/* The enum-name tables: one name per value below the count, NULL beyond,
 * and the enum parameters' upper bounds are the counts less one. */
static void test_names(void) {
    for (int v = 0; v < VSI_INIT_COUNT_; v++) CHECK(vsi_init_name((vsi_init)v) != NULL, "init %d", v);
    for (int v = 0; v < VSI_SMOOTH_COUNT_; v++)
        CHECK(vsi_smoothing_name((vsi_smoothing)v) != NULL, "smoothing %d", v);
    for (int v = 0; v < VSI_POINT_TERM_COUNT_; v++)
        CHECK(vsi_point_term_name((vsi_point_term)v) != NULL, "point term %d", v);
    for (int v = 0; v < VSI_CONSTRAINT_KIND_COUNT_; v++)
        CHECK(vsi_constraint_kind_name((vsi_constraint_kind)v) != NULL, "kind %d", v);
    for (int v = 0; v < VSI_CLIP_COUNT_; v++) CHECK(vsi_clip_name((vsi_clip)v) != NULL, "clip %d", v);
    CHECK(vsi_init_name(VSI_INIT_COUNT_) == NULL && vsi_init_name((vsi_init)-1) == NULL, "init range");
    CHECK(vsi_smoothing_name(VSI_SMOOTH_COUNT_) == NULL, "smoothing range");
    CHECK(vsi_point_term_name(VSI_POINT_TERM_COUNT_) == NULL, "point term range");
    CHECK(vsi_constraint_kind_name(VSI_CONSTRAINT_KIND_COUNT_) == NULL, "kind range");
    CHECK(vsi_clip_name(VSI_CLIP_COUNT_) == NULL, "clip range");
    CHECK(strcmp(vsi_init_name(VSI_INIT_ZHAO), "zhao") == 0, "zhao");
    CHECK(strcmp(vsi_smoothing_name(VSI_SMOOTH_VOLUME), "volume") == 0, "volume");
    CHECK(strcmp(vsi_point_term_name(VSI_POINT_SAMPLE), "sample") == 0, "sample");
    CHECK(strcmp(vsi_constraint_kind_name(VSI_SPECULAR), "specular") == 0, "specular");
    CHECK(strcmp(vsi_clip_name(VSI_CLIP_HULL), "hull") == 0, "hull");
    const struct { vsi_param key; int count; } enums[] = {
        {VSI_PARAM_INIT, VSI_INIT_COUNT_},
        {VSI_PARAM_SMOOTHING, VSI_SMOOTH_COUNT_},
        {VSI_PARAM_POINT_TERM, VSI_POINT_TERM_COUNT_},
    };
    for (size_t i = 0; i < sizeof enums / sizeof enums[0]; i++) {
        double lo = -1, hi = -1;
        CHECK(vsi_param_bounds(enums[i].key, &lo, &hi, NULL) == VSI_OK, "bounds");
        CHECK(lo == 0 && hi == enums[i].count - 1, "%s in [%g, %g]", vsi_param_name(enums[i].key), lo, hi);
    }
}

int main(void) {
    test_names();
    test_normals();
    test_refusals();
    test_params();
    test_solve();
    test_reproducible_writers();
    test_summary_reread();
    printf("%d passed, %d failed\n", checks - failures, failures);
    return failures ? 1 : 0;
}
