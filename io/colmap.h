/*
 * colmap.h — reading a COLMAP sparse model and turning it into constraints
 * (C11, vsi.h and parse.h only). These declarations move into vsi.h when the
 * constraint reader joins the library; their names stay (vsi_colmap_*).
 *
 * A model is a directory holding cameras, images and points3D, either as
 * COLMAP's binary files (cameras.bin, images.bin, points3D.bin: preferred
 * when present, as COLMAP does) or its text files (.txt). Supported camera
 * models: SIMPLE_PINHOLE, PINHOLE, SIMPLE_RADIAL, RADIAL, OPENCV; any other
 * is refused by name. Poses are COLMAP's, world to camera: x_cam = R X + t,
 * R from the unit quaternion (qw, qx, qy, qz), camera centre C = -R^T t.
 * Pixels are COLMAP's: the centre of the top-left pixel is (0.5, 0.5), so the
 * pixel with array indices (i, j) has its centre at (i + 0.5, j + 0.5).
 *
 * Every bad line is refused with "FILE:LINE: what is wrong", a binary file
 * that ends early with "FILE: truncated at byte N (reading ...)"; counts that
 * would need more bytes than the file has are refused before any allocation.
 * docs/photographs.md describes the workflow, docs/robustness.md the
 * messages.
 */
#ifndef VSI_COLMAP_H
#define VSI_COLMAP_H

#include <stddef.h>
#include <stdint.h>

#include "vsi.h"

#ifdef __cplusplus
extern "C" {
#endif

/** COLMAP's camera model ids (the five vsi reads). */
typedef enum vsi_colmap_camera_model {
    VSI_COLMAP_SIMPLE_PINHOLE = 0, /* f, cx, cy */
    VSI_COLMAP_PINHOLE = 1,        /* fx, fy, cx, cy */
    VSI_COLMAP_SIMPLE_RADIAL = 2,  /* f, cx, cy, k */
    VSI_COLMAP_RADIAL = 3,         /* f, cx, cy, k1, k2 */
    VSI_COLMAP_OPENCV = 4          /* fx, fy, cx, cy, k1, k2, p1, p2 */
} vsi_colmap_camera_model;

typedef struct vsi_colmap_camera {
    uint32_t id;
    vsi_colmap_camera_model model;
    uint64_t width, height; /* pixels, >= 1 */
    int nparams;            /* 3, 4, 4, 5 or 8 */
    double params[8];       /* COLMAP's order (above); focal lengths > 0 */
    size_t source;          /* where it was read: line (text) or byte offset (binary) */
} vsi_colmap_camera;

typedef struct vsi_colmap_image {
    uint32_t id;
    uint32_t camera_id;
    size_t camera;     /* index into vsi_colmap.cameras */
    double q[4];       /* qw, qx, qy, qz as read, normalised */
    double t[3];
    double R[9];       /* world to camera, row-major, from q */
    double centre[3];  /* C = -R^T t */
    char *name;        /* as in the model (no spaces) */
    uint64_t num_points2d;
    size_t source;
} vsi_colmap_image;

typedef struct vsi_colmap_point {
    uint64_t id;
    double xyz[3];
    uint8_t rgb[3];
    double error;          /* mean reprojection error, pixels (COLMAP: -1 if unknown) */
    uint64_t track_length; /* images that see it */
    size_t source;
} vsi_colmap_point;

/** A model as read. Arrays are sorted by id; image names are unique. */
typedef struct vsi_colmap {
    int binary; /* 1: read from the .bin files, 0: from the .txt files */
    size_t ncameras, nimages, npoints;
    vsi_colmap_camera *cameras;
    vsi_colmap_image *images;
    vsi_colmap_point *points;
} vsi_colmap;

/** Reads the model in directory dir (.bin files if all three exist, else
 *  .txt). On success *out holds a model to free with vsi_colmap_free.
 *  Returns VSI_ERR_INVALID_ARGUMENT for bad content, VSI_ERR_IO when a file
 *  is missing or unreadable, VSI_ERR_OUT_OF_MEMORY; err (if not NULL) then
 *  holds the message. Files are named "DIR/cameras.txt" etc. in messages. */
vsi_status vsi_colmap_read_dir(const char *dir, vsi_colmap **out, char *err, size_t errlen);

/** The same from memory: data[k], len[k] for cameras, images and points3D
 *  (k = 0, 1, 2), binary or text layout; names[k] are used in messages. */
vsi_status vsi_colmap_read_memory(int binary, const char *const names[3],
                                  const void *const data[3], const size_t len[3],
                                  vsi_colmap **out, char *err, size_t errlen);

/** Frees a model; NULL is a no-op. */
void vsi_colmap_free(vsi_colmap *m);

/** COLMAP's name of a camera model id ("OPENCV", "FULL_OPENCV", ...; also
 *  for the ids vsi refuses), NULL if COLMAP has no such id. */
const char *vsi_colmap_model_name(int model_id);

/** The camera with this id / the image with this name, NULL if none. */
const vsi_colmap_camera *vsi_colmap_find_camera(const vsi_colmap *m, uint32_t id);
const vsi_colmap_image *vsi_colmap_find_image(const vsi_colmap *m, const char *name);

/** Projects the world point X into image img (camera cam): pixel (u, v),
 *  distortion applied. VSI_ERR_INVALID_ARGUMENT if X is not in front of
 *  the camera (z <= 0). */
vsi_status vsi_colmap_project(const vsi_colmap_camera *cam, const vsi_colmap_image *img,
                              const double X[3], double uv[2]);

/** The world ray of pixel (u, v): origin = the camera centre, dir = the
 *  unit vector R^T (xn, yn, 1), where (xn, yn) is the undistorted
 *  normalised image point (Newton's method to 1e-12, at most 100 steps).
 *  VSI_ERR_NUMERICAL with a message in err when the undistortion does not
 *  converge or the pixel lies beyond the fold of the distortion. */
vsi_status vsi_colmap_backproject(const vsi_colmap_camera *cam, const vsi_colmap_image *img,
                                  double u, double v, double origin[3], double dir[3],
                                  char *err, size_t errlen);

/* ---- import: a model (+ highlights) to constraints ------------------------ */

typedef enum vsi_colmap_light_kind {
    VSI_COLMAP_LIGHT_NONE = 0,  /* not given */
    VSI_COLMAP_LIGHT_FLASH = 1, /* at the camera: l = -r, so N = -r */
    VSI_COLMAP_LIGHT_SUN = 2,   /* a direction towards the light, model frame */
    VSI_COLMAP_LIGHT_POINT = 3  /* a light position; l is taken at the depth of
                                   the kept points' centroid along the ray */
} vsi_colmap_light_kind;

typedef struct vsi_colmap_light {
    vsi_colmap_light_kind kind;
    double v[3]; /* SUN: direction, POINT: position */
} vsi_colmap_light;

/** Parses "flash", "sun:X,Y,Z" or "point:X,Y,Z" (numbers as in a
 *  constraint file). 0 on success, else -1 with a message in err. */
int vsi_colmap_parse_light(const char *text, vsi_colmap_light *out, char *err, size_t errlen);

typedef struct vsi_colmap_import_options {
    uint64_t min_track_length; /* keep points seen by at least this many images (3) */
    double max_error;          /* and with a reprojection error at most this, px (2) */
    int crop;                  /* 1: keep only points inside [crop_min, crop_max] (0) */
    double crop_min[3], crop_max[3];
    const char *highlights;    /* highlights file, NULL for none */
    vsi_colmap_light light;    /* for highlight lines without their own (NONE) */
    int domain;                /* 1: a domain record around the kept points (1) */
    double margin;             /* that box grown by margin x its largest side (0.25) */
    const char *model_name;    /* named in the header comment (NULL: "<model>") */
} vsi_colmap_import_options;

/** The defaults above. */
void vsi_colmap_import_options_default(vsi_colmap_import_options *o);

/** What an import made. */
typedef struct vsi_colmap_import_info {
    size_t points_read, points_kept;
    size_t dropped_track, dropped_error, dropped_crop;
    size_t dropped_duplicate; /* exact repeats of a kept point's position */
    size_t speculars;
    int has_domain;
    double domain_min[3], domain_max[3];
} vsi_colmap_import_info;

/** Turns model m into constraints: `point` records from the points3D that
 *  pass the filters, `specular` records from the highlights file, a
 *  `domain` record. Every record is validated first (by the library's own
 *  checks); only then, if p is not NULL, are they added to p
 *  (vsi_add_point, vsi_add_specular, vsi_set_domain) and, if out_path is not
 *  NULL, written as a constraint file (docs/cli.md) with a header comment
 *  naming the model and the options: to a temporary file beside out_path,
 *  renamed when complete. On an error nothing is added to p and no file is
 *  written; err holds the message ("FILE:LINE: ..." for the highlights
 *  file). info, if not NULL, is filled on success. */
vsi_status vsi_colmap_import(const vsi_colmap *m, const vsi_colmap_import_options *o,
                             vsi_problem *p, const char *out_path,
                             vsi_colmap_import_info *info, char *err, size_t errlen);

/** The same with the highlights file's content in memory (name for
 *  messages; o->highlights is ignored). */
vsi_status vsi_colmap_import_buffer(const vsi_colmap *m, const vsi_colmap_import_options *o,
                                    const char *hl_name, const char *hl_data, size_t hl_len,
                                    vsi_problem *p, const char *out_path,
                                    vsi_colmap_import_info *info, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif
#endif /* VSI_COLMAP_H */
