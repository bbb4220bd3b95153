/*
 * test_colmap.c — the COLMAP reader and importer (io/colmap.c).
 *
 * A synthetic model (tests/colmap_synth.h: the five camera models, OPENCV
 * with distortion) is written by the test in text and in binary: both read
 * to identical cameras, images and points; projecting known points and
 * back-projecting the pixels gives rays through them (1e-9, 1e-6 with
 * distortion); the import's constraint file parses back to the same
 * constraints it added to a problem; and a table of bad inputs gives each
 * its message (docs/robustness.md lists them).
 */
#define _POSIX_C_SOURCE 200809L

#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "colmap_synth.h"
#include "vsi.h"

static int g_failures, g_checks;

#define CHECK(cond, ...)                                                                     \
    do {                                                                                     \
        g_checks++;                                                                          \
        if (!(cond)) {                                                                       \
            g_failures++;                                                                    \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__);                             \
            fprintf(stderr, __VA_ARGS__);                                                    \
            fputc('\n', stderr);                                                             \
        }                                                                                    \
    } while (0)

static char g_tmp[256];

static void write_file(const char *dir, const char *name, const void *d, size_t n)
{
    char path[512];
    snprintf(path, sizeof path, "%s/%s", dir, name);
    FILE *fp = fopen(path, "wb");
    if (!fp || fwrite(d, 1, n, fp) != n || fclose(fp) != 0) {
        fprintf(stderr, "cannot write %s\n", path);
        exit(2);
    }
}

static void write_model(const char *dir, int binary)
{
    static const char *const TXT[3] = {"cameras.txt", "images.txt", "points3D.txt"};
    static const char *const BIN[3] = {"cameras.bin", "images.bin", "points3D.bin"};
    synth_buf b[3];
    syn_model(binary, b);
    mkdir(dir, 0755);
    for (int k = 0; k < 3; k++) write_file(dir, binary ? BIN[k] : TXT[k], b[k].d, b[k].n);
    syn_free(b);
}

static vsi_colmap *read_mem(int binary, synth_buf b[3], char *err, size_t errlen, vsi_status *st)
{
    const void *d[3] = {b[0].d ? (const void *)b[0].d : "", b[1].d ? (const void *)b[1].d : "",
                        b[2].d ? (const void *)b[2].d : ""};
    size_t n[3] = {b[0].n, b[1].n, b[2].n};
    vsi_colmap *m = NULL;
    *st = vsi_colmap_read_memory(binary, NULL, d, n, &m, err, errlen);
    return m;
}

/* ---- text and binary give the same model ----------------------------------- */

static void test_same_model(void)
{
    char dt[300], db[300], err[1024];
    snprintf(dt, sizeof dt, "%s/text", g_tmp);
    snprintf(db, sizeof db, "%s/bin", g_tmp);
    write_model(dt, 0);
    write_model(db, 1);
    vsi_colmap *a = NULL, *b = NULL;
    vsi_status s1 = vsi_colmap_read_dir(dt, &a, err, sizeof err);
    CHECK(s1 == VSI_OK, "text model: %s", err);
    vsi_status s2 = vsi_colmap_read_dir(db, &b, err, sizeof err);
    CHECK(s2 == VSI_OK, "binary model: %s", err);
    if (!a || !b) return;
    CHECK(!a->binary && b->binary, "formats");
    CHECK(a->ncameras == SYN_NCAM && b->ncameras == SYN_NCAM, "cameras %zu %zu", a->ncameras, b->ncameras);
    CHECK(a->nimages == SYN_NIMG && b->nimages == SYN_NIMG, "images");
    CHECK(a->npoints == SYN_NPT && b->npoints == SYN_NPT, "points");
    for (size_t i = 0; i < a->ncameras && i < b->ncameras; i++) {
        const vsi_colmap_camera *x = &a->cameras[i], *y = &b->cameras[i];
        CHECK(x->id == y->id && x->model == y->model && x->width == y->width &&
                  x->height == y->height && x->nparams == y->nparams &&
                  memcmp(x->params, y->params, sizeof x->params) == 0,
              "camera %zu differs", i);
        CHECK((int)x->model == (int)i, "camera %zu has model %d", i, (int)x->model);
    }
    for (size_t i = 0; i < a->nimages && i < b->nimages; i++) {
        const vsi_colmap_image *x = &a->images[i], *y = &b->images[i];
        CHECK(x->id == y->id && x->camera_id == y->camera_id && x->camera == y->camera &&
                  memcmp(x->q, y->q, sizeof x->q) == 0 && memcmp(x->t, y->t, sizeof x->t) == 0 &&
                  memcmp(x->R, y->R, sizeof x->R) == 0 &&
                  memcmp(x->centre, y->centre, sizeof x->centre) == 0 &&
                  strcmp(x->name, y->name) == 0 && x->num_points2d == y->num_points2d,
              "image %zu differs", i);
        /* R is a rotation and C = -R^T t */
        const double *R = x->R;
        for (int r = 0; r < 3; r++)
            for (int c = 0; c < 3; c++) {
                double d = R[3 * r] * R[3 * c] + R[3 * r + 1] * R[3 * c + 1] + R[3 * r + 2] * R[3 * c + 2];
                CHECK(fabs(d - (r == c)) < 1e-14, "R R^T (%d,%d) = %g", r, c, d);
            }
        double rc = sqrt(x->centre[0] * x->centre[0] + x->centre[1] * x->centre[1]);
        CHECK(fabs(rc - 5) < 1e-12, "image %u centre at radius %.17g, not 5", x->id, rc);
    }
    CHECK(a->images[3].num_points2d == 0, "the image with an empty POINTS2D line");
    for (size_t i = 0; i < a->npoints && i < b->npoints; i++) {
        const vsi_colmap_point *x = &a->points[i], *y = &b->points[i];
        CHECK(x->id == y->id && memcmp(x->xyz, y->xyz, sizeof x->xyz) == 0 &&
                  memcmp(x->rgb, y->rgb, 3) == 0 && x->error == y->error &&
                  x->track_length == y->track_length,
              "point %zu differs", i);
    }
    CHECK(vsi_colmap_find_camera(a, 5) == &a->cameras[4], "find camera");
    CHECK(vsi_colmap_find_camera(a, 6) == NULL, "find camera 6");
    CHECK(vsi_colmap_find_image(a, "img_02.jpg") && vsi_colmap_find_image(a, "img_02.jpg")->id == 16,
          "find image");
    vsi_colmap_free(a);
    vsi_colmap_free(b);
}

/* ---- projection and back-projection --------------------------------------- */

static void test_rays(void)
{
    synth_buf b[3];
    syn_model(1, b);
    char err[1024];
    vsi_status st;
    vsi_colmap *m = read_mem(1, b, err, sizeof err, &st);
    syn_free(b);
    CHECK(st == VSI_OK, "%s", err);
    if (!m) return;
    double worst[5] = {0};
    int n = 0;
    for (size_t i = 0; i < m->nimages; i++) {
        const vsi_colmap_image *im = &m->images[i];
        const vsi_colmap_camera *cam = &m->cameras[im->camera];
        for (int k = 0; k < 60; k++) {
            /* points around the origin, in front of every camera */
            double X[3] = {0.9 * sin(1.3 * k), 0.9 * cos(0.7 * k), 0.8 * sin(0.37 * k + 1)};
            double uv[2], O[3], D[3];
            CHECK(vsi_colmap_project(cam, im, X, uv) == VSI_OK, "project");
            CHECK(uv[0] > 0 && uv[0] < 640 && uv[1] > 0 && uv[1] < 480, "pixel (%g, %g) in the image",
                  uv[0], uv[1]);
            st = vsi_colmap_backproject(cam, im, uv[0], uv[1], O, D, err, sizeof err);
            CHECK(st == VSI_OK, "backproject: %s", err);
            if (st != VSI_OK) continue;
            double w[3] = {X[0] - O[0], X[1] - O[1], X[2] - O[2]};
            double cr[3] = {w[1] * D[2] - w[2] * D[1], w[2] * D[0] - w[0] * D[2], w[0] * D[1] - w[1] * D[0]};
            double dist = sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
            double along = w[0] * D[0] + w[1] * D[1] + w[2] * D[2];
            CHECK(along > 0, "the point is behind the ray");
            CHECK(fabs(D[0] * D[0] + D[1] * D[1] + D[2] * D[2] - 1) < 1e-14, "unit direction");
            double tol = cam->model <= VSI_COLMAP_PINHOLE ? 1e-9 : 1e-6;
            CHECK(dist <= tol, "camera model %d: ray misses the point by %g", (int)cam->model, dist);
            if (dist > worst[cam->model]) worst[cam->model] = dist;
            n++;
        }
    }
    printf("colmap: %d rays; largest miss by model: %.2g %.2g %.2g %.2g %.2g\n", n, worst[0],
           worst[1], worst[2], worst[3], worst[4]);
    /* the pixel convention: the principal point is the optical axis */
    const vsi_colmap_image *im = &m->images[0];
    const vsi_colmap_camera *cam = &m->cameras[im->camera];
    double O[3], D[3];
    vsi_colmap_backproject(cam, im, cam->params[1], cam->params[2], O, D, err, sizeof err);
    CHECK(fabs(D[0] - im->R[6]) < 1e-15 && fabs(D[1] - im->R[7]) < 1e-15 && fabs(D[2] - im->R[8]) < 1e-15,
          "the principal point's ray is the optical axis");
    /* strong distortion beyond its fold: refused, not a wrong ray */
    vsi_colmap_camera strong = m->cameras[2];
    strong.params[3] = -0.5; /* SIMPLE_RADIAL k: r(1 + k r^2) folds at r = 0.816 */
    st = vsi_colmap_backproject(&strong, im, strong.params[1] + 0.9 * strong.params[0],
                                strong.params[2], O, D, err, sizeof err);
    CHECK(st == VSI_ERR_NUMERICAL && (strstr(err, "fold") || strstr(err, "does not converge")),
          "fold: %d %s", (int)st, err);
    vsi_colmap_free(m);
}

/* ---- the import ------------------------------------------------------------ */

static void test_import(void)
{
    synth_buf b[3];
    syn_model(0, b);
    char err[1024], out[512], hl[2048];
    vsi_status st;
    vsi_colmap *m = read_mem(0, b, err, sizeof err, &st);
    syn_free(b);
    CHECK(st == VSI_OK, "%s", err);
    if (!m) return;
    /* highlights: projections of known surface points */
    double X0[3] = {0.2, -0.1, 0.97}, X1[3] = {-0.3, 0.4, 0.8};
    const vsi_colmap_image *i0 = vsi_colmap_find_image(m, "img_00.jpg"),
                           *i4 = vsi_colmap_find_image(m, "img_04.jpg");
    double uv0[2], uv1[2];
    vsi_colmap_project(&m->cameras[i0->camera], i0, X0, uv0);
    vsi_colmap_project(&m->cameras[i4->camera], i4, X1, uv1);
    snprintf(hl, sizeof hl, "# highlights\nimg_00.jpg %.17g %.17g\n\nimg_04.jpg %.17g %.17g sun:0,0,1 # a sun\n",
             uv0[0], uv0[1], uv1[0], uv1[1]);
    vsi_colmap_import_options o;
    vsi_colmap_import_options_default(&o);
    o.light.kind = VSI_COLMAP_LIGHT_FLASH;
    o.model_name = "synthetic";
    snprintf(out, sizeof out, "%s/constraints.txt", g_tmp);
    vsi_problem *p = vsi_problem_new();
    vsi_colmap_import_info info;
    st = vsi_colmap_import_buffer(m, &o, "hl.txt", hl, strlen(hl), p, out, &info, err, sizeof err);
    CHECK(st == VSI_OK, "import: %s", err);
    /* the filters: track >= 3 (i % 6 >= 2) and error <= 2 (i % 7 <= 4) */
    size_t want = 0;
    syn_point pts[SYN_NPT];
    syn_points(pts);
    for (int i = 0; i < SYN_NPT; i++) want += pts[i].track >= 3 && pts[i].error <= 2;
    CHECK(info.points_kept == want && info.speculars == 2, "kept %zu (want %zu), speculars %zu",
          info.points_kept, want, info.speculars);
    CHECK(info.points_read == SYN_NPT && info.dropped_track + info.dropped_error + want == SYN_NPT,
          "counts");
    CHECK(vsi_constraint_count(p) == want + 2, "constraints %zu", vsi_constraint_count(p));
    /* the file parses back to the same constraints */
    vsi_problem *q = vsi_problem_new();
    st = vsi_parse_file(out, q, err, sizeof err);
    CHECK(st == VSI_OK, "parse back: %s", err);
    CHECK(vsi_constraint_count(q) == vsi_constraint_count(p), "same count");
    for (size_t i = 0; i < vsi_constraint_count(p) && i < vsi_constraint_count(q); i++) {
        vsi_constraint_info a, c;
        vsi_get_constraint(p, i, &a);
        vsi_get_constraint(q, i, &c);
        CHECK(a.kind == c.kind && memcmp(a.position, c.position, sizeof a.position) == 0 &&
                  memcmp(a.direction, c.direction, sizeof a.direction) == 0 &&
                  memcmp(a.normal, c.normal, sizeof a.normal) == 0,
              "constraint %zu differs between the problem and the file", i);
    }
    /* the speculars: rays through X0 / X1, flash normal -r, sun normal (l - r)/|l - r| */
    vsi_constraint_info s0, s1;
    vsi_get_constraint(p, want, &s0);
    vsi_get_constraint(p, want + 1, &s1);
    CHECK(s0.kind == VSI_SPECULAR && s1.kind == VSI_SPECULAR, "kinds");
    const double *Xs[2] = {X0, X1};
    const vsi_constraint_info *ss[2] = {&s0, &s1};
    for (int k = 0; k < 2; k++) {
        const double *O = ss[k]->position, *D = ss[k]->direction, *X = Xs[k];
        double w[3] = {X[0] - O[0], X[1] - O[1], X[2] - O[2]};
        double cr[3] = {w[1] * D[2] - w[2] * D[1], w[2] * D[0] - w[0] * D[2], w[0] * D[1] - w[1] * D[0]};
        double dist = sqrt(cr[0] * cr[0] + cr[1] * cr[1] + cr[2] * cr[2]);
        CHECK(dist < (k ? 1e-6 : 1e-9), "highlight %d: ray misses the point by %g", k, dist);
    }
    for (int a = 0; a < 3; a++) CHECK(fabs(s0.normal[a] + s0.direction[a]) < 1e-15, "flash: N = -r");
    double h[3] = {-s1.direction[0], -s1.direction[1], 1 - s1.direction[2]};
    double hn = sqrt(h[0] * h[0] + h[1] * h[1] + h[2] * h[2]);
    for (int a = 0; a < 3; a++) CHECK(fabs(s1.normal[a] - h[a] / hn) < 1e-12, "sun normal");
    /* the domain holds the kept points, grown by 0.25 of the largest side */
    CHECK(info.has_domain, "domain");
    FILE *fp = fopen(out, "r");
    char line[4096];
    CHECK(fp && fgets(line, sizeof line, fp) && strstr(line, "# vsi import colmap: model synthetic (text)"),
          "header: %s", line);
    CHECK(fp && fgets(line, sizeof line, fp) &&
              strstr(line, "# options: --min-track 3 --max-error 2 --highlights hl.txt --light flash --margin 0.25"),
          "options line: %s", line);
    if (fp) fclose(fp);
    vsi_problem_free(q);
    vsi_problem_free(p);
    p = NULL;

    /* names that are not UTF-8 text (binary models may hold any bytes) stay
     * out of the file's comments: it still reads */
    strcpy(m->images[0].name, "img_00.jp\xff");
    snprintf(hl, sizeof hl, "img_00.jp\xff 100 100\n");
    vsi_colmap_import_options_default(&o);
    o.light.kind = VSI_COLMAP_LIGHT_FLASH;
    o.model_name = "line\nbreak";
    st = vsi_colmap_import_buffer(m, &o, "h\x01.txt", hl, strlen(hl), NULL, out, &info, err, sizeof err);
    CHECK(st == VSI_OK, "odd names: %s", err);
    q = vsi_problem_new();
    st = vsi_parse_file(out, q, err, sizeof err);
    CHECK(st == VSI_OK && vsi_constraint_count(q) == want + 1, "odd names, parse back: %s", err);
    vsi_problem_free(q);
    strcpy(m->images[0].name, "img_00.jpg");
    snprintf(hl, sizeof hl, "# highlights\nimg_00.jpg %.17g %.17g\n\nimg_04.jpg %.17g %.17g sun:0,0,1 # a sun\n",
             uv0[0], uv0[1], uv1[0], uv1[1]);

    /* point light: l at the centroid's depth; crop box; no domain */
    vsi_colmap_import_options_default(&o);
    o.crop = 1;
    for (int a = 0; a < 3; a++) o.crop_min[a] = -2, o.crop_max[a] = 2;
    o.crop_min[2] = 0;
    o.domain = 0;
    vsi_colmap_parse_light("point:0,0,6", &o.light, err, sizeof err);
    p = vsi_problem_new();
    st = vsi_colmap_import_buffer(m, &o, "hl.txt", hl, strlen(hl), p, NULL, &info, err, sizeof err);
    CHECK(st == VSI_OK, "point light import: %s", err);
    CHECK(!info.has_domain && info.dropped_crop > 0 && info.speculars == 2, "crop %zu", info.dropped_crop);
    /* the first highlight (no light of its own): l = P - x, x the ray's point
     * nearest the kept points' centroid; the second keeps its sun */
    double c[3] = {0, 0, 0};
    for (size_t i = 0; i < info.points_kept; i++) {
        vsi_constraint_info ci;
        vsi_get_constraint(p, i, &ci);
        CHECK(ci.kind == VSI_POINT && ci.position[2] >= 0, "a kept point outside the crop box");
        for (int a = 0; a < 3; a++) c[a] += ci.position[a] / (double)info.points_kept;
    }
    vsi_get_constraint(p, info.points_kept, &s0);
    double d = 0, l[3], ln = 0, nn = 0, nrm[3];
    for (int a = 0; a < 3; a++) d += (c[a] - s0.position[a]) * s0.direction[a];
    for (int a = 0; a < 3; a++) {
        l[a] = (a == 2 ? 6.0 : 0.0) - (s0.position[a] + d * s0.direction[a]);
        ln += l[a] * l[a];
    }
    for (int a = 0; a < 3; a++) {
        nrm[a] = l[a] / sqrt(ln) - s0.direction[a];
        nn += nrm[a] * nrm[a];
    }
    for (int a = 0; a < 3; a++)
        CHECK(fabs(s0.normal[a] - nrm[a] / sqrt(nn)) < 1e-9, "point light normal %d: %.17g vs %.17g", a,
              s0.normal[a], nrm[a] / sqrt(nn));
    vsi_problem_free(p);

    /* nothing written, nothing added on error */
    remove(out);
    p = vsi_problem_new();
    const char *bad = "img_00.jpg 10 10\nnope.jpg 1 2\n";
    vsi_colmap_import_options_default(&o);
    o.light.kind = VSI_COLMAP_LIGHT_FLASH;
    st = vsi_colmap_import_buffer(m, &o, "hl.txt", bad, strlen(bad), p, out, NULL, err, sizeof err);
    CHECK(st == VSI_ERR_INVALID_ARGUMENT && strstr(err, "hl.txt:2: no image named 'nope.jpg'"), "%s", err);
    struct stat sb;
    CHECK(stat(out, &sb) != 0, "no file after an error");
    CHECK(vsi_constraint_count(p) == 0, "nothing added after an error");
    vsi_problem_free(p);
    vsi_colmap_free(m);
}

/* ---- bad inputs ------------------------------------------------------------ */

enum op { REPLACE, TRUNCATE, TRUNC_IN, SET_U32, SET_U64, SET_F64, APPEND, HIGHLIGHTS };

typedef struct bad_case {
    const char *what;
    int binary;
    int file;       /* 0 cameras, 1 images, 2 points3D */
    enum op op;
    const char *text; /* REPLACE / APPEND / HIGHLIGHTS */
    size_t at;        /* TRUNCATE: new length; SET_*: offset */
    double value;     /* SET_* */
    const char *light; /* HIGHLIGHTS: the --light, NULL for none */
    const char *expect;
} bad_case;

static const bad_case BAD[] = {
    {"PINHOLE with 3 parameters", 0, 0, REPLACE, "1 PINHOLE 640 480 500 500 320\n", 0, 0, NULL,
     "cameras.txt:1: camera model PINHOLE needs 4 parameters, got 3"},
    {"unknown camera model", 0, 0, REPLACE, "1 FOO 640 480 1 2 3\n", 0, 0, NULL,
     "cameras.txt:1: unknown camera model 'FOO'"},
    {"unsupported camera model", 0, 0, REPLACE, "1 OPENCV_FISHEYE 640 480 500 500 320 240 0 0 0 0\n", 0, 0,
     NULL, "cameras.txt:1: camera model OPENCV_FISHEYE is not supported"},
    {"NaN focal length", 0, 0, REPLACE, "# c\n1 SIMPLE_PINHOLE 640 480 nan 320 240\n", 0, 0, NULL,
     "cameras.txt:2: field 5 (f) 'nan' is not a finite number"},
    {"negative focal length", 0, 0, REPLACE, "1 SIMPLE_PINHOLE 640 480 -5 320 240\n", 0, 0, NULL,
     "cameras.txt:1: camera 1: focal length f = -5 must be positive"},
    {"camera id twice", 0, 0, REPLACE, "1 SIMPLE_PINHOLE 640 480 5 320 240\n1 SIMPLE_PINHOLE 640 480 5 320 240\n",
     0, 0, NULL, "cameras.txt: camera 1 is defined twice (line 1 and 2)"},
    {"no cameras", 0, 0, REPLACE, "# nothing\n", 0, 0, NULL, "cameras.txt: no cameras"},
    {"width not an integer", 0, 0, REPLACE, "1 SIMPLE_PINHOLE 640.5 480 5 320 240\n", 0, 0, NULL,
     "cameras.txt:1: field 3 (WIDTH) '640.5' is not an unsigned integer"},
    {"binary byte in a text file", 0, 0, REPLACE, "1 SIMPLE_PINHOLE 640\x01 480 5 320 240\n", 0, 0, NULL,
     "cameras.txt:1: binary data (byte 0x01 in column 21 is not text)"},
    {"image names an unknown camera", 0, 1, REPLACE, "1 1 0 0 0 0 0 5 99 a.jpg\n\n", 0, 0, NULL,
     "images.txt:1: image 1 names camera 99, which cameras.txt does not define"},
    {"non-unit quaternion", 0, 1, REPLACE, "1 1 0 0 0.1 0 0 5 1 a.jpg\n\n", 0, 0, NULL,
     "images.txt:1: image 1: quaternion (1, 0, 0, 0.1) has length 1.00498756, not 1 (tolerance 1e-6)"},
    {"image line with 9 fields", 0, 1, REPLACE, "1 1 0 0 0 0 0 5 1\n\n", 0, 0, NULL,
     "images.txt:1: an image needs IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME (10 fields), got 9"},
    {"image without its POINTS2D line", 0, 1, REPLACE, "1 1 0 0 0 0 0 5 1 a.jpg\n", 0, 0, NULL,
     "images.txt:1: image 1 has no POINTS2D line"},
    {"POINTS2D not in triples", 0, 1, REPLACE, "1 1 0 0 0 0 0 5 1 a.jpg\n1 2 3 4\n", 0, 0, NULL,
     "images.txt:2: image 1's POINTS2D line needs X Y POINT3D_ID triples, got 4 fields"},
    {"two images with one name", 0, 1, REPLACE, "1 1 0 0 0 0 0 5 1 a.jpg\n\n2 1 0 0 0 0 0 6 1 a.jpg\n\n", 0, 0,
     NULL, "images.txt: images 1 and 2 have the same name 'a.jpg' (line 1 and 3)"},
    {"track names an unknown image", 0, 2, REPLACE, "1 0 0 0 1 2 3 0.5 10 0 77 1\n", 0, 0, NULL,
     "points3D.txt:1: point 1's track names image 77, which images.txt does not define"},
    {"odd track", 0, 2, REPLACE, "1 0 0 0 1 2 3 0.5 10\n", 0, 0, NULL,
     "points3D.txt:1: a point needs POINT3D_ID X Y Z R G B ERROR and (IMAGE_ID POINT2D_IDX) pairs, got 9 fields"},
    {"colour above 255", 0, 2, REPLACE, "1 0 0 0 256 2 3 0.5 10 0\n", 0, 0, NULL,
     "points3D.txt:1: field 5 (R) '256' is out of range (at most 255)"},
    {"point coordinate 1e308", 0, 2, REPLACE, "1 1e308 0 0 1 2 3 0.5 10 0\n", 0, 0, NULL,
     "points3D.txt:1: field 2 (X) '1e308' is out of range (|x| > 1e15)"},
    {"cameras.bin ends inside a camera", 1, 0, TRUNCATE, NULL, 240, 0, NULL,
     "cameras.bin: truncated at byte 240 (reading camera 5 of 5)"},
    {"cameras.bin ends inside the parameters", 1, 0, TRUNCATE, NULL, 300, 0, NULL,
     "cameras.bin: truncated at byte 300 (reading camera 5's 8 parameters)"},
    {"cameras.bin: empty", 1, 0, TRUNCATE, NULL, 0, 0, NULL,
     "cameras.bin: truncated at byte 0 (reading the number of cameras)"},
    {"cameras.bin: a count the file cannot hold", 1, 0, SET_U64, NULL, 0, 1e12, NULL,
     "cameras.bin: byte 0: 1000000000000 cameras need at least 24 bytes each, the file has"},
    {"cameras.bin: model FOV (7)", 1, 0, SET_U32, NULL, 12, 7, NULL,
     "cameras.bin: byte 8: camera 1: camera model FOV (id 7) is not supported"},
    {"cameras.bin: model id 99", 1, 0, SET_U32, NULL, 12, 99, NULL,
     "cameras.bin: byte 8: camera 1: unknown camera model id 99"},
    {"images.bin: NaN in the pose", 1, 1, SET_F64, NULL, 12, NAN, NULL,
     "images.bin: byte 12: image 10's pose: nan is not a finite number"},
    {"images.bin: ends inside a name", 1, 1, TRUNC_IN, "img_06.jpg", 5, 0, NULL,
     "(reading image 28's name: no terminating NUL)"},
    {"images.bin: a 2D point count the file cannot hold", 1, 1, SET_U64, NULL, 8 + 4 + 56 + 4 + 11, 1e15,
     NULL, "2D points need at least 24 bytes each"},
    {"images.bin: unknown camera", 1, 1, SET_U32, NULL, 8 + 4 + 56, 42, NULL,
     "images.bin: byte 8: image 10 names camera 42, which cameras.bin does not define"},
    {"points3D.bin: bytes after the last point", 1, 2, APPEND, "xyz", 0, 0, NULL,
     "points3D.bin: 3 bytes after the last record"},
    {"points3D.bin: a track length the file cannot hold", 1, 2, SET_U64, NULL, 8 + 8 + 24 + 3 + 8, 1e9,
     NULL, "track elements need at least 8 bytes each"},
    {"highlight in an unknown image", 0, 3, HIGHLIGHTS, "img_00.jpg 100 100\nnope.jpg 1 2\n", 0, 0, "flash",
     "hl.txt:2: no image named 'nope.jpg' in the model"},
    {"highlight with 2 fields", 0, 3, HIGHLIGHTS, "img_00.jpg 100\n", 0, 0, "flash",
     "hl.txt:1: a highlight needs IMAGE_NAME U V [LIGHT], got 2 fields"},
    {"highlight outside the image", 0, 3, HIGHLIGHTS, "img_00.jpg 700 100\n", 0, 0, "flash",
     "hl.txt:1: pixel (700, 100) is outside image img_00.jpg (640 x 480"},
    {"highlight without a light", 0, 3, HIGHLIGHTS, "img_00.jpg 100 100\n", 0, 0, NULL,
     "hl.txt:1: no light for this highlight"},
    {"highlight with an unknown light", 0, 3, HIGHLIGHTS, "img_00.jpg 100 100 laser\n", 0, 0, "flash",
     "hl.txt:1: light 'laser': expected flash, sun:X,Y,Z or point:X,Y,Z"},
    {"the same highlight twice", 0, 3, HIGHLIGHTS, "img_00.jpg 100 100\n# x\nimg_00.jpg 100 100\n", 0, 0,
     "flash", "hl.txt:3: the same highlight as on line 1 (same ray and light)"},
    {"highlight with a NaN pixel", 0, 3, HIGHLIGHTS, "img_00.jpg nan 100\n", 0, 0, "flash",
     "hl.txt:1: field 2 (U) 'nan' is not a finite number"},
    {"an empty highlights file", 0, 3, HIGHLIGHTS, "# none\n", 0, 0, "flash", "hl.txt: no highlights"},
};

static void put_le(unsigned char *p, uint64_t v, int n)
{
    for (int i = 0; i < n; i++) p[i] = (unsigned char)(v >> (8 * i));
}

static int run_bad(const bad_case *c, int verbose)
{
    synth_buf b[3];
    syn_model(c->binary, b);
    synth_buf *f = &b[c->file < 3 ? c->file : 0];
    switch (c->op) {
    case REPLACE:
        f->n = 0;
        sb_put(f, c->text, strlen(c->text));
        break;
    case TRUNCATE: f->n = c->at; break;
    case TRUNC_IN: /* inside the last occurrence of text */
        for (size_t k = f->n - strlen(c->text); k > 0; k--)
            if (memcmp(f->d + k, c->text, strlen(c->text)) == 0) {
                f->n = k + c->at;
                break;
            }
        break;
    case SET_U32: put_le(f->d + c->at, (uint64_t)c->value, 4); break;
    case SET_U64: put_le(f->d + c->at, (uint64_t)c->value, 8); break;
    case SET_F64: {
        uint64_t bits;
        double v = c->value;
        memcpy(&bits, &v, 8);
        put_le(f->d + c->at, bits, 8);
        break;
    }
    case APPEND: sb_put(f, c->text, strlen(c->text)); break;
    case HIGHLIGHTS: break;
    }
    char err[1024] = "";
    vsi_status st;
    vsi_colmap *m = read_mem(c->binary, b, err, sizeof err, &st);
    syn_free(b);
    if (c->op == HIGHLIGHTS && m) {
        vsi_colmap_import_options o;
        vsi_colmap_import_options_default(&o);
        if (c->light) vsi_colmap_parse_light(c->light, &o.light, err, sizeof err);
        vsi_problem *p = vsi_problem_new();
        st = vsi_colmap_import_buffer(m, &o, "hl.txt", c->text, strlen(c->text), p, NULL, NULL, err,
                                      sizeof err);
        CHECK(vsi_constraint_count(p) == 0, "%s: constraints added on error", c->what);
        vsi_problem_free(p);
    } else {
        CHECK(m == NULL, "%s: a model on error", c->what);
    }
    vsi_colmap_free(m);
    int ok = st != VSI_OK && strstr(err, c->expect) != NULL;
    CHECK(ok, "%s: status %d, message\n    %s\n  expected to contain\n    %s", c->what, (int)st, err,
          c->expect);
    if (verbose) printf("| %s | `%s` |\n", c->what, err);
    return ok;
}

static void test_dirs(int verbose)
{
    char d[400], err[1024];
    vsi_colmap *m = NULL;
    snprintf(d, sizeof d, "%s/empty", g_tmp);
    mkdir(d, 0755);
    vsi_status st = vsi_colmap_read_dir(d, &m, err, sizeof err);
    CHECK(st == VSI_ERR_IO && strstr(err, "empty: no COLMAP model here (cameras, images and points3D as .bin or .txt)"),
          "empty dir: %s", err);
    if (verbose) printf("| an empty model directory | `%s` |\n", err);
    snprintf(d, sizeof d, "%s/partial", g_tmp);
    mkdir(d, 0755);
    write_file(d, "cameras.txt", "1 SIMPLE_PINHOLE 640 480 5 320 240\n", 35);
    write_file(d, "points3D.txt", "", 0);
    st = vsi_colmap_read_dir(d, &m, err, sizeof err);
    CHECK(st == VSI_ERR_IO && strstr(err, "partial/images.txt: missing (the model has ") &&
              strstr(err, "partial/cameras.txt)"),
          "partial: %s", err);
    if (verbose) printf("| a model directory without images.txt | `%s` |\n", err);
    snprintf(d, sizeof d, "%s/text/cameras.txt", g_tmp);
    st = vsi_colmap_read_dir(d, &m, err, sizeof err);
    CHECK(st == VSI_ERR_IO && strstr(err, "not a directory"), "file as dir: %s", err);
    CHECK(m == NULL, "no model");
    if (verbose) printf("| a file given as the model directory | `%s` |\n", err);
    /* no point passes the filters */
    snprintf(d, sizeof d, "%s/text", g_tmp);
    st = vsi_colmap_read_dir(d, &m, err, sizeof err);
    vsi_colmap_import_options o;
    vsi_colmap_import_options_default(&o);
    o.min_track_length = 100;
    o.model_name = d;
    st = vsi_colmap_import(m, &o, NULL, NULL, NULL, err, sizeof err);
    CHECK(st == VSI_ERR_INVALID_ARGUMENT && strstr(err, "no point passes the filters (20 read: 20 with a track shorter than 100 images"),
          "filters: %s", err);
    if (verbose) printf("| filters that keep no point (`--min-track 100`) | `%s` |\n", err);
    vsi_colmap_free(m);
}

int main(int argc, char **argv)
{
    if (argc == 3 && strcmp(argv[1], "--write-model") == 0) { /* for colmap_cli_test.sh */
        char d[600];
        mkdir(argv[2], 0755);
        snprintf(d, sizeof d, "%s/text", argv[2]);
        write_model(d, 0);
        snprintf(d, sizeof d, "%s/bin", argv[2]);
        write_model(d, 1);
        return 0;
    }
    int verbose = argc > 1 && strcmp(argv[1], "--table") == 0;
    const char *base = getenv("TMPDIR");
    snprintf(g_tmp, sizeof g_tmp, "%s/vsi-test-colmap-%ld", base && *base ? base : "/tmp", (long)getpid());
    mkdir(g_tmp, 0755);
    test_same_model();
    test_rays();
    test_import();
    size_t nbad = sizeof BAD / sizeof BAD[0], passed = 0;
    for (size_t i = 0; i < nbad; i++) passed += (size_t)run_bad(&BAD[i], verbose);
    test_dirs(verbose);
    printf("colmap: %zu of %zu bad inputs refused with their message (+4 directory/filter cases)\n",
           passed, nbad);
    char cmd[400];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_tmp);
    if (system(cmd) != 0) fprintf(stderr, "could not remove %s\n", g_tmp);
    printf("colmap: %d checks, %d failures\n", g_checks, g_failures);
    return g_failures ? 1 : 0;
}
