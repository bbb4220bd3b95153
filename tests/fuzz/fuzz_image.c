/*
 * fuzz_image.c — libFuzzer target for the image reader (io/image.cpp: PNG,
 * JPEG, EXR from memory), the highlight detector (io/highlights.c) and the
 * mask contours (io/masks.c).
 *
 * Input: the bytes of one image file. It is searched for highlights
 * (vsi_highlights_find_memory, default options), then read as a mask and
 * its contours traced. Besides the sanitizers the target checks:
 *   - the status is OK, INVALID_ARGUMENT or OUT_OF_MEMORY; a failure has a
 *     message naming the input and gives no highlights;
 *   - highlights lie inside the image with a finite peak and an area within
 *     the options' bounds; contour points lie inside the image with a unit
 *     tangent.
 */
#include <math.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "io/image.h"
#include "vsi.h"

#include "fuzz_require.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size) {
    char err[1024];
    vsi_highlight_options o;
    vsi_highlight_options_default(&o);
    vsi_highlight *h = NULL;
    size_t n = 99;
    vsi_highlight_info info;
    vsi_status st = vsi_highlights_find_memory("in.img", data, size, &o, &h, &n, &info, err,
                                               sizeof err);
    REQUIRE(st == VSI_OK || st == VSI_ERR_INVALID_ARGUMENT || st == VSI_ERR_OUT_OF_MEMORY,
            "status %d: %s", (int)st, err);
    if (st != VSI_OK) {
        REQUIRE(h == NULL && n == 0, "results on failure");
        REQUIRE(strncmp(err, "in.img: ", 8) == 0, "message '%s' does not name the input", err);
    } else {
        for (size_t k = 0; k < n; k++) {
            REQUIRE(h[k].u > 0 && h[k].u < info.width && h[k].v > 0 && h[k].v < info.height,
                    "highlight (%g, %g) outside %dx%d", h[k].u, h[k].v, info.width, info.height);
            REQUIRE(isfinite(h[k].peak) && h[k].area >= o.min_area && h[k].area <= info.max_area,
                    "peak %g area %zu", h[k].peak, h[k].area);
        }
    }
    vsi_highlights_free(h);

    vsiimg m;
    int rc = vsiimg_read_memory("in.img", data, size, VSIIMG_MASK, &m, err, sizeof err);
    REQUIRE(rc == 0 || rc == -1 || rc == -2, "read rc %d", rc);
    if (rc == 0) {
        REQUIRE(m.w >= 1 && m.h >= 1 && m.v, "size %dx%d", m.w, m.h);
        for (size_t i = 0; i < (size_t)m.w * m.h; i++) REQUIRE(isfinite(m.v[i]), "value %zu", i);
        vsiimg_contour_point *c = NULL;
        size_t nc = 0;
        if ((size_t)m.w * m.h <= 1u << 20) {
            rc = vsiimg_contours(&m, 1.0, 5.0, 2.0, &c, &nc);
            REQUIRE(rc == 0 || rc == -2, "contours rc %d", rc);
            for (size_t k = 0; k < nc; k++) {
                REQUIRE(c[k].u >= 0 && c[k].u <= m.w && c[k].v >= 0 && c[k].v <= m.h,
                        "contour point (%g, %g) outside", c[k].u, c[k].v);
                REQUIRE(fabs(hypot(c[k].tu, c[k].tv) - 1) < 1e-9, "tangent length");
            }
            free(c);
        }
        vsiimg_free(&m);
    }
    return 0;
}
