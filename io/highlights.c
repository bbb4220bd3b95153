/*
 * highlights.c — specular highlights found in a photograph (vsi.h,
 * "Highlights in photographs"; `vsi highlights`; docs/photographs.md).
 *
 * A highlight is a small, near-saturated blob: an 8-connected component of
 * the pixels at or above a level (a fraction of the image's maximum, or an
 * absolute value), neither too small nor too large (a large bright region
 * is a lamp, a window or a white diffuse patch, not a mirror image of the
 * light), not touching the image's border (it may be cut), and standing out
 * from the ring of pixels around it. Its position is the centroid of the
 * blob's pixels weighted by how far they rise above the level, in COLMAP's
 * pixel convention: pixel (i, j) is centred at (i + 0.5, j + 0.5).
 */
#include "message.h"
#include "vsi.h"

#include "io/image.h"

#include <math.h>
#include <stdint.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

void vsi_highlight_options_default(vsi_highlight_options *o) {
    if (!o) return;
    memset(o, 0, sizeof *o);
    o->threshold = 0.9;
    o->level = 0;
    o->min_area = 1;
    o->max_area = 0;
    o->min_contrast = 0.2;
}

/* max_area 0: 0.1% of the image, at least 16 pixels. */
static size_t max_area_of(const vsi_highlight_options *o, int w, int h) {
    if (o->max_area) return o->max_area;
    size_t a = (size_t)((double)w * h * 1e-3);
    return a < 16 ? 16 : a;
}

static int check_options(const vsi_highlight_options *o, char *err, size_t errlen) {
    if (!o) {
        vsiio_set_err(err, errlen, "highlights: no options (NULL)");
        return 0;
    }
    if (!(o->threshold > 0 && o->threshold <= 1)) {
        vsiio_set_err(err, errlen, "highlights: threshold %g is not within (0, 1]", o->threshold);
        return 0;
    }
    if (!(o->level >= 0) || !isfinite(o->level)) {
        vsiio_set_err(err, errlen,
                      "highlights: level %g must be a finite number >= 0 (0: use the threshold)",
                      o->level);
        return 0;
    }
    if (o->min_area < 1 || (o->max_area && o->max_area < o->min_area)) {
        vsiio_set_err(err, errlen, "highlights: areas must be 1 <= min_area <= max_area (%zu, %zu)",
                      o->min_area, o->max_area);
        return 0;
    }
    if (!(o->min_contrast >= 0 && o->min_contrast <= 1)) {
        vsiio_set_err(err, errlen, "highlights: min_contrast %g is not within [0, 1]",
                      o->min_contrast);
        return 0;
    }
    return 1;
}

/* The blobs of image im. */
static vsi_status detect(const vsiimg *im, const vsi_highlight_options *o, vsi_highlight **out,
                         size_t *nout, vsi_highlight_info *info, char *err, size_t errlen) {
    const int w = im->w, h = im->h;
    const size_t np = (size_t)w * h;
    double mx = 0;
    for (size_t i = 0; i < np; i++)
        if (im->v[i] > mx) mx = im->v[i];
    const double level = o->level > 0 ? o->level : o->threshold * mx;
    const size_t amax = max_area_of(o, w, h);
    info->max = mx;
    info->level = level;
    info->max_area = amax;
    if (!(mx > 0) || !(level > 0)) return VSI_OK; /* a black image: nothing bright */
    /* 1: queued or done; pixel indices fit 32 bits (VSIIMG_MAX_PIXELS) */
    unsigned char *done = calloc(np, 1);
    uint32_t *stack = malloc(np * sizeof *stack);
    uint32_t *blob = malloc(np * sizeof *blob);
    size_t cap = 0;
    if (!done || !stack || !blob) {
        free(done);
        free(stack);
        free(blob);
        vsiio_set_err(err, errlen, "highlights: out of memory (%dx%d image)", w, h);
        return VSI_ERR_OUT_OF_MEMORY;
    }
    vsi_status st = VSI_OK;
    for (size_t s = 0; s < np && st == VSI_OK; s++) {
        if (done[s] || !(im->v[s] >= level)) continue;
        size_t top = 0, nb = 0;
        stack[top++] = (uint32_t)s;
        done[s] = 1;
        int border = 0, x0 = w, y0 = h, x1 = -1, y1 = -1;
        double peak = 0;
        while (top) {
            size_t p = stack[--top];
            blob[nb++] = (uint32_t)p;
            int x = (int)(p % w), y = (int)(p / w);
            if (x == 0 || y == 0 || x == w - 1 || y == h - 1) border = 1;
            x0 = x < x0 ? x : x0, x1 = x > x1 ? x : x1, y0 = y < y0 ? y : y0, y1 = y > y1 ? y : y1;
            if (im->v[p] > peak) peak = im->v[p];
            for (int dy = -1; dy <= 1; dy++)
                for (int dx = -1; dx <= 1; dx++) {
                    int xx = x + dx, yy = y + dy;
                    if (xx < 0 || yy < 0 || xx >= w || yy >= h) continue;
                    size_t q = (size_t)yy * w + xx;
                    if (!done[q] && im->v[q] >= level) {
                        done[q] = 1;
                        stack[top++] = (uint32_t)q;
                    }
                }
        }
        info->blobs++;
        if (nb < o->min_area) {
            info->rejected_small++;
            continue;
        }
        if (nb > amax) {
            info->rejected_large++;
            continue;
        }
        if (border) {
            info->rejected_border++;
            continue;
        }
        /* the ring: the box grown by 4 pixels, minus the box grown by 2 */
        double rs = 0;
        size_t rn = 0;
        for (int y = y0 - 4; y <= y1 + 4; y++)
            for (int x = x0 - 4; x <= x1 + 4; x++) {
                if (x < 0 || y < 0 || x >= w || y >= h) continue;
                if (x >= x0 - 2 && x <= x1 + 2 && y >= y0 - 2 && y <= y1 + 2) continue;
                rs += im->v[(size_t)y * w + x];
                rn++;
            }
        const double ring = rn ? rs / (double)rn : 0;
        if (!((peak - ring) >= o->min_contrast * peak)) {
            info->rejected_contrast++;
            continue;
        }
        double sw = 0, su = 0, sv = 0;
        for (size_t k = 0; k < nb; k++) {
            size_t p = blob[k];
            double wt = im->v[p] - level;
            sw += wt;
            su += wt * ((double)(p % w) + 0.5);
            sv += wt * ((double)(p / w) + 0.5);
        }
        if (!(sw > 0)) { /* a flat blob exactly at the level: its area's centroid */
            sw = su = sv = 0;
            for (size_t k = 0; k < nb; k++) {
                sw += 1;
                su += (double)(blob[k] % w) + 0.5;
                sv += (double)(blob[k] / w) + 0.5;
            }
        }
        if (*nout == cap) {
            size_t nc = cap ? cap * 2 : 16;
            vsi_highlight *no = realloc(*out, nc * sizeof *no);
            if (!no) {
                vsiio_set_err(err, errlen, "highlights: out of memory");
                st = VSI_ERR_OUT_OF_MEMORY;
                break;
            }
            *out = no;
            cap = nc;
        }
        vsi_highlight hl = {su / sw, sv / sw, peak, nb};
        (*out)[(*nout)++] = hl;
    }
    free(done);
    free(stack);
    free(blob);
    return st;
}

static vsi_status find_common(const char *name, const void *data, size_t len, const char *path,
                              const vsi_highlight_options *o, vsi_highlight **out, size_t *n,
                              vsi_highlight_info *info, char *err, size_t errlen) {
    if (err && errlen) err[0] = '\0';
    if (!out || !n) {
        vsiio_set_err(err, errlen, "vsi_highlights_find: NULL output");
        return VSI_ERR_INVALID_ARGUMENT;
    }
    *out = NULL;
    *n = 0;
    vsi_highlight_info local;
    if (!info) info = &local;
    memset(info, 0, sizeof *info);
    if (!check_options(o, err, errlen)) return VSI_ERR_INVALID_ARGUMENT;
    vsiimg im;
    int rc = path ? vsiimg_read(path, VSIIMG_LUMINANCE, &im, err, errlen)
                  : vsiimg_read_memory(name, data, len, VSIIMG_LUMINANCE, &im, err, errlen);
    if (rc != 0) return rc == -2 ? VSI_ERR_OUT_OF_MEMORY : VSI_ERR_INVALID_ARGUMENT;
    info->width = im.w;
    info->height = im.h;
    snprintf(info->format, sizeof info->format, "%s", im.format);
    vsi_status st = detect(&im, o, out, n, info, err, errlen);
    vsiimg_free(&im);
    if (st != VSI_OK) {
        free(*out);
        *out = NULL;
        *n = 0;
    }
    return st;
}

vsi_status vsi_highlights_find(const char *image_path, const vsi_highlight_options *o,
                               vsi_highlight **out, size_t *n, vsi_highlight_info *info, char *err,
                               size_t errlen) {
    if (!image_path) {
        vsiio_set_err(err, errlen, "vsi_highlights_find: no image path (NULL)");
        return VSI_ERR_INVALID_ARGUMENT;
    }
    return find_common(NULL, NULL, 0, image_path, o, out, n, info, err, errlen);
}

vsi_status vsi_highlights_find_memory(const char *name, const void *data, size_t len,
                                      const vsi_highlight_options *o, vsi_highlight **out,
                                      size_t *n, vsi_highlight_info *info, char *err,
                                      size_t errlen) {
    if (!data && len) {
        vsiio_set_err(err, errlen, "vsi_highlights_find_memory: no data (NULL)");
        return VSI_ERR_INVALID_ARGUMENT;
    }
    return find_common(name ? name : "<image>", data ? data : "", len, NULL, o, out, n, info, err,
                       errlen);
}

void vsi_highlights_free(vsi_highlight *h) { free(h); }

/* One pixel of the preview, if inside. */
static void put(unsigned char *rgb, int w, int h, int x, int y, const unsigned char c[3]) {
    if (x < 0 || y < 0 || x >= w || y >= h) return;
    memcpy(rgb + 3 * ((size_t)y * w + x), c, 3);
}

vsi_status vsi_highlights_preview(const char *image_path, const vsi_highlight *hl, size_t n,
                                  const char *png_path, char *err, size_t errlen) {
    if (err && errlen) err[0] = '\0';
    if (!image_path || !png_path || (n && !hl)) {
        vsiio_set_err(err, errlen, "vsi_highlights_preview: NULL argument");
        return VSI_ERR_INVALID_ARGUMENT;
    }
    vsiimg im;
    int rc = vsiimg_read(image_path, VSIIMG_LUMINANCE, &im, err, errlen);
    if (rc != 0) return rc == -2 ? VSI_ERR_OUT_OF_MEMORY : VSI_ERR_INVALID_ARGUMENT;
    const size_t np = (size_t)im.w * im.h;
    unsigned char *rgb = malloc(np * 3);
    if (!rgb) {
        vsiimg_free(&im);
        vsiio_set_err(err, errlen, "%s: out of memory", png_path);
        return VSI_ERR_OUT_OF_MEMORY;
    }
    /* grey, scaled so that the image's maximum is white (EXR values are linear, any range) */
    double mx = 0;
    for (size_t i = 0; i < np; i++)
        if (im.v[i] > mx) mx = im.v[i];
    const double s = strcmp(im.format, "EXR") == 0 && mx > 0 ? 1.0 / mx : 1.0;
    for (size_t i = 0; i < np; i++) {
        double v = im.v[i] * s;
        unsigned char g = (unsigned char)lround(255 * (v < 0 ? 0 : v > 1 ? 1 : v));
        rgb[3 * i] = rgb[3 * i + 1] = rgb[3 * i + 2] = g;
    }
    /* a red circle of radius 6 and a cross through each detection */
    static const unsigned char red[3] = {255, 0, 0};
    for (size_t k = 0; k < n; k++) {
        const double u = hl[k].u, v = hl[k].v;
        if (!isfinite(u) || !isfinite(v)) continue;
        int cx = (int)floor(u), cy = (int)floor(v);
        for (int d = 2; d <= 9; d++) {
            put(rgb, im.w, im.h, cx + d, cy, red);
            put(rgb, im.w, im.h, cx - d, cy, red);
            put(rgb, im.w, im.h, cx, cy + d, red);
            put(rgb, im.w, im.h, cx, cy - d, red);
        }
        for (int a = 0; a < 96; a++) {
            double t = a * (2 * 3.14159265358979323846 / 96);
            put(rgb, im.w, im.h, (int)floor(u + 6 * cos(t)), (int)floor(v + 6 * sin(t)), red);
        }
    }
    rc = vsiimg_write_png_rgb(png_path, im.w, im.h, rgb, err, errlen);
    free(rgb);
    vsiimg_free(&im);
    return rc == 0 ? VSI_OK : VSI_ERR_IO;
}
