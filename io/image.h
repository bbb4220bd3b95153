/*
 * image.h — the library's one image reader (PNG, JPEG, EXR) and the PNG
 * writer of the highlight previews (io/image.cpp), the highlight detector
 * (io/highlights.c) and the mask contours (io/masks.c). Internal: never
 * installed; C and C++ alike. Names start "vsiimg_" so that libvsi.so's
 * version script (vsi_*) does not export them.
 */
#ifndef VSI_IO_IMAGE_H
#define VSI_IO_IMAGE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/* An image as one float channel, row-major, row 0 at the top. */
typedef struct vsiimg {
    int w, h;
    float *v;           /* w*h values */
    const char *format; /* "PNG", "JPEG", "EXR" */
    int bits;           /* bits per sample as stored (8, 16; 16 or 32 for EXR) */
    int channel;        /* what v holds: VSIIMG_LUMINANCE or VSIIMG_ALPHA */
} vsiimg;

#define VSIIMG_LUMINANCE 0 /* 0.2126 R + 0.7152 G + 0.0722 B (grey as is) */
#define VSIIMG_MASK 1      /* asked for: the alpha channel if there is one, else the luminance */
#define VSIIMG_ALPHA 1     /* held: the alpha channel */

/* The largest side accepted, and the largest number of pixels. */
#define VSIIMG_MAX_SIDE 65536
#define VSIIMG_MAX_PIXELS (1 << 28)

/* Reads an image from memory (name for messages); the format from its first
 * bytes, not the name. PNG and JPEG values are scaled to [0, 1] (as stored,
 * no gamma decoding), EXR values are as stored (linear). 0 on success; -1
 * with "NAME: what is wrong" in err (not an image, truncated, unsupported
 * bit depth, ...); -2 out of memory. Never crashes on corrupt data. */
int vsiimg_read_memory(const char *name, const void *data, size_t len, int what, vsiimg *out,
                       char *err, size_t errlen);

/* The same from a file. */
int vsiimg_read(const char *path, int what, vsiimg *out, char *err, size_t errlen);

void vsiimg_free(vsiimg *im);

/* Writes an 8-bit RGB PNG (rgb: w*h*3 bytes) to path directly. 0 on success,
 * else -1 with a message. */
int vsiimg_write_png_rgb(const char *path, int w, int h, const unsigned char *rgb, char *err,
                         size_t errlen);

/* ---- the silhouette contours of a mask (io/masks.c) ---------------------- */

/* A point on a mask's boundary: (u, v) in COLMAP pixels (the top-left
 * pixel's centre at (0.5, 0.5)) on the 0.5 iso-contour, and the unit image
 * tangent (tu, tv), oriented so that (tv, -tu) points out of the mask. */
typedef struct vsiimg_contour_point {
    double u, v, tu, tv;
} vsiimg_contour_point;

/* Samples the 0.5 iso-contour of mask m (values in [0, 1], the object > 0.5)
 * after a Gaussian blur of standard deviation blur pixels (0: none), every
 * step pixels of arc length; points within `border` pixels of the image's
 * edge are left out (the frame cuts the object there), and so are contours
 * shorter than 3 steps (specks). *out is malloc'd (free it); -2 when out of
 * memory, else 0. */
int vsiimg_contours(const vsiimg *m, double blur, double step, double border,
                    vsiimg_contour_point **out, size_t *n);

#ifdef __cplusplus
}
#endif
#endif /* VSI_IO_IMAGE_H */
