/*
 * colmap.c — COLMAP sparse models (text and binary) and their import as
 * constraints (declared in vsi.h, "Photographs (COLMAP)"; the workflow is
 * docs/photographs.md).
 *
 * Files are read whole into memory, then parsed from there: text a line at
 * a time (no length limit: an image's POINTS2D line can be long), binary
 * with bounds-checked little-endian reads. Every count in a binary file is
 * checked against the bytes left before anything is allocated for it.
 */
#define _POSIX_C_SOURCE 200809L /* fileno, fstat, getpid */

#include "message.h"
#include "vsi.h"

#include "io/image.h"

#include <errno.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

/* ---- messages ------------------------------------------------------------ */

/* A token as shown in a message: at most 40 bytes, "..." when cut, bytes that
 * are not printable ASCII as '?'. */
static const char *shown(const char *tok, size_t n, char buf[48]) {
    size_t lim = n > 40 ? 40 : n, k;
    for (k = 0; k < lim; k++) {
        unsigned char c = (unsigned char)tok[k];
        buf[k] = c >= 0x20 && c < 0x7f ? (char)c : '?';
    }
    if (n > lim)
        memcpy(buf + k, "...", 4);
    else
        buf[k] = '\0';
    return buf;
}

/* ---- models and their parameters ----------------------------------------- */

static const char *const MODEL_NAMES[] = {"SIMPLE_PINHOLE",
                                          "PINHOLE",
                                          "SIMPLE_RADIAL",
                                          "RADIAL",
                                          "OPENCV",
                                          "OPENCV_FISHEYE",
                                          "FULL_OPENCV",
                                          "FOV",
                                          "SIMPLE_RADIAL_FISHEYE",
                                          "RADIAL_FISHEYE",
                                          "THIN_PRISM_FISHEYE",
                                          "RAD_TAN_THIN_PRISM_FISHEYE"};
enum { N_MODEL_NAMES = sizeof MODEL_NAMES / sizeof MODEL_NAMES[0], N_SUPPORTED = 5 };

static const struct model_spec {
    int nparams;
    const char *params[8];
} MODELS[N_SUPPORTED] = {
    {3, {"f", "cx", "cy"}},
    {4, {"fx", "fy", "cx", "cy"}},
    {4, {"f", "cx", "cy", "k"}},
    {5, {"f", "cx", "cy", "k1", "k2"}},
    {8, {"fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"}},
};

static const char SUPPORTED[] = "SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL or OPENCV";

const char *vsi_colmap_model_name(int model_id) {
    return model_id >= 0 && model_id < (int)N_MODEL_NAMES ? MODEL_NAMES[model_id] : NULL;
}

/* Focal lengths and principal point of a camera. */
static void intrinsics(const vsi_colmap_camera *c, double *fx, double *fy, double *cx, double *cy) {
    const double *p = c->params;
    if (c->model == VSI_COLMAP_PINHOLE || c->model == VSI_COLMAP_OPENCV) {
        *fx = p[0], *fy = p[1], *cx = p[2], *cy = p[3];
    } else {
        *fx = *fy = p[0], *cx = p[1], *cy = p[2];
    }
}

/* Checks a camera's parameters (where: "FILE:LINE" or "FILE: byte N"). */
static int check_camera(const vsi_colmap_camera *c, const char *where, char *err, size_t errlen) {
    const struct model_spec *ms = &MODELS[c->model];
    if (c->width < 1 || c->height < 1 || c->width > 1000000 || c->height > 1000000) {
        vsiio_set_err(err, errlen, "%s: camera %u: image size %llux%llu is not within 1..1000000",
                      where, c->id, (unsigned long long)c->width, (unsigned long long)c->height);
        return 0;
    }
    for (int i = 0; i < ms->nparams; i++) {
        double v = c->params[i];
        if (!isfinite(v) || fabs(v) > VSI_PARSE_MAX_ABS) {
            vsiio_set_err(err, errlen,
                          "%s: camera %u: parameter %s = %g is not a finite number of at most 1e15",
                          where, c->id, ms->params[i], v);
            return 0;
        }
    }
    double fx, fy, cx, cy;
    intrinsics(c, &fx, &fy, &cx, &cy);
    if (!(fx > 0) || !(fy > 0)) {
        vsiio_set_err(err, errlen, "%s: camera %u: focal length %s = %.17g must be positive", where,
                      c->id, !(fx > 0) ? ms->params[0] : "fy", !(fx > 0) ? fx : fy);
        return 0;
    }
    return 1;
}

/* ---- geometry ------------------------------------------------------------ */

/* R (row-major) of the unit quaternion (w, x, y, z), as Eigen and COLMAP. */
static void quat_to_R(const double q[4], double R[9]) {
    double w = q[0], x = q[1], y = q[2], z = q[3];
    R[0] = 1 - 2 * (y * y + z * z), R[1] = 2 * (x * y - w * z), R[2] = 2 * (x * z + w * y);
    R[3] = 2 * (x * y + w * z), R[4] = 1 - 2 * (x * x + z * z), R[5] = 2 * (y * z - w * x);
    R[6] = 2 * (x * z - w * y), R[7] = 2 * (y * z + w * x), R[8] = 1 - 2 * (x * x + y * y);
}

/* Normalises q and sets R and the centre; 0 if |q| is not 1 within 1e-6. */
static int set_pose(vsi_colmap_image *im, const char *where, char *err, size_t errlen) {
    double n =
        sqrt(im->q[0] * im->q[0] + im->q[1] * im->q[1] + im->q[2] * im->q[2] + im->q[3] * im->q[3]);
    if (!(fabs(n - 1) <= 1e-6)) {
        vsiio_set_err(
            err, errlen,
            "%s: image %u: quaternion (%g, %g, %g, %g) has length %.9g, not 1 (tolerance 1e-6)",
            where, im->id, im->q[0], im->q[1], im->q[2], im->q[3], n);
        return 0;
    }
    for (int i = 0; i < 4; i++) im->q[i] /= n;
    quat_to_R(im->q, im->R);
    const double *R = im->R, *t = im->t;
    for (int a = 0; a < 3; a++) im->centre[a] = -(R[a] * t[0] + R[3 + a] * t[1] + R[6 + a] * t[2]);
    return 1;
}

/* COLMAP's distortion of a normalised point (x, y) -> (xd, yd), and its
 * Jacobian J = d(xd, yd)/d(x, y), row-major. */
static void distort(const vsi_colmap_camera *c, double x, double y, double *xd, double *yd,
                    double J[4]) {
    const double *p = c->params;
    double k1 = 0, k2 = 0, p1 = 0, p2 = 0;
    switch (c->model) {
    case VSI_COLMAP_SIMPLE_RADIAL: k1 = p[3]; break;
    case VSI_COLMAP_RADIAL: k1 = p[3], k2 = p[4]; break;
    case VSI_COLMAP_OPENCV: k1 = p[4], k2 = p[5], p1 = p[6], p2 = p[7]; break;
    default: break;
    }
    double x2 = x * x, y2 = y * y, xy = x * y, r2 = x2 + y2;
    double radial = k1 * r2 + k2 * r2 * r2;
    double dradial = k1 + 2 * k2 * r2; /* d radial / d r2 */
    *xd = x + x * radial + 2 * p1 * xy + p2 * (r2 + 2 * x2);
    *yd = y + y * radial + 2 * p2 * xy + p1 * (r2 + 2 * y2);
    J[0] = 1 + radial + x * dradial * 2 * x + 2 * p1 * y + p2 * 6 * x;
    J[1] = x * dradial * 2 * y + 2 * p1 * x + p2 * 2 * y;
    J[2] = y * dradial * 2 * x + 2 * p2 * y + p1 * 2 * x;
    J[3] = 1 + radial + y * dradial * 2 * y + 2 * p2 * x + p1 * 6 * y;
}

vsi_status vsi_colmap_project(const vsi_colmap_camera *cam, const vsi_colmap_image *img,
                              const double X[3], double uv[2]) {
    if (!cam || !img || !X || !uv) return VSI_ERR_INVALID_ARGUMENT;
    const double *R = img->R;
    double xc[3];
    for (int a = 0; a < 3; a++)
        xc[a] = R[3 * a] * X[0] + R[3 * a + 1] * X[1] + R[3 * a + 2] * X[2] + img->t[a];
    if (!(xc[2] > 0)) return VSI_ERR_INVALID_ARGUMENT;
    double xd, yd, J[4], fx, fy, cx, cy;
    distort(cam, xc[0] / xc[2], xc[1] / xc[2], &xd, &yd, J);
    intrinsics(cam, &fx, &fy, &cx, &cy);
    uv[0] = fx * xd + cx;
    uv[1] = fy * yd + cy;
    return VSI_OK;
}

vsi_status vsi_colmap_backproject(const vsi_colmap_camera *cam, const vsi_colmap_image *img,
                                  double u, double v, double origin[3], double dir[3], char *err,
                                  size_t errlen) {
    if (!cam || !img || !origin || !dir || !isfinite(u) || !isfinite(v)) {
        vsiio_set_err(err, errlen, "backproject: bad argument");
        return VSI_ERR_INVALID_ARGUMENT;
    }
    double fx, fy, cx, cy;
    intrinsics(cam, &fx, &fy, &cx, &cy);
    const double tx = (u - cx) / fx, ty = (v - cy) / fy;
    double x = tx, y = ty;
    if (cam->model != VSI_COLMAP_SIMPLE_PINHOLE && cam->model != VSI_COLMAP_PINHOLE) {
        /* Newton's method on distort(x, y) = (tx, ty), from (tx, ty). */
        const double tol = 1e-12 * fmax(1.0, fmax(fabs(tx), fabs(ty)));
        int ok = 0;
        for (int it = 0; it < 100; it++) {
            double xd, yd, J[4];
            distort(cam, x, y, &xd, &yd, J);
            double rx = xd - tx, ry = yd - ty;
            double det = J[0] * J[3] - J[1] * J[2];
            int done = fabs(rx) <= tol && fabs(ry) <= tol;
            if (!(fabs(det) > 1e-300) || !isfinite(det)) break;
            /* one step more once within tol: Newton then lands at rounding level */
            x -= (J[3] * rx - J[1] * ry) / det;
            y -= (J[0] * ry - J[2] * rx) / det;
            if (done) {
                /* past the fold the map reverses along an axis: J is not near I */
                ok = det > 0 && J[0] > 0 && J[3] > 0 ? 1 : -1;
                break;
            }
            if (!isfinite(x) || !isfinite(y) || fabs(x) > 1e6 || fabs(y) > 1e6) break;
        }
        if (ok <= 0) {
            vsiio_set_err(
                err, errlen, "pixel (%.9g, %.9g) of image %s: %s", u, v, img->name,
                ok < 0 ? "lies beyond the fold of the camera's distortion (no unique ray)"
                       : "undistortion does not converge in 100 Newton steps (distortion too "
                         "strong there)");
            return VSI_ERR_NUMERICAL;
        }
    }
    if (!isfinite(x) || !isfinite(y)) {
        vsiio_set_err(err, errlen,
                      "pixel (%.9g, %.9g) of image %s maps to no finite ray (focal length %g)", u,
                      v, img->name, fx < fy ? fx : fy);
        return VSI_ERR_NUMERICAL;
    }
    /* (x, y, 1) scaled to at most 1 first, so that its length cannot overflow */
    const double s = fmax(1.0, fmax(fabs(x), fabs(y)));
    const double *R = img->R;
    double d[3];
    for (int a = 0; a < 3; a++) d[a] = R[a] * (x / s) + R[3 + a] * (y / s) + R[6 + a] / s;
    double n = sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]);
    for (int a = 0; a < 3; a++) {
        dir[a] = d[a] / n;
        origin[a] = img->centre[a];
    }
    return VSI_OK;
}

/* ---- text input ---------------------------------------------------------- */

typedef struct text_in {
    const char *name;
    const char *data;
    size_t len, pos, line;
} text_in;

typedef struct tokens {
    char **tok;
    size_t *tlen;
    size_t n, cap;
    char *buf; /* the line, NUL-split */
    size_t bufcap;
} tokens;

static void tokens_free(tokens *t) {
    free(t->tok);
    free(t->tlen);
    free(t->buf);
    memset(t, 0, sizeof *t);
}

enum { NEXT_EOF = 0, NEXT_LINE = 1, NEXT_ERROR = -1, NEXT_OOM = -2 };

/* The next line of in, split into tokens (a comment line gives n = 0 and
 * *comment = 1). */
static int next_line(text_in *in, tokens *t, int *comment, char *err, size_t errlen) {
    if (in->pos >= in->len) return NEXT_EOF;
    in->line++;
    const char *s = in->data + in->pos;
    size_t rest = in->len - in->pos;
    const char *nl = memchr(s, '\n', rest);
    size_t n = nl ? (size_t)(nl - s) : rest;
    in->pos += nl ? n + 1 : n;
    if (n > 0 && s[n - 1] == '\r') n--;
    if (in->line == 1 && n >= 3 && memcmp(s, "\xEF\xBB\xBF", 3) == 0) s += 3, n -= 3;
    for (size_t k = 0; k < n; k++) {
        unsigned char c = (unsigned char)s[k];
        if ((c < 0x20 && c != '\t') || c == 0x7f) {
            vsiio_set_err(err, errlen,
                          "%s:%zu: binary data (byte 0x%02x in column %zu is not text)", in->name,
                          in->line, (unsigned)c, k + 1);
            return NEXT_ERROR;
        }
    }
    if (t->bufcap < n + 1) {
        char *nb = realloc(t->buf, n + 1);
        if (!nb) return NEXT_OOM;
        t->buf = nb;
        t->bufcap = n + 1;
    }
    memcpy(t->buf, s, n);
    t->buf[n] = '\0';
    t->n = 0;
    size_t k = 0;
    while (k < n && (t->buf[k] == ' ' || t->buf[k] == '\t')) k++;
    *comment = k < n && t->buf[k] == '#';
    if (*comment) return NEXT_LINE;
    while (k < n) {
        size_t st = k;
        while (k < n && t->buf[k] != ' ' && t->buf[k] != '\t') k++;
        if (t->n == t->cap) {
            size_t nc = t->cap ? t->cap * 2 : 32;
            char **ntok = realloc(t->tok, nc * sizeof *ntok);
            if (!ntok) return NEXT_OOM;
            t->tok = ntok;
            size_t *nlen = realloc(t->tlen, nc * sizeof *nlen);
            if (!nlen) return NEXT_OOM;
            t->tlen = nlen;
            t->cap = nc;
        }
        t->tok[t->n] = t->buf + st;
        t->tlen[t->n++] = k - st;
        if (k < n) t->buf[k++] = '\0';
        while (k < n && (t->buf[k] == ' ' || t->buf[k] == '\t')) k++;
    }
    return NEXT_LINE;
}

/* A decimal number field (1-based field index i, named what). */
static int num_field(const text_in *in, const char *tok, int i, const char *what, double *out,
                     char *err, size_t errlen) {
    const char *why = NULL;
    switch (vsi_parse_number(tok, out)) {
    case VSI_NUMBER_OK: return 1;
    case VSI_NUMBER_SYNTAX: why = "is not a number"; break;
    case VSI_NUMBER_NOT_DECIMAL: why = "is not a decimal number"; break;
    case VSI_NUMBER_NOT_FINITE: why = "is not a finite number"; break;
    case VSI_NUMBER_RANGE: why = "is out of range (|x| > 1e15)"; break;
    }
    char b[48];
    vsiio_set_err(err, errlen, "%s:%zu: field %d (%s) '%s' %s", in->name, in->line, i, what,
                  shown(tok, strlen(tok), b), why);
    return 0;
}

/* An unsigned decimal integer field at most max (COLMAP's ids and counts). */
static int uint_field(const text_in *in, const char *tok, int i, const char *what, uint64_t max,
                      uint64_t *out, char *err, size_t errlen) {
    uint64_t v = 0;
    const char *s = tok;
    int ok = *s != '\0';
    for (; *s && ok; s++) {
        if (*s < '0' || *s > '9')
            ok = 0;
        else if (v > (max - (uint64_t)(*s - '0')) / 10)
            ok = -1;
        else
            v = v * 10 + (uint64_t)(*s - '0');
        if (ok < 0) break;
    }
    if (ok != 1) {
        char b[48];
        if (ok < 0)
            vsiio_set_err(err, errlen, "%s:%zu: field %d (%s) '%s' is out of range (at most %llu)",
                          in->name, in->line, i, what, shown(tok, strlen(tok), b),
                          (unsigned long long)max);
        else
            vsiio_set_err(err, errlen, "%s:%zu: field %d (%s) '%s' is not an unsigned integer",
                          in->name, in->line, i, what, shown(tok, strlen(tok), b));
        return 0;
    }
    *out = v;
    return 1;
}

/* ---- binary input -------------------------------------------------------- */

typedef struct bin_in {
    const char *name;
    const unsigned char *data;
    size_t len, pos;
} bin_in;

static int bin_need(bin_in *b, size_t n, const char *what, char *err, size_t errlen) {
    if (b->len - b->pos >= n) return 1;
    vsiio_set_err(err, errlen, "%s: truncated at byte %zu (reading %s)", b->name, b->len, what);
    return 0;
}

static uint64_t le(const unsigned char *p, int n) {
    uint64_t v = 0;
    for (int i = n - 1; i >= 0; i--) v = (v << 8) | p[i];
    return v;
}

static int rd_u32(bin_in *b, uint32_t *out, const char *what, char *err, size_t errlen) {
    if (!bin_need(b, 4, what, err, errlen)) return 0;
    *out = (uint32_t)le(b->data + b->pos, 4);
    b->pos += 4;
    return 1;
}

static int rd_u64(bin_in *b, uint64_t *out, const char *what, char *err, size_t errlen) {
    if (!bin_need(b, 8, what, err, errlen)) return 0;
    *out = le(b->data + b->pos, 8);
    b->pos += 8;
    return 1;
}

/* n doubles, each finite and |x| <= 1e15. */
static int rd_doubles(bin_in *b, double *out, int n, const char *what, char *err, size_t errlen) {
    if (!bin_need(b, (size_t)n * 8, what, err, errlen)) return 0;
    for (int i = 0; i < n; i++) {
        uint64_t bits = le(b->data + b->pos + 8 * (size_t)i, 8);
        memcpy(&out[i], &bits, 8);
        if (!isfinite(out[i]) || fabs(out[i]) > VSI_PARSE_MAX_ABS) {
            vsiio_set_err(err, errlen,
                          "%s: byte %zu: %s: %g is not a finite number of at most 1e15", b->name,
                          b->pos + 8 * (size_t)i, what, out[i]);
            return 0;
        }
    }
    b->pos += (size_t)n * 8;
    return 1;
}

/* A count of items of at least min_size bytes each must fit in what is left. */
static int check_count(bin_in *b, uint64_t count, size_t min_size, const char *items, char *err,
                       size_t errlen) {
    uint64_t left = b->len - b->pos;
    if (count <= left / min_size) return 1;
    vsiio_set_err(err, errlen,
                  "%s: byte %zu: %llu %s need at least %llu bytes each, the file has %llu left",
                  b->name, b->pos - 8, (unsigned long long)count, items,
                  (unsigned long long)min_size, (unsigned long long)left);
    return 0;
}

static int bin_end(const bin_in *b, char *err, size_t errlen) {
    if (b->pos == b->len) return 1;
    vsiio_set_err(err, errlen, "%s: %zu bytes after the last record (from byte %zu)", b->name,
                  b->len - b->pos, b->pos);
    return 0;
}

/* ---- the model ----------------------------------------------------------- */

typedef struct reading {
    vsi_colmap *m;
    const char *names[3];
    char *err;
    size_t errlen;
    size_t cam_cap, img_cap, pt_cap;
} reading;

static int cmp_camera(const void *a, const void *b) {
    const vsi_colmap_camera *x = a, *y = b;
    if (x->id != y->id) return x->id < y->id ? -1 : 1;
    return x->source < y->source ? -1 : x->source > y->source;
}

static int cmp_image(const void *a, const void *b) {
    const vsi_colmap_image *x = a, *y = b;
    if (x->id != y->id) return x->id < y->id ? -1 : 1;
    return x->source < y->source ? -1 : x->source > y->source;
}

static int cmp_point(const void *a, const void *b) {
    const vsi_colmap_point *x = a, *y = b;
    if (x->id != y->id) return x->id < y->id ? -1 : 1;
    return x->source < y->source ? -1 : x->source > y->source;
}

static int cmp_image_name(const void *a, const void *b) {
    const vsi_colmap_image *x = *(const vsi_colmap_image *const *)a,
                           *y = *(const vsi_colmap_image *const *)b;
    int c = strcmp(x->name, y->name);
    if (c) return c;
    return x->source < y->source ? -1 : x->source > y->source;
}

/* "line N" or "byte N" of a source position. */
static const char *src_word(const vsi_colmap *m) { return m->binary ? "byte" : "line"; }

static int grow(void **arr, size_t *cap, size_t need, size_t size) {
    if (need <= *cap) return 1;
    size_t nc = *cap ? *cap * 2 : 16;
    while (nc < need) nc *= 2;
    void *na = realloc(*arr, nc * size);
    if (!na) return 0;
    *arr = na;
    *cap = nc;
    return 1;
}

static vsi_status oom(reading *r) {
    vsiio_set_err(r->err, r->errlen, "out of memory reading the COLMAP model");
    return VSI_ERR_OUT_OF_MEMORY;
}

static vsi_status finish_cameras(reading *r) {
    vsi_colmap *m = r->m;
    if (m->ncameras == 0) {
        vsiio_set_err(r->err, r->errlen, "%s: no cameras", r->names[0]);
        return VSI_ERR_INVALID_ARGUMENT;
    }
    qsort(m->cameras, m->ncameras, sizeof *m->cameras, cmp_camera);
    for (size_t i = 1; i < m->ncameras; i++)
        if (m->cameras[i].id == m->cameras[i - 1].id) {
            vsiio_set_err(r->err, r->errlen, "%s: camera %u is defined twice (%s %zu and %zu)",
                          r->names[0], m->cameras[i].id, src_word(m), m->cameras[i - 1].source,
                          m->cameras[i].source);
            return VSI_ERR_INVALID_ARGUMENT;
        }
    return VSI_OK;
}

static size_t find_camera_index(const vsi_colmap *m, uint32_t id) {
    size_t lo = 0, hi = m->ncameras;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (m->cameras[mid].id < id)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo < m->ncameras && m->cameras[lo].id == id ? lo : (size_t)-1;
}

static const vsi_colmap_image *find_image_id(const vsi_colmap *m, uint32_t id) {
    size_t lo = 0, hi = m->nimages;
    while (lo < hi) {
        size_t mid = lo + (hi - lo) / 2;
        if (m->images[mid].id < id)
            lo = mid + 1;
        else
            hi = mid;
    }
    return lo < m->nimages && m->images[lo].id == id ? &m->images[lo] : NULL;
}

static vsi_status finish_images(reading *r) {
    vsi_colmap *m = r->m;
    if (m->nimages == 0) {
        vsiio_set_err(r->err, r->errlen, "%s: no images", r->names[1]);
        return VSI_ERR_INVALID_ARGUMENT;
    }
    qsort(m->images, m->nimages, sizeof *m->images, cmp_image);
    for (size_t i = 1; i < m->nimages; i++)
        if (m->images[i].id == m->images[i - 1].id) {
            vsiio_set_err(r->err, r->errlen, "%s: image %u is defined twice (%s %zu and %zu)",
                          r->names[1], m->images[i].id, src_word(m), m->images[i - 1].source,
                          m->images[i].source);
            return VSI_ERR_INVALID_ARGUMENT;
        }
    const vsi_colmap_image **idx = malloc(m->nimages * sizeof *idx);
    if (!idx) return oom(r);
    for (size_t i = 0; i < m->nimages; i++) idx[i] = &m->images[i];
    qsort(idx, m->nimages, sizeof *idx, cmp_image_name);
    vsi_status st = VSI_OK;
    for (size_t i = 1; i < m->nimages && st == VSI_OK; i++) {
        const vsi_colmap_image *a = idx[i - 1], *b = idx[i];
        if (strcmp(a->name, b->name) == 0) {
            char sb[48];
            vsiio_set_err(r->err, r->errlen,
                          "%s: images %u and %u have the same name '%s' (%s %zu and %zu)",
                          r->names[1], a->id, b->id, shown(a->name, strlen(a->name), sb),
                          src_word(m), a->source, b->source);
            st = VSI_ERR_INVALID_ARGUMENT;
        }
    }
    free(idx);
    return st;
}

static vsi_status finish_points(reading *r) {
    vsi_colmap *m = r->m;
    if (m->npoints > 1) qsort(m->points, m->npoints, sizeof *m->points, cmp_point);
    for (size_t i = 1; i < m->npoints; i++)
        if (m->points[i].id == m->points[i - 1].id) {
            vsiio_set_err(r->err, r->errlen, "%s: point %llu is defined twice (%s %zu and %zu)",
                          r->names[2], (unsigned long long)m->points[i].id, src_word(m),
                          m->points[i - 1].source, m->points[i].source);
            return VSI_ERR_INVALID_ARGUMENT;
        }
    return VSI_OK;
}

/* A camera model named in cameras.txt. */
static int model_by_name(const text_in *in, const char *tok, int *model, char *err, size_t errlen) {
    for (int i = 0; i < (int)N_MODEL_NAMES; i++)
        if (strcmp(tok, MODEL_NAMES[i]) == 0) {
            if (i >= N_SUPPORTED) {
                vsiio_set_err(err, errlen,
                              "%s:%zu: camera model %s is not supported (vsi reads %s)", in->name,
                              in->line, MODEL_NAMES[i], SUPPORTED);
                return 0;
            }
            *model = i;
            return 1;
        }
    char b[48];
    vsiio_set_err(err, errlen, "%s:%zu: unknown camera model '%s' (vsi reads %s)", in->name,
                  in->line, shown(tok, strlen(tok), b), SUPPORTED);
    return 0;
}

static vsi_status read_cameras_text(reading *r, text_in *in, tokens *t) {
    vsi_colmap *m = r->m;
    char where[512];
    int comment, rc;
    while ((rc = next_line(in, t, &comment, r->err, r->errlen)) == NEXT_LINE) {
        if (comment || t->n == 0) continue;
        if (t->n < 4) {
            vsiio_set_err(
                r->err, r->errlen,
                "%s:%zu: a camera needs CAMERA_ID MODEL WIDTH HEIGHT PARAMS[], got %zu fields",
                in->name, in->line, t->n);
            return VSI_ERR_INVALID_ARGUMENT;
        }
        vsi_colmap_camera c;
        memset(&c, 0, sizeof c);
        uint64_t id;
        int model;
        if (!uint_field(in, t->tok[0], 1, "CAMERA_ID", UINT32_MAX, &id, r->err, r->errlen) ||
            !model_by_name(in, t->tok[1], &model, r->err, r->errlen) ||
            !uint_field(in, t->tok[2], 3, "WIDTH", UINT64_MAX, &c.width, r->err, r->errlen) ||
            !uint_field(in, t->tok[3], 4, "HEIGHT", UINT64_MAX, &c.height, r->err, r->errlen))
            return VSI_ERR_INVALID_ARGUMENT;
        c.id = (uint32_t)id;
        c.model = (vsi_colmap_camera_model)model;
        const struct model_spec *ms = &MODELS[model];
        if (t->n - 4 != (size_t)ms->nparams) {
            vsiio_set_err(r->err, r->errlen, "%s:%zu: camera model %s needs %d parameters, got %zu",
                          in->name, in->line, MODEL_NAMES[model], ms->nparams, t->n - 4);
            return VSI_ERR_INVALID_ARGUMENT;
        }
        c.nparams = ms->nparams;
        for (int i = 0; i < ms->nparams; i++)
            if (!num_field(in, t->tok[4 + i], 5 + i, ms->params[i], &c.params[i], r->err,
                           r->errlen))
                return VSI_ERR_INVALID_ARGUMENT;
        c.source = in->line;
        snprintf(where, sizeof where, "%s:%zu", in->name, in->line);
        if (!check_camera(&c, where, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        if (!grow((void **)&m->cameras, &r->cam_cap, m->ncameras + 1, sizeof c)) return oom(r);
        m->cameras[m->ncameras++] = c;
    }
    if (rc == NEXT_OOM) return oom(r);
    if (rc == NEXT_ERROR) return VSI_ERR_INVALID_ARGUMENT;
    return finish_cameras(r);
}

static vsi_status read_images_text(reading *r, text_in *in, tokens *t) {
    static const char *const F[] = {"IMAGE_ID", "QW", "QX", "QY",        "QZ",
                                    "TX",       "TY", "TZ", "CAMERA_ID", "NAME"};
    vsi_colmap *m = r->m;
    char where[512];
    int comment, rc;
    while ((rc = next_line(in, t, &comment, r->err, r->errlen)) == NEXT_LINE) {
        if (comment || t->n == 0) continue;
        if (t->n != 10) {
            vsiio_set_err(r->err, r->errlen,
                          "%s:%zu: an image needs IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME (10 "
                          "fields), got %zu",
                          in->name, in->line, t->n);
            return VSI_ERR_INVALID_ARGUMENT;
        }
        vsi_colmap_image im;
        memset(&im, 0, sizeof im);
        uint64_t id, cid;
        double v[7];
        if (!uint_field(in, t->tok[0], 1, F[0], UINT32_MAX, &id, r->err, r->errlen))
            return VSI_ERR_INVALID_ARGUMENT;
        for (int i = 0; i < 7; i++)
            if (!num_field(in, t->tok[1 + i], 2 + i, F[1 + i], &v[i], r->err, r->errlen))
                return VSI_ERR_INVALID_ARGUMENT;
        if (!uint_field(in, t->tok[8], 9, F[8], UINT32_MAX, &cid, r->err, r->errlen))
            return VSI_ERR_INVALID_ARGUMENT;
        im.id = (uint32_t)id;
        im.camera_id = (uint32_t)cid;
        memcpy(im.q, v, sizeof im.q);
        memcpy(im.t, v + 4, sizeof im.t);
        im.source = in->line;
        snprintf(where, sizeof where, "%s:%zu", in->name, in->line);
        im.camera = find_camera_index(m, im.camera_id);
        if (im.camera == (size_t)-1) {
            vsiio_set_err(r->err, r->errlen,
                          "%s: image %u names camera %u, which %s does not define", where, im.id,
                          im.camera_id, r->names[0]);
            return VSI_ERR_INVALID_ARGUMENT;
        }
        if (!set_pose(&im, where, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        size_t image_line = in->line;
        if (!grow((void **)&m->images, &r->img_cap, m->nimages + 1, sizeof im)) return oom(r);
        if (!(im.name = malloc(t->tlen[9] + 1))) return oom(r);
        memcpy(im.name, t->tok[9], t->tlen[9] + 1);
        m->images[m->nimages++] = im; /* owns the name from here; num_points2d below */
        /* The POINTS2D line follows, whatever it holds (it is empty for an
         * image without points). */
        rc = next_line(in, t, &comment, r->err, r->errlen);
        if (rc == NEXT_OOM) return oom(r);
        if (rc == NEXT_ERROR) return VSI_ERR_INVALID_ARGUMENT;
        if (rc == NEXT_EOF) {
            vsiio_set_err(
                r->err, r->errlen,
                "%s:%zu: image %u has no POINTS2D line (each image takes two lines; the second "
                "may be empty)",
                in->name, image_line, im.id);
            return VSI_ERR_INVALID_ARGUMENT;
        }
        if (comment || t->n % 3 != 0) {
            vsiio_set_err(
                r->err, r->errlen,
                "%s:%zu: image %u's POINTS2D line needs X Y POINT3D_ID triples, got %zu fields%s",
                in->name, in->line, im.id, t->n, comment ? " (a comment)" : "");
            return VSI_ERR_INVALID_ARGUMENT;
        }
        for (size_t k = 0; k < t->n; k += 3) {
            double xy;
            uint64_t pid;
            if (!num_field(in, t->tok[k], (int)(k + 1), "X", &xy, r->err, r->errlen) ||
                !num_field(in, t->tok[k + 1], (int)(k + 2), "Y", &xy, r->err, r->errlen))
                return VSI_ERR_INVALID_ARGUMENT;
            if (strcmp(t->tok[k + 2], "-1") != 0 &&
                !uint_field(in, t->tok[k + 2], (int)(k + 3), "POINT3D_ID", UINT64_MAX, &pid, r->err,
                            r->errlen))
                return VSI_ERR_INVALID_ARGUMENT;
        }
        m->images[m->nimages - 1].num_points2d = t->n / 3;
    }
    if (rc == NEXT_OOM) return oom(r);
    if (rc == NEXT_ERROR) return VSI_ERR_INVALID_ARGUMENT;
    return finish_images(r);
}

static vsi_status read_points_text(reading *r, text_in *in, tokens *t) {
    static const char *const F[] = {"POINT3D_ID", "X", "Y", "Z", "R", "G", "B", "ERROR"};
    vsi_colmap *m = r->m;
    int comment, rc;
    while ((rc = next_line(in, t, &comment, r->err, r->errlen)) == NEXT_LINE) {
        if (comment || t->n == 0) continue;
        if (t->n < 8 || (t->n - 8) % 2 != 0) {
            vsiio_set_err(
                r->err, r->errlen,
                "%s:%zu: a point needs POINT3D_ID X Y Z R G B ERROR and (IMAGE_ID POINT2D_IDX) "
                "pairs, got %zu fields",
                in->name, in->line, t->n);
            return VSI_ERR_INVALID_ARGUMENT;
        }
        vsi_colmap_point p;
        memset(&p, 0, sizeof p);
        uint64_t u;
        if (!uint_field(in, t->tok[0], 1, F[0], UINT64_MAX, &p.id, r->err, r->errlen))
            return VSI_ERR_INVALID_ARGUMENT;
        for (int i = 0; i < 3; i++)
            if (!num_field(in, t->tok[1 + i], 2 + i, F[1 + i], &p.xyz[i], r->err, r->errlen))
                return VSI_ERR_INVALID_ARGUMENT;
        for (int i = 0; i < 3; i++) {
            if (!uint_field(in, t->tok[4 + i], 5 + i, F[4 + i], 255, &u, r->err, r->errlen))
                return VSI_ERR_INVALID_ARGUMENT;
            p.rgb[i] = (uint8_t)u;
        }
        if (!num_field(in, t->tok[7], 8, F[7], &p.error, r->err, r->errlen))
            return VSI_ERR_INVALID_ARGUMENT;
        for (size_t k = 8; k < t->n; k += 2) {
            uint64_t iid, idx;
            if (!uint_field(in, t->tok[k], (int)k + 1, "IMAGE_ID", UINT32_MAX, &iid, r->err,
                            r->errlen) ||
                !uint_field(in, t->tok[k + 1], (int)k + 2, "POINT2D_IDX", UINT32_MAX, &idx, r->err,
                            r->errlen))
                return VSI_ERR_INVALID_ARGUMENT;
            if (!find_image_id(m, (uint32_t)iid)) {
                vsiio_set_err(
                    r->err, r->errlen,
                    "%s:%zu: point %llu's track names image %llu, which %s does not define",
                    in->name, in->line, (unsigned long long)p.id, (unsigned long long)iid,
                    r->names[1]);
                return VSI_ERR_INVALID_ARGUMENT;
            }
        }
        p.track_length = (t->n - 8) / 2;
        p.source = in->line;
        if (!grow((void **)&m->points, &r->pt_cap, m->npoints + 1, sizeof p)) return oom(r);
        m->points[m->npoints++] = p;
    }
    if (rc == NEXT_OOM) return oom(r);
    if (rc == NEXT_ERROR) return VSI_ERR_INVALID_ARGUMENT;
    return finish_points(r);
}

static vsi_status read_cameras_bin(reading *r, bin_in *b) {
    vsi_colmap *m = r->m;
    uint64_t n;
    char what[96], where[512];
    if (!rd_u64(b, &n, "the number of cameras", r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
    if (!check_count(b, n, 24, "cameras", r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
    if (n && !(m->cameras = calloc((size_t)n, sizeof *m->cameras))) return oom(r);
    for (uint64_t i = 0; i < n; i++) {
        vsi_colmap_camera c;
        memset(&c, 0, sizeof c);
        c.source = b->pos;
        uint32_t id, model;
        snprintf(what, sizeof what, "camera %llu of %llu", (unsigned long long)i + 1,
                 (unsigned long long)n);
        if (!rd_u32(b, &id, what, r->err, r->errlen) ||
            !rd_u32(b, &model, what, r->err, r->errlen) ||
            !rd_u64(b, &c.width, what, r->err, r->errlen) ||
            !rd_u64(b, &c.height, what, r->err, r->errlen))
            return VSI_ERR_INVALID_ARGUMENT;
        c.id = id;
        if (model >= N_SUPPORTED) {
            const char *nm = vsi_colmap_model_name((int)model);
            if (nm)
                vsiio_set_err(
                    r->err, r->errlen,
                    "%s: byte %zu: camera %u: camera model %s (id %u) is not supported (vsi "
                    "reads %s)",
                    b->name, c.source, id, nm, model, SUPPORTED);
            else
                vsiio_set_err(r->err, r->errlen,
                              "%s: byte %zu: camera %u: unknown camera model id %d (vsi reads %s)",
                              b->name, c.source, id, (int32_t)model, SUPPORTED);
            return VSI_ERR_INVALID_ARGUMENT;
        }
        c.model = (vsi_colmap_camera_model)model;
        c.nparams = MODELS[model].nparams;
        snprintf(what, sizeof what, "camera %u's %d parameters", id, c.nparams);
        if (!rd_doubles(b, c.params, c.nparams, what, r->err, r->errlen))
            return VSI_ERR_INVALID_ARGUMENT;
        snprintf(where, sizeof where, "%s: byte %zu", b->name, c.source);
        if (!check_camera(&c, where, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        m->cameras[m->ncameras++] = c;
    }
    if (!bin_end(b, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
    return finish_cameras(r);
}

static vsi_status read_images_bin(reading *r, bin_in *b) {
    vsi_colmap *m = r->m;
    uint64_t n;
    char what[96], where[512];
    if (!rd_u64(b, &n, "the number of images", r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
    if (!check_count(b, n, 4 + 56 + 4 + 1 + 8, "images", r->err, r->errlen))
        return VSI_ERR_INVALID_ARGUMENT;
    if (n && !(m->images = calloc((size_t)n, sizeof *m->images))) return oom(r);
    for (uint64_t i = 0; i < n; i++) {
        vsi_colmap_image im;
        memset(&im, 0, sizeof im);
        im.source = b->pos;
        uint32_t id;
        snprintf(what, sizeof what, "image %llu of %llu", (unsigned long long)i + 1,
                 (unsigned long long)n);
        if (!rd_u32(b, &id, what, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        im.id = id;
        snprintf(what, sizeof what, "image %u's pose", id);
        double v[7];
        if (!rd_doubles(b, v, 7, what, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        memcpy(im.q, v, sizeof im.q);
        memcpy(im.t, v + 4, sizeof im.t);
        snprintf(what, sizeof what, "image %u's camera id", id);
        if (!rd_u32(b, &im.camera_id, what, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        const unsigned char *s = b->data + b->pos;
        const unsigned char *nul = memchr(s, 0, b->len - b->pos);
        snprintf(what, sizeof what, "image %u's name", id);
        if (!nul) {
            vsiio_set_err(r->err, r->errlen,
                          "%s: truncated at byte %zu (reading %s: no terminating NUL)", b->name,
                          b->len, what);
            return VSI_ERR_INVALID_ARGUMENT;
        }
        size_t nl = (size_t)(nul - s);
        snprintf(where, sizeof where, "%s: byte %zu", b->name, im.source);
        if (nl == 0 || nl > 4096) {
            vsiio_set_err(r->err, r->errlen, "%s: image %u's name is %s", where, id,
                          nl == 0 ? "empty" : "longer than 4096 bytes");
            return VSI_ERR_INVALID_ARGUMENT;
        }
        for (size_t k = 0; k < nl; k++)
            if (s[k] < 0x20 || s[k] == 0x7f) {
                vsiio_set_err(r->err, r->errlen,
                              "%s: image %u's name holds the control byte 0x%02x", where, id,
                              (unsigned)s[k]);
                return VSI_ERR_INVALID_ARGUMENT;
            }
        b->pos += nl + 1;
        snprintf(what, sizeof what, "image %u's number of 2D points", id);
        if (!rd_u64(b, &im.num_points2d, what, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        if (!check_count(b, im.num_points2d, 24, "2D points", r->err, r->errlen))
            return VSI_ERR_INVALID_ARGUMENT;
        b->pos += (size_t)im.num_points2d * 24; /* x, y, point3D_id: not needed */
        im.camera = find_camera_index(m, im.camera_id);
        if (im.camera == (size_t)-1) {
            vsiio_set_err(r->err, r->errlen,
                          "%s: image %u names camera %u, which %s does not define", where, im.id,
                          im.camera_id, r->names[0]);
            return VSI_ERR_INVALID_ARGUMENT;
        }
        if (!set_pose(&im, where, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        if (!(im.name = malloc(nl + 1))) return oom(r);
        memcpy(im.name, s, nl + 1);
        m->images[m->nimages++] = im;
    }
    if (!bin_end(b, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
    return finish_images(r);
}

static vsi_status read_points_bin(reading *r, bin_in *b) {
    vsi_colmap *m = r->m;
    uint64_t n;
    char what[96];
    if (!rd_u64(b, &n, "the number of points", r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
    if (!check_count(b, n, 8 + 24 + 3 + 8 + 8, "points", r->err, r->errlen))
        return VSI_ERR_INVALID_ARGUMENT;
    if (n && !(m->points = calloc((size_t)n, sizeof *m->points))) return oom(r);
    for (uint64_t i = 0; i < n; i++) {
        vsi_colmap_point p;
        memset(&p, 0, sizeof p);
        p.source = b->pos;
        snprintf(what, sizeof what, "point %llu of %llu", (unsigned long long)i + 1,
                 (unsigned long long)n);
        if (!rd_u64(b, &p.id, what, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        snprintf(what, sizeof what, "point %llu's position", (unsigned long long)p.id);
        if (!rd_doubles(b, p.xyz, 3, what, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        snprintf(what, sizeof what, "point %llu's colour", (unsigned long long)p.id);
        if (!bin_need(b, 3, what, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        memcpy(p.rgb, b->data + b->pos, 3);
        b->pos += 3;
        snprintf(what, sizeof what, "point %llu's error", (unsigned long long)p.id);
        if (!rd_doubles(b, &p.error, 1, what, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        snprintf(what, sizeof what, "point %llu's track length", (unsigned long long)p.id);
        if (!rd_u64(b, &p.track_length, what, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
        if (!check_count(b, p.track_length, 8, "track elements", r->err, r->errlen))
            return VSI_ERR_INVALID_ARGUMENT;
        for (uint64_t k = 0; k < p.track_length; k++) {
            uint32_t iid = (uint32_t)le(b->data + b->pos, 4);
            if (!find_image_id(m, iid)) {
                vsiio_set_err(
                    r->err, r->errlen,
                    "%s: byte %zu: point %llu's track names image %u, which %s does not define",
                    b->name, b->pos, (unsigned long long)p.id, iid, r->names[1]);
                return VSI_ERR_INVALID_ARGUMENT;
            }
            b->pos += 8;
        }
        m->points[m->npoints++] = p;
    }
    if (!bin_end(b, r->err, r->errlen)) return VSI_ERR_INVALID_ARGUMENT;
    return finish_points(r);
}

void vsi_colmap_free(vsi_colmap *m) {
    if (!m) return;
    for (size_t i = 0; i < m->nimages; i++) free(m->images[i].name);
    free(m->cameras);
    free(m->images);
    free(m->points);
    free(m);
}

vsi_status vsi_colmap_read_memory(int binary, const char *const names[3], const void *const data[3],
                                  const size_t len[3], vsi_colmap **out, char *err, size_t errlen) {
    if (err && errlen) err[0] = '\0';
    if (!out || !data || !len) {
        vsiio_set_err(err, errlen, "vsi_colmap_read_memory: NULL argument");
        return VSI_ERR_INVALID_ARGUMENT;
    }
    *out = NULL;
    static const char *const DEF_TXT[3] = {"cameras.txt", "images.txt", "points3D.txt"};
    static const char *const DEF_BIN[3] = {"cameras.bin", "images.bin", "points3D.bin"};
    reading r;
    memset(&r, 0, sizeof r);
    for (int k = 0; k < 3; k++)
        r.names[k] = names && names[k] ? names[k] : (binary ? DEF_BIN[k] : DEF_TXT[k]);
    r.err = err;
    r.errlen = errlen;
    if (!(r.m = calloc(1, sizeof *r.m))) return oom(&r);
    r.m->binary = binary ? 1 : 0;
    vsi_status st = VSI_OK;
    if (binary) {
        for (int k = 0; k < 3 && st == VSI_OK; k++) {
            bin_in b = {r.names[k], data[k], data[k] ? len[k] : 0, 0};
            st = k == 0   ? read_cameras_bin(&r, &b)
                 : k == 1 ? read_images_bin(&r, &b)
                          : read_points_bin(&r, &b);
        }
    } else {
        tokens t;
        memset(&t, 0, sizeof t);
        for (int k = 0; k < 3 && st == VSI_OK; k++) {
            text_in in = {r.names[k], data[k], data[k] ? len[k] : 0, 0, 0};
            st = k == 0   ? read_cameras_text(&r, &in, &t)
                 : k == 1 ? read_images_text(&r, &in, &t)
                          : read_points_text(&r, &in, &t);
        }
        tokens_free(&t);
    }
    if (st != VSI_OK) {
        vsi_colmap_free(r.m);
        return st;
    }
    *out = r.m;
    return VSI_OK;
}

/* Reads a whole file; 0 with a message on failure (*st set). */
static int read_whole(const char *path, char **data, size_t *len, vsi_status *st, char *err,
                      size_t errlen) {
    *data = NULL;
    *len = 0;
    FILE *fp = fopen(path, "rb");
    if (!fp) {
        vsiio_set_err(err, errlen, "%s: cannot open: %s", path, strerror(errno));
        *st = VSI_ERR_IO;
        return 0;
    }
    struct stat sb;
    if (fstat(fileno(fp), &sb) != 0 || !S_ISREG(sb.st_mode)) {
        vsiio_set_err(err, errlen, "%s: not a regular file", path);
        fclose(fp);
        *st = VSI_ERR_IO;
        return 0;
    }
    size_t cap = (size_t)sb.st_size + 1, n = 0;
    char *buf = malloc(cap);
    if (!buf) {
        fclose(fp);
        vsiio_set_err(err, errlen, "%s: out of memory (%zu bytes)", path, cap);
        *st = VSI_ERR_OUT_OF_MEMORY;
        return 0;
    }
    for (;;) {
        if (n == cap) {
            char *nb = realloc(buf, cap * 2);
            if (!nb) {
                free(buf);
                fclose(fp);
                vsiio_set_err(err, errlen, "%s: out of memory", path);
                *st = VSI_ERR_OUT_OF_MEMORY;
                return 0;
            }
            buf = nb;
            cap *= 2;
        }
        size_t got = fread(buf + n, 1, cap - n, fp);
        n += got;
        if (got == 0) break;
    }
    int bad = ferror(fp);
    fclose(fp);
    if (bad) {
        free(buf);
        vsiio_set_err(err, errlen, "%s: read error", path);
        *st = VSI_ERR_IO;
        return 0;
    }
    *data = buf;
    *len = n;
    return 1;
}

static int file_exists(const char *path) {
    struct stat sb;
    return stat(path, &sb) == 0;
}

vsi_status vsi_colmap_read_dir(const char *dir, vsi_colmap **out, char *err, size_t errlen) {
    static const char *const BASE[3] = {"cameras", "images", "points3D"};
    if (out) *out = NULL;
    if (!dir || !*dir || !out) {
        vsiio_set_err(err, errlen, "no COLMAP model directory given");
        return VSI_ERR_INVALID_ARGUMENT;
    }
    struct stat sb;
    if (stat(dir, &sb) != 0) {
        vsiio_set_err(err, errlen, "%s: cannot open: %s", dir, strerror(errno));
        return VSI_ERR_IO;
    }
    if (!S_ISDIR(sb.st_mode)) {
        vsiio_set_err(
            err, errlen,
            "%s: not a directory (a COLMAP model is a directory with cameras, images and points3D)",
            dir);
        return VSI_ERR_IO;
    }
    char paths[2][3][4200];
    int have[2] = {0, 0};
    for (int f = 0; f < 2; f++)
        for (int k = 0; k < 3; k++) {
            snprintf(paths[f][k], sizeof paths[f][k], "%s/%s.%s", dir, BASE[k], f ? "txt" : "bin");
            have[f] += file_exists(paths[f][k]);
        }
    int binary;
    if (have[0] == 3)
        binary = 1;
    else if (have[1] == 3)
        binary = 0;
    else {
        int f = have[0] >= have[1] ? 0 : 1;
        if (have[f] == 0) {
            char sub[4200];
            snprintf(sub, sizeof sub, "%s/0", dir);
            vsiio_set_err(
                err, errlen,
                "%s: no COLMAP model here (cameras, images and points3D as .bin or .txt)%s", dir,
                file_exists(sub) ? "; COLMAP writes models into numbered subdirectories: try DIR/0"
                                 : "");
        } else {
            int present = 0;
            while (!file_exists(paths[f][present])) present++;
            for (int k = 0; k < 3; k++)
                if (!file_exists(paths[f][k])) {
                    vsiio_set_err(err, errlen, "%s: missing (the model has %s)", paths[f][k],
                                  paths[f][present]);
                    break;
                }
        }
        return VSI_ERR_IO;
    }
    int f = binary ? 0 : 1;
    char *data[3] = {NULL, NULL, NULL};
    size_t len[3] = {0, 0, 0};
    vsi_status st = VSI_OK;
    for (int k = 0; k < 3; k++)
        if (!read_whole(paths[f][k], &data[k], &len[k], &st, err, errlen)) break;
    if (st == VSI_OK) {
        const char *names[3] = {paths[f][0], paths[f][1], paths[f][2]};
        const void *d[3] = {data[0], data[1], data[2]};
        st = vsi_colmap_read_memory(binary, names, d, len, out, err, errlen);
    }
    for (int k = 0; k < 3; k++) free(data[k]);
    return st;
}

const vsi_colmap_camera *vsi_colmap_find_camera(const vsi_colmap *m, uint32_t id) {
    if (!m) return NULL;
    size_t i = find_camera_index(m, id);
    return i == (size_t)-1 ? NULL : &m->cameras[i];
}

const vsi_colmap_image *vsi_colmap_find_image(const vsi_colmap *m, const char *name) {
    if (!m || !name) return NULL;
    for (size_t i = 0; i < m->nimages; i++)
        if (strcmp(m->images[i].name, name) == 0) return &m->images[i];
    return NULL;
}

/* ---- import -------------------------------------------------------------- */

void vsi_colmap_import_options_default(vsi_colmap_import_options *o) {
    if (!o) return;
    memset(o, 0, sizeof *o);
    o->min_track_length = 3;
    o->max_error = 2.0;
    o->domain = 1;
    o->margin = 0.25;
    o->contour_step = 10;
    o->mask_blur = 1;
}

int vsi_colmap_parse_light(const char *text, vsi_colmap_light *out, char *err, size_t errlen) {
    static const char USAGE[] = "expected flash, sun:X,Y,Z or point:X,Y,Z";
    char b[48];
    memset(out, 0, sizeof *out);
    if (!text) text = "";
    if (strcmp(text, "flash") == 0) {
        out->kind = VSI_COLMAP_LIGHT_FLASH;
        return 0;
    }
    const char *rest;
    if (strncmp(text, "sun:", 4) == 0)
        out->kind = VSI_COLMAP_LIGHT_SUN, rest = text + 4;
    else if (strncmp(text, "point:", 6) == 0)
        out->kind = VSI_COLMAP_LIGHT_POINT, rest = text + 6;
    else {
        vsiio_set_err(err, errlen, "light '%s': %s", shown(text, strlen(text), b), USAGE);
        return -1;
    }
    char part[64];
    for (int a = 0; a < 3; a++) {
        const char *c = a < 2 ? strchr(rest, ',') : rest + strlen(rest);
        size_t n = c ? (size_t)(c - rest) : 0;
        if (!c || n >= sizeof part || (a == 2 && strchr(rest, ','))) {
            vsiio_set_err(err, errlen, "light '%s': %s", shown(text, strlen(text), b), USAGE);
            return -1;
        }
        memcpy(part, rest, n);
        part[n] = '\0';
        if (vsi_parse_number(part, &out->v[a]) != VSI_NUMBER_OK) {
            char b2[48];
            vsiio_set_err(err, errlen, "light '%s': '%s' is not a finite decimal number",
                          shown(text, strlen(text), b), shown(part, n, b2));
            return -1;
        }
        rest = c + 1;
    }
    if (out->kind == VSI_COLMAP_LIGHT_SUN && out->v[0] == 0 && out->v[1] == 0 && out->v[2] == 0) {
        vsiio_set_err(err, errlen, "light '%s': the sun's direction has zero length",
                      shown(text, strlen(text), b));
        return -1;
    }
    return 0;
}

static void light_text(const vsi_colmap_light *l, char *buf, size_t n) {
    switch (l->kind) {
    case VSI_COLMAP_LIGHT_FLASH: snprintf(buf, n, "flash"); break;
    case VSI_COLMAP_LIGHT_SUN:
        snprintf(buf, n, "sun:%.17g,%.17g,%.17g", l->v[0], l->v[1], l->v[2]);
        break;
    case VSI_COLMAP_LIGHT_POINT:
        snprintf(buf, n, "point:%.17g,%.17g,%.17g", l->v[0], l->v[1], l->v[2]);
        break;
    default: snprintf(buf, n, "none"); break;
    }
}

enum { R_POINT = 0, R_SPECULAR = 1, R_CONTOUR = 2 };

typedef struct record {
    int kind;
    double v[9];
    size_t line; /* highlights line, 0 for points; contours: the mask's index */
    uint64_t point_id;
    uint32_t image_id;
    double uv[2];
} record;

typedef struct recs {
    record *r;
    size_t n, cap;
} recs;

static int recs_push(recs *rs, const record *r) {
    if (!grow((void **)&rs->r, &rs->cap, rs->n + 1, sizeof *r)) return 0;
    rs->r[rs->n++] = *r;
    return 1;
}

static int cmp_record(const void *a, const void *b) {
    const record *x = a, *y = b;
    if (x->kind != y->kind) return x->kind - y->kind;
    int nv = x->kind == R_POINT ? 3 : 9;
    for (int i = 0; i < nv; i++) {
        double p = x->v[i] == 0 ? 0.0 : x->v[i], q = y->v[i] == 0 ? 0.0 : y->v[i];
        if (p != q) return p < q ? -1 : 1;
    }
    if (x->line != y->line) return x->line < y->line ? -1 : 1;
    return x->point_id < y->point_id ? -1 : x->point_id > y->point_id;
}

static int cmp_record_id(const void *a, const void *b) {
    const record *x = a, *y = b;
    return x->point_id < y->point_id ? -1 : x->point_id > y->point_id;
}

static int same_values(const record *x, const record *y) {
    if (x->kind != y->kind) return 0;
    int nv = x->kind == R_POINT ? 3 : 9;
    for (int i = 0; i < nv; i++)
        if (x->v[i] != y->v[i]) return 0;
    return 1;
}

/* The highlights file: "IMAGE_NAME U V [LIGHT]" a line. */
static vsi_status read_highlights(const vsi_colmap *m, const vsi_colmap_import_options *o,
                                  const char *name, const char *data, size_t len,
                                  const double centroid[3], int have_centroid, recs *out,
                                  vsi_problem *scratch, char *err, size_t errlen) {
    text_in in = {name, data, len, 0, 0};
    tokens t;
    memset(&t, 0, sizeof t);
    int comment, rc;
    vsi_status st = VSI_OK;
    char b[48], msg[512];
    while (st == VSI_OK && (rc = next_line(&in, &t, &comment, err, errlen)) == NEXT_LINE) {
        if (comment) continue;
        /* a '#' after the fields starts a comment too */
        size_t nt = t.n;
        for (size_t k = 0; k < t.n; k++) {
            char *h = strchr(t.tok[k], '#');
            if (h) {
                *h = '\0';
                nt = k + (h != t.tok[k]);
                break;
            }
        }
        if (nt == 0) continue;
        if (nt != 3 && nt != 4) {
            vsiio_set_err(err, errlen,
                          "%s:%zu: a highlight needs IMAGE_NAME U V [LIGHT], got %zu fields", name,
                          in.line, nt);
            st = VSI_ERR_INVALID_ARGUMENT;
            break;
        }
        const vsi_colmap_image *im = vsi_colmap_find_image(m, t.tok[0]);
        if (!im) {
            vsiio_set_err(err, errlen, "%s:%zu: no image named '%s' in the model", name, in.line,
                          shown(t.tok[0], strlen(t.tok[0]), b));
            st = VSI_ERR_INVALID_ARGUMENT;
            break;
        }
        const vsi_colmap_camera *cam = &m->cameras[im->camera];
        double uv[2];
        if (!num_field(&in, t.tok[1], 2, "U", &uv[0], err, errlen) ||
            !num_field(&in, t.tok[2], 3, "V", &uv[1], err, errlen)) {
            st = VSI_ERR_INVALID_ARGUMENT;
            break;
        }
        if (!(uv[0] >= 0 && uv[0] <= (double)cam->width && uv[1] >= 0 &&
              uv[1] <= (double)cam->height)) {
            vsiio_set_err(
                err, errlen,
                "%s:%zu: pixel (%.17g, %.17g) is outside image %s (%llu x %llu; pixel centres "
                "at k + 0.5)",
                name, in.line, uv[0], uv[1], im->name, (unsigned long long)cam->width,
                (unsigned long long)cam->height);
            st = VSI_ERR_INVALID_ARGUMENT;
            break;
        }
        vsi_colmap_light light = o->light;
        if (nt == 4 && vsi_colmap_parse_light(t.tok[3], &light, msg, sizeof msg) != 0) {
            vsiio_set_err(err, errlen, "%s:%zu: %s", name, in.line, msg);
            st = VSI_ERR_INVALID_ARGUMENT;
            break;
        }
        if (light.kind == VSI_COLMAP_LIGHT_NONE) {
            vsiio_set_err(
                err, errlen,
                "%s:%zu: no light for this highlight (give --light, or flash, sun:X,Y,Z or "
                "point:X,Y,Z on the line)",
                name, in.line);
            st = VSI_ERR_INVALID_ARGUMENT;
            break;
        }
        record r;
        memset(&r, 0, sizeof r);
        r.kind = R_SPECULAR;
        r.line = in.line;
        r.image_id = im->id;
        r.uv[0] = uv[0], r.uv[1] = uv[1];
        st = vsi_colmap_backproject(cam, im, uv[0], uv[1], r.v, r.v + 3, msg, sizeof msg);
        if (st != VSI_OK) {
            vsiio_set_err(err, errlen, "%s:%zu: %s", name, in.line, msg);
            break;
        }
        double *O = r.v, *D = r.v + 3, *L = r.v + 6;
        if (light.kind == VSI_COLMAP_LIGHT_FLASH) {
            for (int a = 0; a < 3; a++) L[a] = -D[a];
        } else if (light.kind == VSI_COLMAP_LIGHT_SUN) {
            for (int a = 0; a < 3; a++) L[a] = light.v[a];
        } else {
            /* A point light: l = P - x with x the ray's point nearest the kept
             * points' centroid, as the hit's depth is unknown. */
            double d = 0;
            if (have_centroid)
                for (int a = 0; a < 3; a++) d += (centroid[a] - O[a]) * D[a];
            if (!have_centroid || !(d > 0)) {
                vsiio_set_err(
                    err, errlen,
                    "%s:%zu: a point light needs the kept points' centroid in front of camera "
                    "%s to place the highlight",
                    name, in.line, im->name);
                st = VSI_ERR_INVALID_ARGUMENT;
                break;
            }
            for (int a = 0; a < 3; a++) L[a] = light.v[a] - (O[a] + d * D[a]);
        }
        if (vsi_add_specular(scratch, O, D, L, NULL) != VSI_OK) {
            vsiio_set_err(err, errlen, "%s:%zu: %s", name, in.line, vsi_last_error());
            st = VSI_ERR_INVALID_ARGUMENT;
            break;
        }
        if (!recs_push(out, &r)) {
            vsiio_set_err(err, errlen, "%s:%zu: out of memory", name, in.line);
            st = VSI_ERR_OUT_OF_MEMORY;
        }
    }
    if (st == VSI_OK && rc == NEXT_OOM) {
        vsiio_set_err(err, errlen, "%s:%zu: out of memory", name, in.line);
        st = VSI_ERR_OUT_OF_MEMORY;
    }
    if (st == VSI_OK && rc == NEXT_ERROR) st = VSI_ERR_INVALID_ARGUMENT;
    tokens_free(&t);
    return st;
}

/* The mask of image `name` in dir: dir/NAME.png (COLMAP's convention), else
 * dir/NAME with its extension replaced by .png. 1 found (path set), 0 none,
 * -1 both exist (an error in err). */
static int find_mask(const char *dir, const char *name, char *path, size_t n, char *err,
                     size_t errlen) {
    char a[4200], b[4200] = "";
    snprintf(a, sizeof a, "%s/%s.png", dir, name);
    const char *dot = strrchr(name, '.'), *slash = strrchr(name, '/');
    if (dot && (!slash || dot > slash) && dot != name)
        snprintf(b, sizeof b, "%s/%.*s.png", dir, (int)(dot - name), name);
    int ha = file_exists(a), hb = b[0] && strcmp(a, b) != 0 && file_exists(b);
    if (ha && hb) {
        vsiio_set_err(err, errlen, "image %s has two masks, %s and %s: keep one", name, a, b);
        return -1;
    }
    if (!ha && !hb) return 0;
    snprintf(path, n, "%s", ha ? a : b);
    return 1;
}

/* Contour records from the silhouette masks (eq. 2): for each image with a
 * mask, points along the mask's 0.5 contour, the ray of each and the world
 * tangent, the difference of the rays half a pixel either side along the
 * image tangent (so lens distortion is followed); the image tangent is
 * oriented so that t x r points out of the object. */
static vsi_status read_masks(const vsi_colmap *m, const vsi_colmap_import_options *o, recs *out,
                             vsi_problem *scratch, size_t *nmasks, char *err, size_t errlen) {
    char path[4200], msg[1024];
    struct stat sb;
    if (stat(o->masks, &sb) != 0 || !S_ISDIR(sb.st_mode)) {
        vsiio_set_err(err, errlen, "%s: not a directory of masks", o->masks);
        return VSI_ERR_IO;
    }
    *nmasks = 0;
    for (size_t i = 0; i < m->nimages; i++) {
        const vsi_colmap_image *im = &m->images[i];
        const vsi_colmap_camera *cam = &m->cameras[im->camera];
        int f = find_mask(o->masks, im->name, path, sizeof path, err, errlen);
        if (f < 0) return VSI_ERR_INVALID_ARGUMENT;
        if (f == 0) continue;
        vsiimg mk;
        int rc = vsiimg_read(path, VSIIMG_MASK, &mk, err, errlen);
        if (rc != 0) return rc == -2 ? VSI_ERR_OUT_OF_MEMORY : VSI_ERR_INVALID_ARGUMENT;
        if ((uint64_t)mk.w != cam->width || (uint64_t)mk.h != cam->height) {
            vsiio_set_err(err, errlen,
                          "%s: the mask is %dx%d pixels, image %s is %llux%llu (camera %u): a mask "
                          "must have its image's size",
                          path, mk.w, mk.h, im->name, (unsigned long long)cam->width,
                          (unsigned long long)cam->height, cam->id);
            vsiimg_free(&mk);
            return VSI_ERR_INVALID_ARGUMENT;
        }
        vsiimg_contour_point *cp = NULL;
        size_t ncp = 0;
        rc = vsiimg_contours(&mk, o->mask_blur, o->contour_step, 2.0, &cp, &ncp);
        vsiimg_free(&mk);
        if (rc != 0) {
            vsiio_set_err(err, errlen, "%s: out of memory tracing the contours", path);
            return VSI_ERR_OUT_OF_MEMORY;
        }
        (*nmasks)++;
        vsi_status st = VSI_OK;
        for (size_t k = 0; k < ncp && st == VSI_OK; k++) {
            const vsiimg_contour_point *c = &cp[k];
            record r;
            memset(&r, 0, sizeof r);
            r.kind = R_CONTOUR;
            r.line = *nmasks;
            r.image_id = im->id;
            r.uv[0] = c->u, r.uv[1] = c->v;
            double oa[3], da[3], ob[3], db[3];
            const double e = 0.5;
            st = vsi_colmap_backproject(cam, im, c->u, c->v, r.v, r.v + 3, msg, sizeof msg);
            if (st == VSI_OK)
                st = vsi_colmap_backproject(cam, im, c->u - e * c->tu, c->v - e * c->tv, oa, da,
                                            msg, sizeof msg);
            if (st == VSI_OK)
                st = vsi_colmap_backproject(cam, im, c->u + e * c->tu, c->v + e * c->tv, ob, db,
                                            msg, sizeof msg);
            if (st != VSI_OK) {
                vsiio_set_err(err, errlen, "%s: contour point (%.6g, %.6g): %s", path, c->u, c->v,
                              msg);
                break;
            }
            for (int a = 0; a < 3; a++) r.v[6 + a] = db[a] - da[a];
            if (vsi_add_contour(scratch, r.v, r.v + 3, r.v + 6, NULL) != VSI_OK) {
                vsiio_set_err(err, errlen, "%s: contour point (%.6g, %.6g): %s", path, c->u, c->v,
                              vsi_last_error());
                st = VSI_ERR_INVALID_ARGUMENT;
                break;
            }
            if (!recs_push(out, &r)) {
                vsiio_set_err(err, errlen, "%s: out of memory", path);
                st = VSI_ERR_OUT_OF_MEMORY;
            }
        }
        free(cp);
        if (st != VSI_OK) return st;
    }
    if (*nmasks == 0) {
        vsiio_set_err(err, errlen,
                      "%s: no mask for any of the model's %zu images (the mask of image NAME is "
                      "%s/NAME.png, or NAME with its extension replaced by .png)",
                      o->masks, m->nimages, o->masks);
        return VSI_ERR_INVALID_ARGUMENT;
    }
    return VSI_OK;
}

/* text as it may appear in a comment of the constraint file, which must be
 * UTF-8 without control bytes: any other byte becomes '?'. */
static const char *comment_safe(const char *text, char *buf, size_t n) {
    const unsigned char *s = (const unsigned char *)text;
    size_t w = 0, i = 0, len = strlen(text);
    while (i < len && w + 5 < n) {
        unsigned c = s[i];
        size_t k = c < 0x80                 ? 1
                   : c >= 0xC2 && c <= 0xDF ? 2
                   : c >= 0xE0 && c <= 0xEF ? 3
                   : c >= 0xF0 && c <= 0xF4 ? 4
                                            : 0;
        int ok = k > 0 && i + k <= len && !(c < 0x20 || c == 0x7f);
        unsigned cp = k == 1 ? c : k == 2 ? (c & 0x1F) : k == 3 ? (c & 0x0F) : (c & 0x07);
        for (size_t j = 1; ok && j < k; j++) {
            if ((s[i + j] & 0xC0) != 0x80) ok = 0;
            cp = (cp << 6) | (s[i + j] & 0x3F);
        }
        if (ok && ((k == 3 && cp < 0x800) || (k == 4 && (cp < 0x10000 || cp > 0x10FFFF)) ||
                   (cp >= 0xD800 && cp <= 0xDFFF)))
            ok = 0;
        if (!ok) {
            buf[w++] = '?';
            i++;
            continue;
        }
        memcpy(buf + w, s + i, k);
        w += k;
        i += k;
    }
    buf[w] = '\0';
    return buf;
}

/* Writes the constraint file to a temporary beside path, then renames it. */
static vsi_status write_file(const char *path, const char *header, const char *hl_name,
                             const recs *rs, const vsi_colmap_import_info *info,
                             const vsi_colmap *m, char *err, size_t errlen) {
    size_t pl = strlen(path);
    char *tmp = malloc(pl + 64);
    if (!tmp) {
        vsiio_set_err(err, errlen, "%s: out of memory", path);
        return VSI_ERR_OUT_OF_MEMORY;
    }
    snprintf(tmp, pl + 64, "%s.tmp-%ld", path, (long)getpid());
    FILE *fp = fopen(tmp, "wb");
    if (!fp) {
        vsiio_set_err(err, errlen, "%s: cannot write: %s", tmp, strerror(errno));
        free(tmp);
        return VSI_ERR_IO;
    }
    fputs(header, fp);
    if (info->has_domain)
        fprintf(fp, "domain %.17g %.17g %.17g  %.17g %.17g %.17g\n", info->domain_min[0],
                info->domain_min[1], info->domain_min[2], info->domain_max[0], info->domain_max[1],
                info->domain_max[2]);
    for (size_t i = 0; i < rs->n; i++) {
        const record *r = &rs->r[i];
        const double *v = r->v;
        if (r->kind == R_POINT) {
            fprintf(fp, "point %.17g %.17g %.17g\n", v[0], v[1], v[2]);
        } else if (r->kind == R_CONTOUR) {
            const vsi_colmap_image *im = find_image_id(m, r->image_id);
            char nb[600];
            fprintf(fp,
                    "contour %.17g %.17g %.17g  %.17g %.17g %.17g  %.17g %.17g %.17g  # %s %.9g "
                    "%.9g, mask\n",
                    v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8],
                    comment_safe(im ? im->name : "?", nb, sizeof nb), r->uv[0], r->uv[1]);
        } else {
            const vsi_colmap_image *im = find_image_id(m, r->image_id);
            char nb[600], hb[600];
            fprintf(fp,
                    "specular %.17g %.17g %.17g  %.17g %.17g %.17g  %.17g %.17g %.17g  # %s %.17g "
                    "%.17g, %s:%zu\n",
                    v[0], v[1], v[2], v[3], v[4], v[5], v[6], v[7], v[8],
                    comment_safe(im ? im->name : "?", nb, sizeof nb), r->uv[0], r->uv[1],
                    comment_safe(hl_name, hb, sizeof hb), r->line);
        }
    }
    int bad = ferror(fp);
    if (fclose(fp) != 0) bad = 1;
    if (bad || rename(tmp, path) != 0) {
        vsiio_set_err(err, errlen, "%s: cannot write: %s", bad ? tmp : path, strerror(errno));
        remove(tmp);
        free(tmp);
        return VSI_ERR_IO;
    }
    free(tmp);
    return VSI_OK;
}

static vsi_status import_common(const vsi_colmap *m, const vsi_colmap_import_options *o,
                                const char *hl_name, const char *hl_data, size_t hl_len,
                                vsi_problem *p, const char *out_path,
                                vsi_colmap_import_info *info_out, char *err, size_t errlen) {
    if (err && errlen) err[0] = '\0';
    if (info_out) memset(info_out, 0, sizeof *info_out);
    if (!m || !o) {
        vsiio_set_err(err, errlen, "vsi_colmap_import: no model or no options (NULL)");
        return VSI_ERR_INVALID_ARGUMENT;
    }
    if (!(o->max_error >= 0) || !isfinite(o->max_error) || !(o->margin >= 0) ||
        !(o->margin <= 100)) {
        vsiio_set_err(err, errlen,
                      "import options: max_error must be >= 0 and margin within [0, 100]");
        return VSI_ERR_INVALID_ARGUMENT;
    }
    if (o->masks && !(o->contour_step >= 0.5 && o->contour_step <= 1e6 && o->mask_blur >= 0 &&
                      o->mask_blur <= 100)) {
        vsiio_set_err(err, errlen,
                      "import options: contour_step must be within [0.5, 1e6] pixels and mask_blur "
                      "within [0, 100]");
        return VSI_ERR_INVALID_ARGUMENT;
    }
    if (o->crop)
        for (int a = 0; a < 3; a++)
            if (!(o->crop_min[a] < o->crop_max[a])) {
                vsiio_set_err(err, errlen,
                              "crop box: min must be below max on every axis (axis %c)", "xyz"[a]);
                return VSI_ERR_INVALID_ARGUMENT;
            }
    const char *model = o->model_name ? o->model_name : "<model>";
    vsi_colmap_import_info info;
    memset(&info, 0, sizeof info);
    info.points_read = m->npoints;
    recs rs = {NULL, 0, 0};
    vsi_status st = VSI_OK;
    vsi_problem *scratch = vsi_problem_new();
    if (!scratch) {
        vsiio_set_err(err, errlen, "out of memory");
        return VSI_ERR_OUT_OF_MEMORY;
    }
    double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
    double sum[3] = {0, 0, 0};
    for (size_t i = 0; i < m->npoints && st == VSI_OK; i++) {
        const vsi_colmap_point *pt = &m->points[i];
        if (pt->track_length < o->min_track_length) {
            info.dropped_track++;
            continue;
        }
        if (pt->error > o->max_error) {
            info.dropped_error++;
            continue;
        }
        int inside = 1;
        if (o->crop)
            for (int a = 0; a < 3; a++)
                if (!(pt->xyz[a] >= o->crop_min[a] && pt->xyz[a] <= o->crop_max[a])) inside = 0;
        if (!inside) {
            info.dropped_crop++;
            continue;
        }
        record r;
        memset(&r, 0, sizeof r);
        r.kind = R_POINT;
        memcpy(r.v, pt->xyz, sizeof pt->xyz);
        r.point_id = pt->id;
        if (!recs_push(&rs, &r)) {
            vsiio_set_err(err, errlen, "out of memory");
            st = VSI_ERR_OUT_OF_MEMORY;
        }
    }
    /* Exact repeats of a position would double a point's weight (and the
     * constraint reader refuses them): keep the first by id. */
    if (st == VSI_OK && rs.n > 1) {
        qsort(rs.r, rs.n, sizeof *rs.r, cmp_record);
        size_t w = 1;
        for (size_t i = 1; i < rs.n; i++) {
            if (same_values(&rs.r[i], &rs.r[w - 1]))
                info.dropped_duplicate++;
            else
                rs.r[w++] = rs.r[i];
        }
        rs.n = w;
        qsort(rs.r, rs.n, sizeof *rs.r, cmp_record_id);
    }
    info.points_kept = rs.n;
    if (st == VSI_OK && rs.n == 0) {
        vsiio_set_err(
            err, errlen,
            "%s: no point passes the filters (%zu read: %zu with a track shorter than %llu images, "
            "%zu with an error above %g px, %zu outside the crop box)",
            model, info.points_read, info.dropped_track, (unsigned long long)o->min_track_length,
            info.dropped_error, o->max_error, info.dropped_crop);
        st = VSI_ERR_INVALID_ARGUMENT;
    }
    for (size_t i = 0; i < rs.n && st == VSI_OK; i++) {
        for (int a = 0; a < 3; a++) {
            lo[a] = fmin(lo[a], rs.r[i].v[a]);
            hi[a] = fmax(hi[a], rs.r[i].v[a]);
            sum[a] += rs.r[i].v[a];
        }
        if (vsi_add_point(scratch, rs.r[i].v, NULL) != VSI_OK) {
            vsiio_set_err(err, errlen, "%s: point %llu: %s", model,
                          (unsigned long long)rs.r[i].point_id, vsi_last_error());
            st = VSI_ERR_INVALID_ARGUMENT;
        }
    }
    double centroid[3];
    for (int a = 0; a < 3; a++) centroid[a] = rs.n ? sum[a] / (double)rs.n : 0;
    if (st == VSI_OK && o->domain) {
        double ext = fmax(hi[0] - lo[0], fmax(hi[1] - lo[1], hi[2] - lo[2]));
        for (int a = 0; a < 3; a++) {
            info.domain_min[a] = lo[a] - o->margin * ext;
            info.domain_max[a] = hi[a] + o->margin * ext;
        }
        if (!(ext > 0) || vsi_set_domain(scratch, info.domain_min, info.domain_max) != VSI_OK) {
            vsiio_set_err(
                err, errlen,
                "%s: the %zu kept points span no box (%s); import without a domain record and "
                "let vsi choose one",
                model, rs.n, ext > 0 ? vsi_last_error() : "all at one place");
            st = VSI_ERR_INVALID_ARGUMENT;
        }
        info.has_domain = 1;
    }
    size_t npoints = rs.n;
    if (st == VSI_OK && hl_data) {
        st = read_highlights(m, o, hl_name ? hl_name : "<highlights>", hl_data, hl_len, centroid,
                             rs.n > 0, &rs, scratch, err, errlen);
        info.speculars = rs.n - npoints;
        if (st == VSI_OK && info.speculars == 0) {
            vsiio_set_err(err, errlen, "%s: no highlights", hl_name ? hl_name : "<highlights>");
            st = VSI_ERR_INVALID_ARGUMENT;
        }
        if (st == VSI_OK && rs.n > npoints + 1) {
            /* identical highlight lines (same image, pixel and light) */
            record *sp = rs.r + npoints;
            size_t ns = rs.n - npoints;
            record *copy = malloc(ns * sizeof *copy);
            if (!copy) {
                vsiio_set_err(err, errlen, "out of memory");
                st = VSI_ERR_OUT_OF_MEMORY;
            } else {
                memcpy(copy, sp, ns * sizeof *copy);
                qsort(copy, ns, sizeof *copy, cmp_record);
                size_t worst = 0, first = 0;
                for (size_t i = 1; i < ns; i++)
                    if (same_values(&copy[i], &copy[i - 1]) && (worst == 0 || copy[i].line < worst))
                        worst = copy[i].line, first = copy[i - 1].line;
                free(copy);
                if (worst) {
                    vsiio_set_err(err, errlen,
                                  "%s:%zu: the same highlight as on line %zu (same ray and light)",
                                  hl_name ? hl_name : "<highlights>", worst, first);
                    st = VSI_ERR_INVALID_ARGUMENT;
                }
            }
        }
    }
    if (st == VSI_OK && o->masks) {
        size_t before = rs.n;
        st = read_masks(m, o, &rs, scratch, &info.masks, err, errlen);
        info.contours = rs.n - before;
        if (st == VSI_OK && info.contours == 0) {
            vsiio_set_err(
                err, errlen,
                "%s: the %zu masks give no contour (each is all object or all background, or "
                "its boundaries are shorter than 3 steps of %g pixels)",
                o->masks, info.masks, o->contour_step);
            st = VSI_ERR_INVALID_ARGUMENT;
        }
    }
    if (st == VSI_OK && out_path) {
        char hdr[4096], lt[128], crop[512] = "", mb[1200], hb[1200];
        light_text(&o->light, lt, sizeof lt);
        if (o->crop)
            snprintf(crop, sizeof crop, " --crop %.17g,%.17g,%.17g,%.17g,%.17g,%.17g",
                     o->crop_min[0], o->crop_min[1], o->crop_min[2], o->crop_max[0], o->crop_max[1],
                     o->crop_max[2]);
        char dom[64];
        if (o->domain)
            snprintf(dom, sizeof dom, " --margin %.17g", o->margin);
        else
            snprintf(dom, sizeof dom, " --no-domain");
        char hl[1200] = "";
        if (hl_data)
            snprintf(hl, sizeof hl, " --highlights %s --light %s",
                     comment_safe(hl_name ? hl_name : "<highlights>", hb, sizeof hb), lt);
        char mk[1300] = "", mkc[96] = "";
        if (o->masks) {
            snprintf(mk, sizeof mk, " --masks %s --contour-step %.17g --mask-blur %.17g",
                     comment_safe(o->masks, hb, sizeof hb), o->contour_step, o->mask_blur);
            snprintf(mkc, sizeof mkc, ", %zu contours from %zu masks", info.contours, info.masks);
        }
        snprintf(
            hdr, sizeof hdr,
            "# vsi import colmap: model %s (%s), %zu cameras, %zu images, %zu points3D\n"
            "# options: --min-track %llu --max-error %.17g%s%s%s%s\n"
            "# kept %zu points (%zu with a shorter track, %zu with a larger error, %zu outside the "
            "crop box, %zu repeated positions dropped), %zu speculars%s\n",
            comment_safe(model, mb, sizeof mb), m->binary ? "binary" : "text", m->ncameras,
            m->nimages, m->npoints, (unsigned long long)o->min_track_length, o->max_error, crop, hl,
            mk, dom, info.points_kept, info.dropped_track, info.dropped_error, info.dropped_crop,
            info.dropped_duplicate, info.speculars, mkc);
        st = write_file(out_path, hdr, hl_name ? hl_name : "<highlights>", &rs, &info, m, err,
                        errlen);
    }
    vsi_problem_free(scratch);
    if (st == VSI_OK && p) {
        /* Already validated: only memory can fail here. */
        if (info.has_domain) st = vsi_set_domain(p, info.domain_min, info.domain_max);
        for (size_t i = 0; i < rs.n && st == VSI_OK; i++)
            st = rs.r[i].kind == R_POINT ? vsi_add_point(p, rs.r[i].v, NULL)
                 : rs.r[i].kind == R_CONTOUR
                     ? vsi_add_contour(p, rs.r[i].v, rs.r[i].v + 3, rs.r[i].v + 6, NULL)
                     : vsi_add_specular(p, rs.r[i].v, rs.r[i].v + 3, rs.r[i].v + 6, NULL);
        if (st != VSI_OK)
            vsiio_set_err(err, errlen, "adding the constraints: %s", vsi_last_error());
    }
    free(rs.r);
    if (st == VSI_OK && info_out) *info_out = info;
    return st;
}

vsi_status vsi_colmap_import_buffer(const vsi_colmap *m, const vsi_colmap_import_options *o,
                                    const char *hl_name, const char *hl_data, size_t hl_len,
                                    vsi_problem *p, const char *out_path,
                                    vsi_colmap_import_info *info, char *err, size_t errlen) {
    return import_common(m, o, hl_name, hl_data, hl_data ? hl_len : 0, p, out_path, info, err,
                         errlen);
}

vsi_status vsi_colmap_import(const vsi_colmap *m, const vsi_colmap_import_options *o,
                             vsi_problem *p, const char *out_path, vsi_colmap_import_info *info,
                             char *err, size_t errlen) {
    if (!o || !o->highlights)
        return import_common(m, o, NULL, NULL, 0, p, out_path, info, err, errlen);
    char *data;
    size_t len;
    vsi_status st;
    if (info) memset(info, 0, sizeof *info);
    if (!read_whole(o->highlights, &data, &len, &st, err, errlen)) return st;
    st = import_common(m, o, o->highlights, data, len, p, out_path, info, err, errlen);
    free(data);
    return st;
}
