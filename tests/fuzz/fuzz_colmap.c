/*
 * fuzz_colmap.c — libFuzzer target for the COLMAP readers and the highlights
 * file (io/colmap.c).
 *
 * Input: byte 0 chooses what the rest is, by its value mod 3:
 *   0  a text model, 1  a binary model: bytes 1..4 are two little-endian
 *      16-bit lengths A and B; then A bytes of cameras, B bytes of images,
 *      and the rest as points3D (lengths are cut to what is there);
 *   2  a highlights file (from byte 2), imported against the synthetic text
 *      model of tests/colmap_synth.h; byte 1 odd: no --light (each line must
 *      name its own), even: --light flash.
 * Besides the sanitizers the target checks what vsi.h promises of them:
 *   - the status is OK, INVALID_ARGUMENT or OUT_OF_MEMORY (never IO from
 *     memory); a failure names the file at the start of its message and
 *     leaves no model; OK leaves err empty;
 *   - a model read has sorted unique ids, valid camera indices, rotations
 *     (R R^T = I to 1e-9) and unique image names; back-projecting the
 *     centre of each image gives OK or NUMERICAL and a unit direction;
 *   - an import adds nothing on failure, and on success exactly the points
 *     kept plus the speculars, rays with unit direction and normal.
 */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "colmap_synth.h"
#include "vsi.h"

#include "fuzz_require.h"

enum { ERRLEN = 1024 };

static double norm3(const double v[3]) { return sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); }

static void check_import(const vsi_colmap *m, const vsi_colmap_import_options *o, const char *hl,
                         size_t hl_len)
{
    char err[ERRLEN];
    vsi_problem *p = vsi_problem_new();
    REQUIRE(p, "problem");
    vsi_colmap_import_info info;
    vsi_status st = vsi_colmap_import_buffer(m, o, "hl.txt", hl, hl_len, p, NULL, &info, err, sizeof err);
    REQUIRE(st == VSI_OK || st == VSI_ERR_INVALID_ARGUMENT || st == VSI_ERR_OUT_OF_MEMORY,
            "import status %d: %s", (int)st, err);
    size_t n = vsi_constraint_count(p);
    if (st != VSI_OK) {
        REQUIRE(n == 0, "%zu constraints added by a failed import", n);
        REQUIRE(err[0], "a failure without a message");
    } else {
        REQUIRE(n == info.points_kept + info.speculars, "%zu constraints, %zu + %zu reported", n,
                info.points_kept, info.speculars);
        for (size_t i = 0; i < n; i++) {
            vsi_constraint_info ci;
            REQUIRE(vsi_get_constraint(p, i, &ci) == VSI_OK, "get %zu", i);
            REQUIRE(ci.kind == (i < info.points_kept ? VSI_POINT : VSI_SPECULAR), "kind of %zu", i);
            if (ci.kind == VSI_SPECULAR)
                REQUIRE(fabs(norm3(ci.direction) - 1) < 1e-12 && fabs(norm3(ci.normal) - 1) < 1e-12,
                        "unit vectors");
        }
    }
    vsi_problem_free(p);
}

static void check_model(const vsi_colmap *m)
{
    for (size_t i = 1; i < m->ncameras; i++) REQUIRE(m->cameras[i - 1].id < m->cameras[i].id, "camera ids");
    for (size_t i = 1; i < m->nimages; i++) REQUIRE(m->images[i - 1].id < m->images[i].id, "image ids");
    for (size_t i = 1; i < m->npoints; i++) REQUIRE(m->points[i - 1].id < m->points[i].id, "point ids");
    for (size_t i = 0; i < m->nimages; i++) {
        const vsi_colmap_image *im = &m->images[i];
        REQUIRE(im->camera < m->ncameras && m->cameras[im->camera].id == im->camera_id, "camera index");
        REQUIRE(im->name && im->name[0], "name");
        REQUIRE(vsi_colmap_find_image(m, im->name) == im, "names are unique");
        const double *R = im->R;
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) {
                double d = R[3 * r] * R[3 * c] + R[3 * r + 1] * R[3 * c + 1] + R[3 * r + 2] * R[3 * c + 2];
                REQUIRE(fabs(d - (r == c)) < 1e-9, "R R^T");
            }
        const vsi_colmap_camera *cam = &m->cameras[im->camera];
        double O[3], D[3];
        char err[ERRLEN];
        vsi_status st = vsi_colmap_backproject(cam, im, 0.5 * (double)cam->width,
                                               0.5 * (double)cam->height, O, D, err, sizeof err);
        REQUIRE(st == VSI_OK || st == VSI_ERR_NUMERICAL, "backproject status %d", (int)st);
        if (st == VSI_OK) REQUIRE(fabs(norm3(D) - 1) < 1e-12, "unit direction");
    }
}

static vsi_colmap *g_synth;

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    if (size < 1) return 0;
    int mode = data[0] % 3;
    char err[ERRLEN];
    if (mode == 2) {
        if (!g_synth) {
            synth_buf b[3];
            syn_model(0, b);
            const void *d[3] = {b[0].d, b[1].d, b[2].d};
            size_t n[3] = {b[0].n, b[1].n, b[2].n};
            REQUIRE(vsi_colmap_read_memory(0, NULL, d, n, &g_synth, err, sizeof err) == VSI_OK, "%s", err);
            syn_free(b);
        }
        vsi_colmap_import_options o;
        vsi_colmap_import_options_default(&o);
        if (size < 2 || !(data[1] & 1)) o.light.kind = VSI_COLMAP_LIGHT_FLASH;
        size_t off = size < 2 ? size : 2;
        check_import(g_synth, &o, (const char *)data + off, size - off);
        return 0;
    }
    size_t a = size >= 5 ? (size_t)(data[1] | data[2] << 8) : 0;
    size_t b = size >= 5 ? (size_t)(data[3] | data[4] << 8) : 0;
    size_t off = size >= 5 ? 5 : size, rest = size - off;
    if (a > rest) a = rest;
    if (b > rest - a) b = rest - a;
    const void *d[3] = {data + off, data + off + a, data + off + a + b};
    size_t n[3] = {a, b, rest - a - b};
    static const char *const NAMES[2][3] = {{"cameras.txt", "images.txt", "points3D.txt"},
                                            {"cameras.bin", "images.bin", "points3D.bin"}};
    vsi_colmap *m = (vsi_colmap *)(uintptr_t)1;
    err[0] = 'x';
    vsi_status st = vsi_colmap_read_memory(mode, NAMES[mode], d, n, &m, err, sizeof err);
    REQUIRE(st == VSI_OK || st == VSI_ERR_INVALID_ARGUMENT || st == VSI_ERR_OUT_OF_MEMORY,
            "status %d: %s", (int)st, err);
    REQUIRE(strlen(err) < ERRLEN, "message not terminated");
    if (st != VSI_OK) {
        REQUIRE(m == NULL, "a model on failure");
        int named = 0;
        for (int k = 0; k < 3; k++)
            named |= strncmp(err, NAMES[mode][k], strlen(NAMES[mode][k])) == 0;
        REQUIRE(named || st == VSI_ERR_OUT_OF_MEMORY, "message does not start with a file name: %s", err);
        return 0;
    }
    REQUIRE(m && err[0] == '\0', "OK with a message: %s", err);
    check_model(m);
    vsi_colmap_import_options o;
    vsi_colmap_import_options_default(&o);
    o.min_track_length = 0;
    o.max_error = 1e300;
    check_import(m, &o, NULL, 0);
    vsi_colmap_free(m);
    return 0;
}
