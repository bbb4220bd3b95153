/*
 * colmap_synth.h — a small synthetic COLMAP model, in COLMAP's text and
 * binary layouts, for tests/test_colmap.c and the fuzz seeds
 * (tests/fuzz/make_colmap_seeds.c). Header-only (static functions).
 *
 * Five cameras (one per supported model, OPENCV with distortion), seven
 * images on a circle of radius 5 around the origin looking at it (one image
 * has no 2D points: its POINTS2D line is empty), twenty points near the unit
 * sphere with track lengths 1..6 and errors 0.1..3 px.
 */
#ifndef VSI_COLMAP_SYNTH_H
#define VSI_COLMAP_SYNTH_H

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct synth_buf {
    unsigned char *d;
    size_t n, cap;
} synth_buf;

static void sb_put(synth_buf *b, const void *p, size_t n)
{
    if (b->n + n + 1 > b->cap) {
        size_t nc = b->cap ? b->cap * 2 : 1024;
        while (nc < b->n + n + 1) nc *= 2;
        b->d = (unsigned char *)realloc(b->d, nc);
        if (!b->d) abort();
        b->cap = nc;
    }
    memcpy(b->d + b->n, p, n);
    b->n += n;
    b->d[b->n] = 0;
}

static void sb_fmt(synth_buf *b, const char *fmt, ...)
{
    char tmp[1024];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    sb_put(b, tmp, (size_t)n);
}

static void sb_le(synth_buf *b, uint64_t v, int bytes)
{
    unsigned char t[8];
    for (int i = 0; i < bytes; i++) t[i] = (unsigned char)(v >> (8 * i));
    sb_put(b, t, (size_t)bytes);
}

static void sb_f64(synth_buf *b, double v)
{
    uint64_t bits;
    memcpy(&bits, &v, 8);
    sb_le(b, bits, 8);
}

enum { SYN_NCAM = 5, SYN_NIMG = 7, SYN_NPT = 20 };

static const char *const SYN_MODEL[SYN_NCAM] = {"SIMPLE_PINHOLE", "PINHOLE", "SIMPLE_RADIAL",
                                                "RADIAL", "OPENCV"};
static const int SYN_NPAR[SYN_NCAM] = {3, 4, 4, 5, 8};
static const double SYN_PAR[SYN_NCAM][8] = {
    {600, 320.5, 240.25},
    {610, 590, 318, 242},
    {605, 321, 239, 0.05},
    {598, 319.5, 240.5, -0.05, 0.01},
    {620, 615, 322.25, 238.75, -0.12, 0.03, 0.001, -0.0008},
};

typedef struct syn_image {
    uint32_t id, camera_id;
    double q[4], t[3];
    char name[32];
    int npts2d;
} syn_image;

typedef struct syn_point {
    uint64_t id;
    double xyz[3];
    unsigned char rgb[3];
    double error;
    int track;
} syn_point;

/* Quaternion (w, x, y, z) of a rotation matrix (row-major), Shepperd. */
static void syn_quat(const double R[9], double q[4])
{
    double tr = R[0] + R[4] + R[8];
    if (tr > 0) {
        double s = sqrt(tr + 1.0) * 2;
        q[0] = 0.25 * s, q[1] = (R[7] - R[5]) / s, q[2] = (R[2] - R[6]) / s, q[3] = (R[3] - R[1]) / s;
    } else if (R[0] > R[4] && R[0] > R[8]) {
        double s = sqrt(1.0 + R[0] - R[4] - R[8]) * 2;
        q[0] = (R[7] - R[5]) / s, q[1] = 0.25 * s, q[2] = (R[1] + R[3]) / s, q[3] = (R[2] + R[6]) / s;
    } else if (R[4] > R[8]) {
        double s = sqrt(1.0 + R[4] - R[0] - R[8]) * 2;
        q[0] = (R[2] - R[6]) / s, q[1] = (R[1] + R[3]) / s, q[2] = 0.25 * s, q[3] = (R[5] + R[7]) / s;
    } else {
        double s = sqrt(1.0 + R[8] - R[0] - R[4]) * 2;
        q[0] = (R[3] - R[1]) / s, q[1] = (R[2] + R[6]) / s, q[2] = (R[5] + R[7]) / s, q[3] = 0.25 * s;
    }
}

static void syn_images(syn_image im[SYN_NIMG])
{
    for (int i = 0; i < SYN_NIMG; i++) {
        double a = 2 * 3.14159265358979323846 * i / SYN_NIMG, C[3] = {5 * cos(a), 5 * sin(a), 1.0 + 0.3 * i};
        /* camera axes: z towards the origin, x horizontal, y = z x x (down-ish) */
        double z[3] = {-C[0], -C[1], -C[2]}, n = sqrt(z[0] * z[0] + z[1] * z[1] + z[2] * z[2]);
        for (int k = 0; k < 3; k++) z[k] /= n;
        double x[3] = {-z[1], z[0], 0};
        n = sqrt(x[0] * x[0] + x[1] * x[1]);
        x[0] /= n, x[1] /= n;
        double y[3] = {z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2], z[0] * x[1] - z[1] * x[0]};
        double R[9] = {x[0], x[1], x[2], y[0], y[1], y[2], z[0], z[1], z[2]};
        syn_quat(R, im[i].q);
        if (i % 2) for (int k = 0; k < 4; k++) im[i].q[k] = -im[i].q[k]; /* the same rotation */
        double qn = 0;
        for (int k = 0; k < 4; k++) qn += im[i].q[k] * im[i].q[k];
        for (int k = 0; k < 4; k++) im[i].q[k] /= sqrt(qn);
        for (int r = 0; r < 3; r++) im[i].t[r] = -(R[3 * r] * C[0] + R[3 * r + 1] * C[1] + R[3 * r + 2] * C[2]);
        im[i].id = (uint32_t)(10 + 3 * i);
        im[i].camera_id = (uint32_t)(1 + i % SYN_NCAM);
        snprintf(im[i].name, sizeof im[i].name, "img_%02d.jpg", i);
        im[i].npts2d = i == 3 ? 0 : 4 + i;
    }
}

static void syn_points(syn_point p[SYN_NPT])
{
    for (int i = 0; i < SYN_NPT; i++) {
        double th = 0.7 + 1.7 * i / SYN_NPT, ph = 2.4 * i;
        double r = 1 + 0.01 * (i % 3);
        p[i].id = (uint64_t)(100 + 7 * i);
        p[i].xyz[0] = r * sin(th) * cos(ph);
        p[i].xyz[1] = r * sin(th) * sin(ph);
        p[i].xyz[2] = r * cos(th);
        p[i].rgb[0] = (unsigned char)(10 * i), p[i].rgb[1] = 200, p[i].rgb[2] = (unsigned char)(255 - i);
        p[i].error = 0.1 + 2.9 * (double)(i % 7) / 6.0;
        p[i].track = 1 + i % 6;
    }
}

/* The model: bufs[0..2] = cameras, images, points3D; text or binary. */
static void syn_model(int binary, synth_buf bufs[3])
{
    syn_image im[SYN_NIMG];
    syn_point pt[SYN_NPT];
    syn_images(im);
    syn_points(pt);
    memset(bufs, 0, 3 * sizeof *bufs);
    if (!binary) {
        sb_fmt(&bufs[0], "# Camera list with one line of data per camera:\n"
                         "#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]\n# Number of cameras: %d\n", SYN_NCAM);
        for (int c = 0; c < SYN_NCAM; c++) {
            sb_fmt(&bufs[0], "%d %s %d %d", c + 1, SYN_MODEL[c], 640, 480);
            for (int k = 0; k < SYN_NPAR[c]; k++) sb_fmt(&bufs[0], " %.17g", SYN_PAR[c][k]);
            sb_fmt(&bufs[0], "\n");
        }
        sb_fmt(&bufs[1], "# Image list with two lines of data per image:\n"
                         "#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME\n"
                         "#   POINTS2D[] as (X, Y, POINT3D_ID)\n");
        for (int i = 0; i < SYN_NIMG; i++) {
            sb_fmt(&bufs[1], "%u %.17g %.17g %.17g %.17g %.17g %.17g %.17g %u %s\n", im[i].id, im[i].q[0],
                   im[i].q[1], im[i].q[2], im[i].q[3], im[i].t[0], im[i].t[1], im[i].t[2],
                   im[i].camera_id, im[i].name);
            for (int k = 0; k < im[i].npts2d; k++)
                sb_fmt(&bufs[1], "%s%.17g %.17g %lld", k ? " " : "", 10.5 + k, 20.25 + 2 * k,
                       k % 2 ? -1LL : (long long)pt[k].id);
            sb_fmt(&bufs[1], "\n");
        }
        sb_fmt(&bufs[2], "# 3D point list with one line of data per point:\n"
                         "#   POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[] as (IMAGE_ID, POINT2D_IDX)\n");
        for (int i = 0; i < SYN_NPT; i++) {
            sb_fmt(&bufs[2], "%llu %.17g %.17g %.17g %d %d %d %.17g", (unsigned long long)pt[i].id,
                   pt[i].xyz[0], pt[i].xyz[1], pt[i].xyz[2], pt[i].rgb[0], pt[i].rgb[1], pt[i].rgb[2],
                   pt[i].error);
            for (int k = 0; k < pt[i].track; k++) sb_fmt(&bufs[2], " %u %d", im[(i + k) % SYN_NIMG].id, k);
            sb_fmt(&bufs[2], "\n");
        }
        return;
    }
    sb_le(&bufs[0], SYN_NCAM, 8);
    for (int c = 0; c < SYN_NCAM; c++) {
        sb_le(&bufs[0], (uint64_t)(c + 1), 4);
        sb_le(&bufs[0], (uint64_t)c, 4);
        sb_le(&bufs[0], 640, 8);
        sb_le(&bufs[0], 480, 8);
        for (int k = 0; k < SYN_NPAR[c]; k++) sb_f64(&bufs[0], SYN_PAR[c][k]);
    }
    sb_le(&bufs[1], SYN_NIMG, 8);
    for (int i = 0; i < SYN_NIMG; i++) {
        sb_le(&bufs[1], im[i].id, 4);
        for (int k = 0; k < 4; k++) sb_f64(&bufs[1], im[i].q[k]);
        for (int k = 0; k < 3; k++) sb_f64(&bufs[1], im[i].t[k]);
        sb_le(&bufs[1], im[i].camera_id, 4);
        sb_put(&bufs[1], im[i].name, strlen(im[i].name) + 1);
        sb_le(&bufs[1], (uint64_t)im[i].npts2d, 8);
        for (int k = 0; k < im[i].npts2d; k++) {
            sb_f64(&bufs[1], 10.5 + k);
            sb_f64(&bufs[1], 20.25 + 2 * k);
            sb_le(&bufs[1], k % 2 ? (uint64_t)-1 : pt[k].id, 8);
        }
    }
    sb_le(&bufs[2], SYN_NPT, 8);
    for (int i = 0; i < SYN_NPT; i++) {
        sb_le(&bufs[2], pt[i].id, 8);
        for (int k = 0; k < 3; k++) sb_f64(&bufs[2], pt[i].xyz[k]);
        sb_put(&bufs[2], pt[i].rgb, 3);
        sb_f64(&bufs[2], pt[i].error);
        sb_le(&bufs[2], (uint64_t)pt[i].track, 8);
        for (int k = 0; k < pt[i].track; k++) {
            sb_le(&bufs[2], im[(i + k) % SYN_NIMG].id, 4);
            sb_le(&bufs[2], (uint64_t)k, 4);
        }
    }
}

static void syn_free(synth_buf bufs[3])
{
    for (int k = 0; k < 3; k++) free(bufs[k].d);
    memset(bufs, 0, 3 * sizeof *bufs);
}

#endif
