/*
 * test_photos.c — `vsi highlights` and `vsi import colmap --masks` on
 * rendered photographs (io/highlights.c, io/masks.c, io/image.cpp; issue 15).
 *
 * A glossy sphere (Lambert + Blinn, clipped at 1) is rendered from six known
 * COLMAP cameras (PINHOLE and OPENCV with distortion: pixels are traced
 * through the library's own back-projection, 4x4 samples a pixel), lit by a
 * flash at each camera and by the sun; the images are written as 8-bit PNG,
 * 16-bit PNG and JPEG. Asserted: every specular point is found within 1
 * pixel of its true projection and nothing else is reported (a matte sphere
 * gives nothing); the anti-aliased silhouette masks (as grey or as alpha)
 * give, through the importer and the library's eq. (2), normals within 1
 * degree of the sphere's at the ray's tangent point, binary masks within 3;
 * and bad images and masks each fail with their message. `--write DIR` keeps the rendered set in DIR.
 */
#include "vsi.h"

#include "colmap_synth.h"

#include <jpeglib.h>
#include <png.h>
#include <sys/stat.h>
#include <unistd.h>

static int g_fail = 0;
#define CHECK(c, ...)                                                                              \
    do {                                                                                           \
        if (!(c)) {                                                                                \
            fprintf(stderr, "FAIL %s:%d: ", __FILE__, __LINE__);                                   \
            fprintf(stderr, __VA_ARGS__);                                                          \
            fputc('\n', stderr);                                                                   \
            g_fail = 1;                                                                            \
        }                                                                                          \
    } while (0)

enum { W = 400, H = 300, NIMG = 6, SS = 4 };
static const double CENTRE[3] = {0.1, -0.05, 0.05}, RADIUS = 1.0;
static const double KD = 0.5, KS = 1.5, SHINE = 1000;

static char g_dir[4096];

static double dot3(const double a[3], const double b[3]) {
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}
static void norm3(double a[3]) {
    double n = sqrt(dot3(a, a));
    for (int k = 0; k < 3; k++) a[k] /= n;
}

/* The model: two cameras (PINHOLE, OPENCV), six images around the sphere. */
static void model_text(synth_buf b[3]) {
    memset(b, 0, 3 * sizeof *b);
    sb_fmt(&b[0], "# photos\n1 PINHOLE %d %d 420 420 200 150\n", W, H);
    sb_fmt(&b[0], "2 OPENCV %d %d 410 405 201.5 148.5 -0.08 0.02 0.0008 -0.0005\n", W, H);
    for (int i = 0; i < NIMG; i++) {
        double a = 2 * 3.14159265358979323846 * i / NIMG + 0.3;
        double C[3] = {4.5 * cos(a), 4.5 * sin(a), -0.6 + 0.35 * i};
        double z[3] = {CENTRE[0] - C[0], CENTRE[1] - C[1], CENTRE[2] - C[2]};
        norm3(z);
        double x[3] = {-z[1], z[0], 0};
        norm3(x);
        double y[3] = {z[1] * x[2] - z[2] * x[1], z[2] * x[0] - z[0] * x[2],
                       z[0] * x[1] - z[1] * x[0]};
        double R[9] = {x[0], x[1], x[2], y[0], y[1], y[2], z[0], z[1], z[2]}, q[4], t[3];
        syn_quat(R, q);
        double qn = sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]);
        for (int r = 0; r < 3; r++) t[r] = -(R[3 * r] * C[0] + R[3 * r + 1] * C[1] + R[3 * r + 2] * C[2]);
        sb_fmt(&b[1], "%d %.17g %.17g %.17g %.17g %.17g %.17g %.17g %d shot_%d.png\n\n", i + 1,
               q[0] / qn, q[1] / qn, q[2] / qn, q[3] / qn, t[0], t[1], t[2], 1 + i % 2, i);
    }
    for (int k = 0; k < 8; k++) {
        double d[3] = {cos(k * 0.8) * 0.8, sin(k * 0.8) * 0.8, k % 2 ? 0.6 : -0.6};
        norm3(d);
        sb_fmt(&b[2], "%d %.17g %.17g %.17g 128 128 128 0.5 1 0 2 0 3 0\n", k + 1,
               CENTRE[0] + d[0], CENTRE[1] + d[1], CENTRE[2] + d[2]);
    }
}

static vsi_colmap *read_model(void) {
    synth_buf b[3];
    model_text(b);
    const void *d[3] = {b[0].d, b[1].d, b[2].d};
    size_t len[3] = {b[0].n, b[1].n, b[2].n};
    vsi_colmap *m = NULL;
    char err[1024];
    if (vsi_colmap_read_memory(0, NULL, d, len, &m, err, sizeof err) != VSI_OK) {
        fprintf(stderr, "model: %s\n", err);
        exit(1);
    }
    /* also on disk, for the masks' import and --write */
    char path[4200];
    static const char *const NM[3] = {"cameras.txt", "images.txt", "points3D.txt"};
    for (int k = 0; k < 3; k++) {
        snprintf(path, sizeof path, "%s/model/%s", g_dir, NM[k]);
        FILE *f = fopen(path, "wb");
        fwrite(b[k].d, 1, b[k].n, f);
        fclose(f);
    }
    syn_free(b);
    return m;
}

/* The ray's first hit on the sphere: t > 0, or -1. */
static double hit(const double O[3], const double D[3]) {
    double oc[3] = {O[0] - CENTRE[0], O[1] - CENTRE[1], O[2] - CENTRE[2]};
    double b = dot3(oc, D), c = dot3(oc, oc) - RADIUS * RADIUS, disc = b * b - c;
    if (disc < 0) return -1;
    double t = -b - sqrt(disc);
    return t > 0 ? t : -1;
}

typedef enum { FLASH, SUN, MATTE } light_kind;
static const double SUN_DIR[3] = {0.3, 0.2, 1.0};

/* The renders of each image under the three lights and its mask coverage,
 * made in one pass on first use (the rays are the same). */
static double *g_lum[NIMG][3], *g_cover[NIMG];

static void render_all(const vsi_colmap *m, size_t idx) {
    const vsi_colmap_image *im = &m->images[idx];
    const vsi_colmap_camera *cam = &m->cameras[im->camera];
    double sun[3] = {SUN_DIR[0], SUN_DIR[1], SUN_DIR[2]};
    norm3(sun);
    for (int k = 0; k < 3; k++) g_lum[idx][k] = malloc(sizeof(double) * W * H);
    g_cover[idx] = malloc(sizeof(double) * W * H);
    char err[256];
    for (int j = 0; j < H; j++)
        for (int i = 0; i < W; i++) {
            double s[3] = {0, 0, 0};
            int hits = 0;
            for (int b = 0; b < SS; b++)
                for (int a = 0; a < SS; a++) {
                    double u = i + (a + 0.5) / SS, v = j + (b + 0.5) / SS, O[3], D[3];
                    if (vsi_colmap_backproject(cam, im, u, v, O, D, err, sizeof err) != VSI_OK) {
                        fprintf(stderr, "render: %s\n", err);
                        exit(1);
                    }
                    double t = hit(O, D);
                    if (t < 0) {
                        for (int k = 0; k < 3; k++) s[k] += 0.05;
                        continue;
                    }
                    hits++;
                    for (int lk = FLASH; lk <= MATTE; lk++) {
                        double p[3], n[3], vv[3], l[3], h[3];
                        for (int k = 0; k < 3; k++) {
                            p[k] = O[k] + t * D[k];
                            n[k] = (p[k] - CENTRE[k]) / RADIUS;
                            vv[k] = -D[k];
                            l[k] = lk == SUN ? sun[k] : vv[k];
                        }
                        for (int k = 0; k < 3; k++) h[k] = l[k] + vv[k];
                        norm3(h);
                        double nl = dot3(n, l), nh = dot3(n, h);
                        double c = 0.02 + KD * (nl > 0 ? nl : 0);
                        if (lk != MATTE && nl > 0 && nh > 0) c += KS * pow(nh, SHINE);
                        s[lk] += c > 1 ? 1 : c;
                    }
                }
            for (int k = 0; k < 3; k++) g_lum[idx][k][j * W + i] = s[k] / (SS * SS);
            g_cover[idx][j * W + i] = (double)hits / (SS * SS);
        }
}

/* Image im under light lk: luminance (w*h) and mask coverage (w*h). */
static void render(const vsi_colmap *m, const vsi_colmap_image *im, light_kind lk, double *lum,
                   double *cover) {
    size_t idx = (size_t)(im - m->images);
    if (!g_cover[idx]) render_all(m, idx);
    memcpy(lum, g_lum[idx][lk], sizeof(double) * W * H);
    memcpy(cover, g_cover[idx], sizeof(double) * W * H);
}

/* The true specular point of image im and its pixel; 0 if not visible. */
static int true_specular(const vsi_colmap *m, const vsi_colmap_image *im, light_kind lk,
                         double uv[2]) {
    const double *C = im->centre;
    double n[3] = {C[0] - CENTRE[0], C[1] - CENTRE[1], C[2] - CENTRE[2]}, p[3];
    norm3(n);
    if (lk == SUN) {
        double sun[3] = {SUN_DIR[0], SUN_DIR[1], SUN_DIR[2]};
        norm3(sun);
        for (int it = 0; it < 200; it++) {
            double v[3];
            for (int k = 0; k < 3; k++) p[k] = CENTRE[k] + RADIUS * n[k];
            for (int k = 0; k < 3; k++) v[k] = C[k] - p[k];
            norm3(v);
            for (int k = 0; k < 3; k++) n[k] = sun[k] + v[k];
            norm3(n);
        }
    }
    for (int k = 0; k < 3; k++) p[k] = CENTRE[k] + RADIUS * n[k];
    if (vsi_colmap_project(&m->cameras[im->camera], im, p, uv) != VSI_OK) return 0;
    return uv[0] > 3 && uv[1] > 3 && uv[0] < W - 3 && uv[1] < H - 3;
}

/* ---- writers (8/16-bit grey PNG, JPEG) ------------------------------------ */

/* One grey PNG writer: w x h values v in [0, 1] (NULL: all black) at 8 or
 * 16 bits, or with alpha (grey 0 everywhere, v in the 8-bit alpha). */
static void write_grey_png(const char *path, int w, int h, const double *v, int bits, int alpha) {
    FILE *f = fopen(path, "wb");
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png_create_info_struct(png);
    if (!f || !png || !info || setjmp(png_jmpbuf(png))) {
        fprintf(stderr, "cannot write %s\n", path);
        exit(1);
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, bits,
                 alpha ? PNG_COLOR_TYPE_GRAY_ALPHA : PNG_COLOR_TYPE_GRAY, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_write_info(png, info);
    unsigned char *row = calloc((size_t)w, 2);
    for (int j = 0; j < h; j++) {
        for (int i = 0; v && i < w; i++) {
            double x = v[j * w + i];
            x = x < 0 ? 0 : x > 1 ? 1 : x;
            if (alpha) {
                row[2 * i] = 0, row[2 * i + 1] = (unsigned char)lround(x * 255);
            } else if (bits == 16) {
                unsigned q = (unsigned)lround(x * 65535);
                row[2 * i] = (unsigned char)(q >> 8), row[2 * i + 1] = (unsigned char)(q & 255);
            } else {
                row[i] = (unsigned char)lround(x * 255);
            }
        }
        png_write_row(png, row);
    }
    free(row);
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    fclose(f);
}

static void write_png(const char *path, const double *v, int bits) {
    write_grey_png(path, W, H, v, bits, 0);
}

/* A black 8-bit grey PNG of any size (bad-input cases: sizes the data or
 * the model cannot hold). */
static void write_blank_png(const char *path, int w, int h) {
    write_grey_png(path, w, h, NULL, 8, 0);
}

/* A grey + alpha PNG: grey 0 everywhere, the values in the alpha channel. */
static void write_png_alpha(const char *path, const double *v) {
    write_grey_png(path, W, H, v, 8, 1);
}

static void write_jpeg(const char *path, const double *v, int quality) {
    FILE *f = fopen(path, "wb");
    if (!f) exit(1);
    struct jpeg_compress_struct c;
    struct jpeg_error_mgr e;
    c.err = jpeg_std_error(&e);
    jpeg_create_compress(&c);
    jpeg_stdio_dest(&c, f);
    c.image_width = W;
    c.image_height = H;
    c.input_components = 3;
    c.in_color_space = JCS_RGB;
    jpeg_set_defaults(&c);
    jpeg_set_quality(&c, quality, TRUE);
    jpeg_start_compress(&c, TRUE);
    unsigned char row[W * 3];
    while (c.next_scanline < H) {
        int j = (int)c.next_scanline;
        for (int i = 0; i < W; i++) {
            double x = v[j * W + i];
            x = x < 0 ? 0 : x > 1 ? 1 : x;
            row[3 * i] = row[3 * i + 1] = row[3 * i + 2] = (unsigned char)lround(x * 255);
        }
        JSAMPROW rp = row;
        jpeg_write_scanlines(&c, &rp, 1);
    }
    jpeg_finish_compress(&c);
    jpeg_destroy_compress(&c);
    fclose(f);
}

static void write_bytes(const char *path, const void *d, size_t n) {
    FILE *f = fopen(path, "wb");
    if (!f) exit(1);
    fwrite(d, 1, n, f);
    fclose(f);
}

static unsigned char *slurp(const char *path, size_t *n) {
    FILE *f = fopen(path, "rb");
    if (!f) exit(1);
    fseek(f, 0, SEEK_END);
    *n = (size_t)ftell(f);
    fseek(f, 0, SEEK_SET);
    unsigned char *d = malloc(*n + 1);
    if (fread(d, 1, *n, f) != *n) exit(1);
    fclose(f);
    return d;
}

/* ---- the highlights ------------------------------------------------------- */

static double test_highlights(const vsi_colmap *m, double *lum, double *cover) {
    static const char *const KIND[3] = {"flash", "sun", "matte"};
    double worst = 0;
    vsi_highlight_options o;
    vsi_highlight_options_default(&o);
    for (int lk = FLASH; lk <= MATTE; lk++)
        for (int i = 0; i < NIMG; i++) {
            const vsi_colmap_image *im = &m->images[i];
            render(m, im, (light_kind)lk, lum, cover);
            char path[4300];
            /* flash: 8-bit PNG and JPEG in turn; sun: 16-bit PNG; matte: 8-bit PNG */
            const int jpeg = lk == FLASH && i % 2;
            snprintf(path, sizeof path, "%s/%s_%s.%s", g_dir, KIND[lk], im->name,
                     jpeg ? "jpg" : "png");
            if (jpeg)
                write_jpeg(path, lum, 95);
            else
                write_png(path, lum, lk == SUN ? 16 : 8);
            vsi_highlight *h = NULL;
            size_t n = 0;
            vsi_highlight_info info;
            char err[1024];
            vsi_status st = vsi_highlights_find(path, &o, &h, &n, &info, err, sizeof err);
            CHECK(st == VSI_OK, "%s: %s", path, err);
            double uv[2];
            int visible = lk != MATTE && true_specular(m, im, (light_kind)lk, uv);
            if (lk == MATTE) {
                CHECK(n == 0, "%s: %zu highlights on a matte sphere (blobs %zu, large %zu)", path,
                      n, info.blobs, info.rejected_large);
            } else {
                CHECK(visible, "%s: the specular point is not in view", path);
                CHECK(n == 1, "%s: %zu highlights, expected 1 (blobs %zu: %zu large, %zu border, "
                      "%zu low contrast)",
                      path, n, info.blobs, info.rejected_large, info.rejected_border,
                      info.rejected_contrast);
                for (size_t k = 0; k < n; k++) {
                    double e = hypot(h[k].u - uv[0], h[k].v - uv[1]);
                    if (e > worst) worst = e;
                    CHECK(e < 1.0, "%s: highlight at (%.3f, %.3f), true (%.3f, %.3f): %.3f px", path,
                          h[k].u, h[k].v, uv[0], uv[1], e);
                    printf("  %-22s %-5s %4s area %3zu  found (%.3f, %.3f) true (%.3f, %.3f) "
                           "error %.3f px\n",
                           im->name, KIND[lk], jpeg ? "JPEG" : lk == SUN ? "P16" : "PNG",
                           h[k].area, h[k].u, h[k].v, uv[0], uv[1], e);
                }
            }
            vsi_highlights_free(h);
        }
    return worst;
}

/* ---- the masks -------------------------------------------------------------- */

/* Writes the masks (coverage, or binary at 0.5) of every image into dir:
 * even images as NAME.png (COLMAP's), odd ones as NAME with .png instead of
 * its extension -- here the same stem, so odd ones get "shot_N.png.png"
 * versus "shot_N.png": both conventions in one run. */
static void write_masks(const vsi_colmap *m, const char *dir, int binary, double *lum,
                        double *cover) {
    const int alpha = binary == 2; /* 2: anti-aliased, in the alpha channel of a grey+alpha PNG */
    if (alpha) binary = 0;
    mkdir(dir, 0777);
    for (int i = 0; i < NIMG; i++) {
        const vsi_colmap_image *im = &m->images[i];
        render(m, im, MATTE, lum, cover);
        if (binary)
            for (int k = 0; k < W * H; k++) cover[k] = cover[k] > 0.5 ? 1 : 0;
        char path[8800];
        if (i % 2)
            snprintf(path, sizeof path, "%s/%s", dir, im->name); /* shot_N.png: stem + .png */
        else
            snprintf(path, sizeof path, "%s/%s.png", dir, im->name);
        if (alpha)
            write_png_alpha(path, cover);
        else
            write_png(path, cover, i == 2 ? 16 : 8);
    }
}

/* Imports the model with the masks of dir; the worst contour normal error
 * (degrees) against the sphere's normal at each ray's tangent point. */
static double contour_error(const vsi_colmap *m, const char *dir, size_t *ncontours,
                            double *worst_miss_px) {
    vsi_colmap_import_options o;
    vsi_colmap_import_options_default(&o);
    o.min_track_length = 1;
    o.masks = dir;
    vsi_problem *p = vsi_problem_new();
    vsi_colmap_import_info info;
    char err[2048], out[4300];
    snprintf(out, sizeof out, "%s/contours.txt", g_dir);
    vsi_status st = vsi_colmap_import(m, &o, p, out, &info, err, sizeof err);
    CHECK(st == VSI_OK, "import with masks %s: %s", dir, err);
    CHECK(info.masks == NIMG, "%zu masks read, expected %d", info.masks, NIMG);
    double worst = 0;
    *worst_miss_px = 0;
    *ncontours = 0;
    for (size_t i = 0; i < vsi_constraint_count(p); i++) {
        vsi_constraint_info c;
        vsi_get_constraint(p, i, &c);
        if (c.kind != VSI_CONTOUR) continue;
        (*ncontours)++;
        double oc[3], q[3], nt[3];
        for (int k = 0; k < 3; k++) oc[k] = CENTRE[k] - c.position[k];
        double t = dot3(oc, c.direction);
        for (int k = 0; k < 3; k++) q[k] = c.position[k] + t * c.direction[k];
        for (int k = 0; k < 3; k++) nt[k] = q[k] - CENTRE[k];
        double dist = sqrt(dot3(nt, nt));
        norm3(nt);
        double cs = dot3(nt, c.normal);
        double ang = acos(cs > 1 ? 1 : cs < -1 ? -1 : cs) * 180 / 3.14159265358979323846;
        if (ang > worst) worst = ang;
        /* how far the ray passes from tangency, in pixels (420 px per unit at 4.5 units) */
        double miss = fabs(dist - RADIUS) / t * 420;
        if (miss > *worst_miss_px) *worst_miss_px = miss;
    }
    CHECK(info.contours == *ncontours, "info says %zu contours, the problem has %zu",
          info.contours, *ncontours);
    vsi_problem_free(p);
    return worst;
}

/* ---- bad inputs ------------------------------------------------------------- */

static void expect_image_error(const char *what, const void *data, size_t len, const char *msg) {
    vsi_highlight_options o;
    vsi_highlight_options_default(&o);
    vsi_highlight *h = NULL;
    size_t n = 0;
    char err[1024];
    vsi_status st = vsi_highlights_find_memory(what, data, len, &o, &h, &n, NULL, err, sizeof err);
    CHECK(st == VSI_ERR_INVALID_ARGUMENT, "%s: accepted (status %d)", what, st);
    CHECK(strstr(err, msg) != NULL, "%s: message '%s' lacks '%s'", what, err, msg);
    printf("  %-28s -> %s\n", what, err);
    CHECK(h == NULL && n == 0, "%s: results on error", what);
}

static void expect_mask_error(const vsi_colmap *m, const char *dir, const char *msg) {
    vsi_colmap_import_options o;
    vsi_colmap_import_options_default(&o);
    o.min_track_length = 1;
    o.masks = dir;
    char err[2048], out[4300];
    snprintf(out, sizeof out, "%s/bad_out.txt", g_dir);
    vsi_problem *p = vsi_problem_new();
    vsi_status st = vsi_colmap_import(m, &o, p, out, NULL, err, sizeof err);
    CHECK(st != VSI_OK, "masks %s: accepted", dir);
    CHECK(strstr(err, msg) != NULL, "masks %s: message '%s' lacks '%s'", dir, err, msg);
    CHECK(vsi_constraint_count(p) == 0, "masks %s: constraints added on error", dir);
    CHECK(access(out, F_OK) != 0, "masks %s: a file written on error", dir);
    printf("  %-28s -> %s\n", strrchr(dir, '/') + 1, err);
    vsi_problem_free(p);
}

static void test_bad(const vsi_colmap *m, double *lum, double *cover) {
    char path[8800], dir[4300];
    size_t n;
    render(m, &m->images[0], FLASH, lum, cover);
    snprintf(path, sizeof path, "%s/good.png", g_dir);
    write_png(path, lum, 8);
    unsigned char *png = slurp(path, &n);
    expect_image_error("empty file", "", 0, "not an image");
    expect_image_error("text file", "IMG_0001.JPG 12 34\n", 19, "not an image");
    expect_image_error("truncated PNG", png, n / 2, "truncated PNG");
    expect_image_error("PNG header only", png, 40, "truncated PNG");
    unsigned char *bad = malloc(n);
    memcpy(bad, png, n);
    for (size_t k = 60; k < n && k < 400; k++) bad[k] ^= 0x5a; /* the image data */
    expect_image_error("corrupt PNG data", bad, n, "PNG");
    memcpy(bad, png, n);
    bad[16] = 0x7f; /* width 2^31+: IHDR's CRC no longer matches */
    expect_image_error("corrupt PNG header", bad, n, "corrupt PNG");
    free(bad);
    free(png);
    snprintf(path, sizeof path, "%s/good.jpg", g_dir);
    write_jpeg(path, lum, 90);
    unsigned char *jpg = slurp(path, &n);
    expect_image_error("truncated JPEG", jpg, n / 2, "truncated JPEG");
    expect_image_error("JPEG header only", jpg, 200, "JPEG");
    free(jpg);
    {
        /* a 4000 x 3000 PNG cut to 300 bytes: its header claims more than the data can hold */
        write_blank_png(path, 4000, 3000);
        unsigned char *big = slurp(path, &n);
        expect_image_error("a size the data cannot hold", big, 300,
                           "truncated PNG (300 bytes cannot hold 4000x3000 pixels)");
        free(big);
    }
    expect_image_error("EXR magic only", "\x76\x2f\x31\x01\x02\0\0\0", 8, "EXR");

    /* masks */
    snprintf(dir, sizeof dir, "%s/masks_none", g_dir);
    mkdir(dir, 0777);
    snprintf(path, sizeof path, "%s/other.png.png", dir);
    write_png(path, cover, 8);
    expect_mask_error(m, dir, "no mask for any of the model's 6 images");

    snprintf(dir, sizeof dir, "%s/masks_size", g_dir);
    mkdir(dir, 0777);
    snprintf(path, sizeof path, "%s/%s.png", dir, m->images[1].name);
    write_blank_png(path, 200, 150);
    expect_mask_error(m, dir, "the mask is 200x150 pixels, image shot_1.png is 400x300");

    snprintf(dir, sizeof dir, "%s/masks_full", g_dir);
    mkdir(dir, 0777);
    snprintf(path, sizeof path, "%s/%s.png", dir, m->images[0].name);
    for (int k = 0; k < W * H; k++) lum[k] = 1;
    write_png(path, lum, 8);
    expect_mask_error(m, dir, "give no contour");

    snprintf(dir, sizeof dir, "%s/masks_two", g_dir);
    mkdir(dir, 0777);
    render(m, &m->images[0], MATTE, lum, cover);
    /* image "shot_0.png": both shot_0.png.png and shot_0.png would be its mask */
    snprintf(path, sizeof path, "%s/shot_0.png.png", dir);
    write_png(path, cover, 8);
    snprintf(path, sizeof path, "%s/shot_0.png", dir);
    write_png(path, cover, 8);
    /* both name the same path for "shot_0.png" (stem "shot_0" + .png = the name itself) only
     * when they differ: here DIR/shot_0.png.png and DIR/shot_0.png are two files */
    expect_mask_error(m, dir, "has two masks");

    snprintf(dir, sizeof dir, "%s/masks_corrupt", g_dir);
    mkdir(dir, 0777);
    snprintf(path, sizeof path, "%s/%s.png", dir, m->images[0].name);
    write_bytes(path, "\x89PNG\r\n\x1a\n garbage", 17);
    expect_mask_error(m, dir, "shot_0.png.png: truncated PNG");

    snprintf(dir, sizeof dir, "%s/masks_text", g_dir);
    mkdir(dir, 0777);
    snprintf(path, sizeof path, "%s/%s.png", dir, m->images[0].name);
    write_bytes(path, "not a mask\n", 11);
    expect_mask_error(m, dir, "not an image");
}

int main(int argc, char **argv) {
    if (argc == 3 && strcmp(argv[1], "--write") == 0) {
        snprintf(g_dir, sizeof g_dir, "%s", argv[2]);
        mkdir(g_dir, 0777);
    } else {
        snprintf(g_dir, sizeof g_dir, "/tmp/vsi_test_photos_%ld", (long)getpid());
        if (mkdir(g_dir, 0700) != 0) return 1;
    }
    char sub[4200];
    snprintf(sub, sizeof sub, "%s/model", g_dir);
    mkdir(sub, 0777);
    (void)syn_model; /* colmap_synth.h's model is test_colmap's */
    vsi_colmap *m = read_model();
    double *lum = malloc(sizeof(double) * W * H), *cover = malloc(sizeof(double) * W * H);

    printf("highlights (%d images x flash, sun, matte; %dx%d, %dx%d samples a pixel):\n", NIMG, W, H,
           SS, SS);
    double hl = test_highlights(m, lum, cover);
    printf("highlights: worst error %.3f px (bound 1)\n", hl);

    char dir[4300];
    snprintf(dir, sizeof dir, "%s/masks", g_dir);
    write_masks(m, dir, 0, lum, cover);
    size_t nc;
    double miss;
    double e_aa = contour_error(m, dir, &nc, &miss);
    printf("contours, anti-aliased masks: %zu records, worst normal error %.3f deg, rays within "
           "%.3f px of tangency\n",
           nc, e_aa, miss);
    CHECK(nc > 200, "only %zu contour records", nc);
    CHECK(e_aa < 1.0, "anti-aliased masks: normal error %.3f deg", e_aa);
    /* the same masks in the alpha channel (grey 0): the alpha channel is the mask */
    snprintf(dir, sizeof dir, "%s/masks_alpha", g_dir);
    write_masks(m, dir, 2, lum, cover);
    size_t nca;
    double e_alpha = contour_error(m, dir, &nca, &miss);
    CHECK(nca == nc && fabs(e_alpha - e_aa) < 0.02,
          "alpha-channel masks: %zu records, %.3f deg; grey: %zu, %.3f deg", nca, e_alpha, nc,
          e_aa);
    snprintf(dir, sizeof dir, "%s/masks_binary", g_dir);
    write_masks(m, dir, 1, lum, cover);
    double e_bin = contour_error(m, dir, &nc, &miss);
    printf("contours, binary masks: %zu records, worst normal error %.3f deg, rays within %.3f px "
           "of tangency\n",
           nc, e_bin, miss);
    /* a binary mask's boundary is quantised to whole pixels: near the axis
     * directions its runs are flat for ~sqrt(2 R) pixels (docs/photographs.md) */
    CHECK(e_bin < 3.0, "binary masks: normal error %.3f deg", e_bin);

    printf("bad inputs:\n");
    test_bad(m, lum, cover);

    free(lum);
    free(cover);
    for (int i = 0; i < NIMG; i++) {
        for (int k = 0; k < 3; k++) free(g_lum[i][k]);
        free(g_cover[i]);
    }
    vsi_colmap_free(m);
    if (argc != 3) {
        char cmd[4400];
        snprintf(cmd, sizeof cmd, "rm -rf '%s'", g_dir);
        if (system(cmd) != 0) fprintf(stderr, "could not remove %s\n", g_dir);
    }
    printf(g_fail ? "FAILED\n" : "ok\n");
    return g_fail;
}
