/*
 * vsi.h — the public C API of vsi, variational surface interpolation from
 * sparse point and normal data (Solem & Heyden).
 *
 * This is the only header a user of the library includes. It is C99, uses
 * opaque handles, returns a vsi_status from every fallible call and keeps a
 * readable message for the last error of the calling thread
 * (vsi_last_error()). No C++ type or exception crosses it.
 *
 * Conventions (docs/method.md, "Conventions"):
 *   - phi < 0 inside, phi > 0 outside, outward normal n = grad phi/|grad phi|;
 *   - world units everywhere; widths documented "in voxels" are multiplied by
 *     the voxel size h once, when the solve starts;
 *   - a ray is an origin O and a direction D (any non-zero length); its point
 *     x_i is the FIRST zero crossing of phi along O + t D, t > 0, and it moves
 *     with the surface.
 *
 * Typical use:
 *   vsi_problem *p = vsi_problem_new();
 *   vsi_add_point(p, xyz);  vsi_add_specular(p, O, D, L); ...
 *   vsi_set_param(p, VSI_PARAM_RESOLUTION, 128);
 *   vsi_result *r = NULL;
 *   if (vsi_solve(p, NULL, NULL, &r) != VSI_OK) puts(vsi_last_error());
 *   vsi_result_write_vdb(r, "out.vdb");
 *   vsi_result_free(r); vsi_problem_free(p);
 */
#ifndef VSI_H
#define VSI_H

#include <stddef.h>
#include <stdint.h>

/* VSI_API marks what libvsi exports: the functions below and nothing else
 * (core/vsi.map keeps every other symbol of libvsi.so local). */
#ifndef VSI_API
#if defined(__GNUC__) || defined(__clang__)
#define VSI_API __attribute__((visibility("default")))
#else
#define VSI_API
#endif
#endif

#ifdef __cplusplus
extern "C" {
#endif

/* ---- Versions ---------------------------------------------------------- */
#define VSI_VERSION_MAJOR 0
#define VSI_VERSION_MINOR 1
#define VSI_VERSION_PATCH 0
#define VSI_VERSION_NUMBER (VSI_VERSION_MAJOR * 10000 + VSI_VERSION_MINOR * 100 + VSI_VERSION_PATCH)
#define VSI_VERSION_STRING "0.1.0"

/** Run-time version of the library, VSI_VERSION_NUMBER's encoding. */
VSI_API int vsi_version_number(void);
/** Run-time version string, e.g. "0.1.0". */
VSI_API const char *vsi_version_string(void);
/** The OpenVDB library version the engine was built with, e.g. "10.0.1",
 *  and the .vdb file-format version it writes ("224"). Static strings. */
VSI_API const char *vsi_openvdb_version(void);
VSI_API const char *vsi_openvdb_file_version(void);

/* ---- Errors ------------------------------------------------------------ */
typedef enum vsi_status {
    VSI_OK = 0,
    VSI_ERR_INVALID_ARGUMENT = 1, /* bad constraint, parameter, handle or path */
    VSI_ERR_OUT_OF_MEMORY = 2,    /* allocation failed, or estimate exceeds memory */
    VSI_ERR_IO = 3,               /* a file could not be read or written */
    VSI_ERR_NUMERICAL = 4,        /* the flow blew up (NaN, runaway energy, surface lost) */
    VSI_ERR_INTERNAL = 5          /* a bug: please report */
} vsi_status;

/** The message of the last failed call on this thread ("" if none). The
 *  pointer stays valid until the next failing vsi call on this thread. */
VSI_API const char *vsi_last_error(void);
/** A static name for a status, e.g. "invalid argument". */
VSI_API const char *vsi_status_string(vsi_status s);

/* ---- Problem: constraints ---------------------------------------------- */
typedef struct vsi_problem_s vsi_problem;

/** A new empty problem with default parameters; NULL only if out of memory. */
VSI_API vsi_problem *vsi_problem_new(void);
/** Frees a problem. Freeing NULL is a no-op. */
VSI_API void vsi_problem_free(vsi_problem *p);

typedef enum vsi_constraint_kind {
    VSI_POINT = 0,             /* the surface passes through a point */
    VSI_NORMAL = 1,            /* ray + the normal where it first meets the surface */
    VSI_SPECULAR = 2,          /* ray + light direction l: N = (l - r)/|l - r| (eq. 1) */
    VSI_CONTOUR = 3,           /* ray + image tangent t: N = (t x r)/|t x r| (eq. 2) */
    VSI_CONSTRAINT_KIND_COUNT_ /* number of kinds (not a kind) */
} vsi_constraint_kind;

/* Every add function validates its input: non-finite numbers, zero-length
 * vectors, |value| > 1e15, a light parallel to the ray (l = r: no highlight; a
 * light straight behind the camera, l = -r, is a flash and gives N = -r), a
 * tangent (anti)parallel to the ray (within 1e-6 rad) and a normal in the
 * plane perpendicular to the ray are refused with
 * VSI_ERR_INVALID_ARGUMENT and a message naming the field. On success the
 * constraint's index (0-based, in order of addition over all kinds) is
 * stored in *index when index is not NULL. */
VSI_API vsi_status vsi_add_point(vsi_problem *p, const double xyz[3], size_t *index);
/** Normal constraint: ray origin O, direction D, normal N (outward). */
VSI_API vsi_status vsi_add_normal(vsi_problem *p, const double origin[3], const double dir[3],
                                  const double normal[3], size_t *index);
/** Specular highlight: light direction l (from the surface towards the light). */
VSI_API vsi_status vsi_add_specular(vsi_problem *p, const double origin[3], const double dir[3],
                                    const double light[3], size_t *index);
/** Apparent contour: image-curve tangent t, oriented so that t x r is outward. */
VSI_API vsi_status vsi_add_contour(vsi_problem *p, const double origin[3], const double dir[3],
                                   const double tangent[3], size_t *index);
/** Optional domain box (world units). Without one, the domain is the
 *  bounding box of the points and ray origins' nearest approach, grown by
 *  VSI_PARAM_DOMAIN_MARGIN. min < max on every axis. */
VSI_API vsi_status vsi_set_domain(vsi_problem *p, const double min[3], const double max[3]);

VSI_API size_t vsi_constraint_count(const vsi_problem *p);

typedef struct vsi_constraint_info {
    vsi_constraint_kind kind;
    double position[3];  /* VSI_POINT: the point; rays: the origin O */
    double direction[3]; /* rays: unit direction r; points: 0 */
    double normal[3];    /* rays: the unit target normal N_i; points: 0 */
} vsi_constraint_info;

/** Describes constraint i (0 <= i < vsi_constraint_count). */
VSI_API vsi_status vsi_get_constraint(const vsi_problem *p, size_t i, vsi_constraint_info *out);

/* ---- Problem: parameters ----------------------------------------------- */
/* Parameters are set one at a time by key (zstd style), so that new ones do
 * not change the ABI. Each has bounds and a default (vsi_param_bounds);
 * enumerated parameters take the enum values below, passed as doubles. */
typedef enum vsi_param {
    VSI_PARAM_ALPHA = 0,         /* smoothing weight alpha of (12), > 0. default 0.1 */
    VSI_PARAM_RESOLUTION,        /* voxels across the domain's longest side. default 96 */
    VSI_PARAM_VOXEL_SIZE,        /* h in world units; 0 = from RESOLUTION. default 0 */
    VSI_PARAM_BAND_HALF_WIDTH,   /* narrow band half-width, voxels (>= 3). default 4 */
    VSI_PARAM_BALL_RADIUS,       /* radius eps of the normal balls B_eps(x_i), voxels. default 3 */
    VSI_PARAM_POINT_WIDTH,       /* std. dev. of the point Gaussians delta_eps, voxels. default 1 */
    VSI_PARAM_WEIGHT_NORMAL,     /* weight of E_N in (13). default 1 */
    VSI_PARAM_WEIGHT_POINT,      /* weight of E_P in (13). default 1 */
    VSI_PARAM_MAX_ITERATIONS,    /* iteration cap of the main flow (14), per level. default 4000 */
    VSI_PARAM_TOLERANCE,         /* equilibrium: mean interface speed, voxels per
                                      iteration, below which (in three records in a row)
                                      the flow has settled. default 2e-4 */
    VSI_PARAM_INIT,              /* vsi_init. default VSI_INIT_AUTO */
    VSI_PARAM_CONVECT,           /* constant c of the passive convection (16), world
                                      units per unit distance; 0 = off. default 0 */
    VSI_PARAM_SMOOTHING,         /* vsi_smoothing. default VSI_SMOOTH_AUTO */
    VSI_PARAM_POINT_TERM,        /* vsi_point_term. default VSI_POINT_SAMPLE */
    VSI_PARAM_THREADS,           /* worker threads; 0 = all cores. default 0 */
    VSI_PARAM_RECORD_EVERY,      /* energies recorded every N iterations. default 10 */
    VSI_PARAM_INIT_ITERATIONS,   /* cap of Zhao's flow (15) for the initial surface. default 3000 */
    VSI_PARAM_DOMAIN_MARGIN,     /* margin around the constraints' bounds, as a fraction
                                      of their largest extent. default 0.25 */
    VSI_PARAM_CFL,               /* fraction of the explicit stability limit (0.01..100;
                                      above 1 is unstable, for fault tests). default 0.8 */
    VSI_PARAM_MEMORY_LIMIT_MB,   /* refuse problems estimated above this; 0 = physical
                                      memory. default 0 */
    VSI_PARAM_COARSE_RESOLUTION, /* coarse-to-fine: the problem is first solved at half
                                      the resolution (recursively) while that is at least
                                      this many voxels across, and each finer level starts
                                      from the coarser result; 0 = off. default 48 */
    VSI_PARAM_MAX_STAGES,        /* largest number of stages of a flow iteration: with
                                      S > 1 stages an iteration is one Runge-Kutta-Legendre
                                      super-step as long as (S^2+S)/2 explicit steps; the
                                      solver adapts S (docs/method.md); 1 = explicit. default 1 */
    VSI_PARAM_CURVATURE_VARIATION, /* the bending model's curvature variation beta, >= 0:
                                        its energy is alpha (int (k1^2 + k2^2) + beta L^2
                                        int |grad H|^2), L the domain's longest side
                                        (docs/method.md); 0 = the thin plate. default 0.005 */
    VSI_PARAM_NORMAL_SCALE,        /* the bending model's robust scale of the normals, degrees:
                                      a normal off the surface at its ray's hit by theta
                                      pulls with weight 1/(1 + (theta/s)^2), s the larger
                                      of this and 3 times the median angle (docs/method.md);
                                      0 = all at full weight, the paper's. default 10 */
    VSI_PARAM_COUNT_               /* number of parameters (not a parameter) */
} vsi_param;

typedef enum vsi_init {
    VSI_INIT_AUTO = 0,   /* ZHAO with 3+ points not near a plane, else PLANE (docs) */
    VSI_INIT_ZHAO = 1,   /* Zhao's distance-potential flow (15) from an enclosing hull */
    VSI_INIT_SPHERE = 2, /* the sphere around the constraints' bounds */
    VSI_INIT_BOX = 3,    /* the constraints' bounding box, grown by 2 voxels */
    VSI_INIT_PLANE = 4,  /* least-squares plane through the points, oriented by the normals */
    VSI_INIT_USER = 5,   /* the caller's: vsi_set_init_function / vsi_set_init_vdb */
    VSI_INIT_COUNT_      /* number of initial surfaces (not one) */
} vsi_init;

typedef enum vsi_smoothing {
    VSI_SMOOTH_AUTO = 0,    /* BENDING (the accuracy study's pick: docs/accuracy.md) */
    VSI_SMOOTH_AREA = 1,    /* area, mean-curvature motion: alpha*kappa (the paper) */
    VSI_SMOOTH_VOLUME = 2,  /* area at fixed enclosed volume: alpha*(kappa - mean kappa) */
    VSI_SMOOTH_BENDING = 3, /* bending: alpha * sum |Hessian phi|^2 on the band (thin plate),
                               linearly implicit steps (docs/method.md, "Bending model") */
    VSI_SMOOTH_COUNT_       /* number of smoothing models (not one) */
} vsi_smoothing;

typedef enum vsi_point_term {
    VSI_POINT_KERNEL = 0, /* E_P = 1/2 sum_y (phi * delta_eps)(y)^2: phi read through the kernel */
    VSI_POINT_PAPER = 1,  /* (10)/(11) as written: phi <- phi exp(-dt delta_eps) */
    VSI_POINT_ZHAO = 2,   /* the distance potential (8), flow (15), for comparison (Fig. 3) */
    VSI_POINT_SAMPLE = 3, /* E_P = 1/2 sum_y phi(y)^2 (9), phi(y) trilinear, descended along
                              the Gaussian delta_eps (the default: docs/method.md) */
    VSI_POINT_TERM_COUNT_ /* number of point terms (not one) */
} vsi_point_term;

/** Sets a parameter; out-of-bounds or non-finite values are refused with a
 *  message naming the parameter and its bounds. */
VSI_API vsi_status vsi_set_param(vsi_problem *p, vsi_param key, double value);
/** Current value of a parameter (NaN for an unknown key). */
VSI_API double vsi_get_param(const vsi_problem *p, vsi_param key);
/** Bounds and default of a parameter. */
VSI_API vsi_status vsi_param_bounds(vsi_param key, double *lo, double *hi, double *def);
/** Static lower-case name of a parameter ("alpha", "resolution", ...), NULL if unknown. */
VSI_API const char *vsi_param_name(vsi_param key);
/** Static lower-case names of enum values, NULL if out of range: the words
 *  the program's options take and the report and the .vdb metadata write
 *  ("zhao", "volume", "sample", "specular"); vsi_clip_name is with vsi_clip. */
VSI_API const char *vsi_init_name(vsi_init v);
VSI_API const char *vsi_smoothing_name(vsi_smoothing v);
VSI_API const char *vsi_point_term_name(vsi_point_term v);
VSI_API const char *vsi_constraint_kind_name(vsi_constraint_kind v);
/** All parameters back to their defaults. */
VSI_API void vsi_reset_params(vsi_problem *p);

/** A caller-supplied initial surface, phi(x, y, z) in world units (negative
 *  inside), sampled once on the band when the solve starts; sets
 *  VSI_PARAM_INIT to VSI_INIT_USER. fn == NULL clears it. */
typedef double (*vsi_sdf_fn)(double x, double y, double z, void *user);
VSI_API vsi_status vsi_set_init_function(vsi_problem *p, vsi_sdf_fn fn, void *user);
/** A caller-supplied initial surface from a .vdb level set (the grid named
 *  "surface", else the first float level set). It is resampled onto the
 *  solve's grid if its voxel size differs. Read now: errors are reported
 *  here. Sets VSI_PARAM_INIT to VSI_INIT_USER. (Implemented in io/.) */
VSI_API vsi_status vsi_set_init_vdb(vsi_problem *p, const char *path);
/** The voxel size of the .vdb given to vsi_set_init_vdb (0 if none). */
VSI_API double vsi_init_vdb_voxel_size(const vsi_problem *p);

/* ---- Solving ----------------------------------------------------------- */
typedef struct vsi_result_s vsi_result; /* the outcome of a solve (below) */

typedef enum vsi_stage {
    VSI_STAGE_INIT = 0, /* building the initial surface (Zhao's flow, convection) */
    VSI_STAGE_FLOW = 1  /* the main flow (14) */
} vsi_stage;

typedef struct vsi_progress {
    vsi_stage stage;
    int iteration;                           /* of this stage, from 0 */
    int max_iterations;                      /* cap of this stage */
    double time;                             /* flow time reached */
    double e_total, e_normal, e_point, area; /* last recorded energies (13) */
    double max_speed;                        /* largest interface speed, voxels per iteration */
    double mean_speed;                       /* mean interface speed, voxels per iteration */
    int rays_hit, rays_total;
    double elapsed_seconds;
} vsi_progress;

/** Called after every iteration; return non-zero to stop at this iteration
 *  boundary. The solve then returns VSI_OK and a usable result whose stop
 *  reason is VSI_STOP_CANCELLED. */
typedef int (*vsi_progress_fn)(const vsi_progress *info, void *user);

/** Runs the whole method: (1) initial surface, (2) optional convection (16),
 *  (3) the flow (14) to equilibrium or the cap. The problem is not changed.
 *  On success *out receives a result the caller frees. On a numerical fault
 *  the last good state is still returned in *out (when out is not NULL and a
 *  state exists) together with VSI_ERR_NUMERICAL. */
VSI_API vsi_status vsi_solve(const vsi_problem *p, vsi_progress_fn progress, void *user,
                             vsi_result **out);

/* ---- Result ------------------------------------------------------------ */
/* vsi_result is declared above vsi_solve. */
VSI_API void vsi_result_free(vsi_result *r);

typedef enum vsi_stop_reason {
    VSI_STOP_CONVERGED = 0, /* mean interface speed below the tolerance */
    VSI_STOP_MAX_ITERATIONS = 1,
    VSI_STOP_CANCELLED = 2, /* the progress callback asked to stop */
    VSI_STOP_FAULT = 3,     /* numerical fault: this is the last good state */
    VSI_STOP_SETTLED = 4    /* the mean interface speed stopped falling (over 200
                                iterations, by less than 3%): at the floor the normal
                                term keeps, above the tolerance; the bending model:
                                its energy stopped falling over 20 long outer steps,
                                the zero set moving < 10 x its tolerance a step */
} vsi_stop_reason;
VSI_API const char *vsi_stop_reason_string(vsi_stop_reason r);

/** What a numerical fault was (vsi_summary.fault_code; the message is in
 *  vsi_summary.fault). */
typedef enum vsi_fault {
    VSI_FAULT_NONE = 0,       /* no fault */
    VSI_FAULT_NOT_FINITE = 1, /* NaN or infinity in phi */
    VSI_FAULT_UNSTABLE = 2,   /* the front moved over two voxels in one step */
    VSI_FAULT_ENERGY = 3,     /* the energy or the area blew up */
    VSI_FAULT_VANISHED = 4,   /* the surface shrank away: the model, not the step */
    VSI_FAULT_COUNT_          /* number of values (not a value) */
} vsi_fault;
/** Static lower-case name of a fault ("none", "not_finite", "unstable",
 *  "energy", "vanished"), NULL if out of range. */
VSI_API const char *vsi_fault_name(vsi_fault v);

typedef struct vsi_summary {
    vsi_stop_reason stop_reason;
    int converged;         /* stop_reason is VSI_STOP_CONVERGED or VSI_STOP_SETTLED */
    int iterations;        /* of the main flow */
    int init_iterations;   /* of Zhao's flow, 0 for other initial surfaces */
    int coarse_levels;     /* coarser levels solved first (VSI_PARAM_COARSE_RESOLUTION) */
    int coarse_iterations; /* flow iterations of those levels, together */
    vsi_init init_used;    /* AUTO resolved */
    vsi_smoothing smoothing_used;
    double voxel_size;
    double domain_min[3], domain_max[3];
    uint64_t active_voxels;
    uint64_t grid_bytes;                             /* memory of the phi tree */
    double e_total, e_normal, e_point, area, volume; /* final energies of (13); volume NaN
                                                        for an open surface */
    double max_point_residual_voxels;     /* max over points of |phi(y)|/h; NaN without points */
    double mean_angle_deg, max_angle_deg; /* over normal constraints whose ray hits; NaN
                                             if none hits */
    int rays_hit, rays_total;
    double seconds_init, seconds_flow;
    char fault[256];      /* for VSI_STOP_FAULT: what went wrong */
    vsi_fault fault_code; /* for VSI_STOP_FAULT: which kind of fault; else VSI_FAULT_NONE */
} vsi_summary;
VSI_API vsi_status vsi_result_summary(const vsi_result *r, vsi_summary *out);

typedef struct vsi_energy_record {
    int iteration;
    double time;
    double e_total, e_normal, e_point, area, volume;
    double max_speed;  /* voxels per iteration: the largest interface speed */
    double mean_speed; /* voxels per iteration: the mean over the interface */
    int rays_hit;
} vsi_energy_record;
VSI_API size_t vsi_result_energy_count(const vsi_result *r);
VSI_API vsi_status vsi_result_energy(const vsi_result *r, size_t i, vsi_energy_record *out);

typedef struct vsi_residual {
    vsi_constraint_kind kind;
    /* points: phi at the point, in voxels (signed) */
    double phi_voxels;
    /* rays: did the ray meet the surface, where, and the angle between the
     * surface normal there and N_i */
    int hit;
    double hit_position[3];
    double depth; /* distance from the origin to the hit */
    double angle_deg;
    double surface_normal[3];
} vsi_residual;
/** One residual per constraint, in the order the constraints were added. */
VSI_API size_t vsi_result_residual_count(const vsi_result *r);
VSI_API vsi_status vsi_result_residual(const vsi_result *r, size_t i, vsi_residual *out);

/** phi at a world point (trilinear); outside the band it is +-band width. */
VSI_API vsi_status vsi_result_sample(const vsi_result *r, const double xyz[3], double *phi);
/** Copies phi into a dense array over the index box [imin, imax] (inclusive,
 *  voxel coordinates: world = index * voxel_size), x fastest. out holds
 *  (imax-imin+1) products of floats. */
VSI_API vsi_status vsi_result_copy_dense(const vsi_result *r, const int imin[3], const int imax[3],
                                         float *out);
/** The index box of the active voxels. */
VSI_API vsi_status vsi_result_index_bounds(const vsi_result *r, int imin[3], int imax[3]);

/* ---- Output (io/) ------------------------------------------------------ */
/* Every writer writes to a temporary file beside the target and renames it
 * when complete: a failed call leaves no file behind. */

/** Flags of vsi_result_write_vdb_ex and vsi_result_write_report_ex. */
enum {
    /** Also record what varies from run to run rather than with the problem:
     *  the wall-clock timings (seconds_init, seconds_flow) and the thread-count
     *  parameter. Without it the same problem and parameters give
     *  byte-identical files whatever the thread count and however often it is
     *  run (the .vdb header's UUID is derived from the file's content). */
    VSI_WRITE_TIMINGS = 1u,
    /** vsi_result_write_vdb_ex: also a FloatGrid "density", class fog volume,
     *  made from the level set (OpenVDB's sdfToFogVolume: 0 outside and on the
     *  zero set, rising linearly to 1 at the band's inner edge, 1 deeper in),
     *  so that renderers that look for "density" (Blender's Cycles and EEVEE,
     *  Houdini) show the volume as smoke as dropped in. "surface" is unchanged. */
    VSI_WRITE_FOG = 2u
};

/** The level set as a .vdb: one FloatGrid "surface", class level set, the
 *  voxel-size transform, and metadata (vsi version, parameters, iterations,
 *  stop reason, final energies). The same as vsi_result_write_vdb_ex with
 *  VSI_WRITE_TIMINGS. */
VSI_API vsi_status vsi_result_write_vdb(const vsi_result *r, const char *path);
/** vsi_result_write_vdb with flags (VSI_WRITE_*; 0: reproducible bytes). */
VSI_API vsi_status vsi_result_write_vdb_ex(const vsi_result *r, const char *path, unsigned flags);

typedef enum vsi_clip {
    VSI_CLIP_NONE = 0,
    VSI_CLIP_HULL = 1,
    VSI_CLIP_COUNT_ /* number of clip modes (not one) */
} vsi_clip;
/** Static name of a clip mode ("none", "hull"), NULL if out of range. */
VSI_API const char *vsi_clip_name(vsi_clip v);
/** A triangle mesh of the zero set (OpenVDB volumeToMesh): binary PLY
 *  (".ply") or OBJ (".obj", chosen by extension), with vertex normals;
 *  VSI_CLIP_HULL keeps the part inside the convex hull of the constraint
 *  positions (points and ray hits), grown by one voxel. */
VSI_API vsi_status vsi_result_write_mesh(const vsi_result *r, const char *path, vsi_clip clip);

/** The JSON report (schema in docs/report.md): inputs, parameters, grid
 *  statistics, energies over time, residuals, timings, stop reason.
 *  extra_json, if not NULL, is a JSON object text merged in as "run".
 *  The same as vsi_result_write_report_ex with VSI_WRITE_TIMINGS. */
VSI_API vsi_status vsi_result_write_report(const vsi_result *r, const char *path,
                                           const char *extra_json);
/** vsi_result_write_report with flags (VSI_WRITE_*; 0: reproducible bytes). */
VSI_API vsi_status vsi_result_write_report_ex(const vsi_result *r, const char *path,
                                              const char *extra_json, unsigned flags);

typedef struct vsi_render_options {
    int width, height;    /* pixels; default 640 x 480 */
    int draw_constraints; /* markers for points, rays and normals; default 1 */
    /* camera: 0 = frame the constraints automatically */
    int has_camera;
    double eye[3], target[3], up[3];
    double fov_deg; /* vertical field of view; default 35 */
} vsi_render_options;
VSI_API void vsi_render_options_default(vsi_render_options *o);

/** A shaded picture of the surface, EXR (".exr", half RGBA) or PNG (".png").
 *  Constraint markers come from the result's problem. */
VSI_API vsi_status vsi_result_render(const vsi_result *r, const char *path,
                                     const vsi_render_options *opts);

/** Re-reads a .vdb written by vsi (or any float level set) as a result with
 *  the grid, the metadata summary, and no energies; constraints, if
 *  problem is not NULL, are taken from it and their residuals computed. */
VSI_API vsi_status vsi_result_read_vdb(const char *path, const vsi_problem *problem,
                                       vsi_result **out);

/** A human-readable description of a .vdb file (grids, class, voxel size,
 *  active voxels, bounds, metadata), malloc'ed; free with vsi_free(). */
VSI_API vsi_status vsi_vdb_describe(const char *path, char **text);
/** Frees memory handed out by vsi (vsi_vdb_describe). NULL is a no-op. */
VSI_API void vsi_free(void *ptr);

/* ---- Constraint files (io/parse.c) ----------------------------------- */
/*
 * A constraint file is text, one record a line:
 *
 *   point    X Y Z
 *   normal   OX OY OZ  DX DY DZ  NX NY NZ
 *   specular OX OY OZ  DX DY DZ  LX LY LZ
 *   contour  OX OY OZ  DX DY DZ  TX TY TZ
 *   domain   MINX MINY MINZ  MAXX MAXY MAXZ      (optional, at most once)
 *
 * '#' starts a comment that runs to the end of the line; blank lines are
 * fine; fields are separated by spaces or tabs; lines end in LF or CRLF; a
 * UTF-8 byte-order mark at the start is skipped. Numbers are finite decimal
 * floats (strtod syntax without hex, inf or nan) with |x| <= 1e15; numbers
 * too small for a double round to the nearest one (a denormal or 0), so
 * 1e-310 is a number — the library then judges the vector it is part of.
 * Lines are at most VSI_PARSE_MAX_LINE bytes, not counting the line end.
 *
 * The reader refuses, with "NAME:LINE: what is wrong" (docs/cli.md lists the
 * messages): an unknown keyword, a wrong number of fields, a field that is
 * not a finite decimal number or out of range, a line that is too long,
 * bytes that are not text (NUL, control characters, invalid UTF-8), a record
 * the library refuses (its vsi_last_error() message, e.g. a zero-length
 * direction or a light parallel to the ray), an exact duplicate of an
 * earlier record (both line numbers), a second domain record, a point
 * outside the domain; and, for the whole file, "NAME: no constraints" and —
 * unless VSI_PARSE_ALLOW_NO_POINTS is given — a file without any point.
 * Nothing is skipped: parsing stops at the first error.
 *
 * Constraints are added to the caller's problem with vsi_add_* and
 * vsi_set_domain. On an error the problem may hold the records before the
 * bad line: discard it.
 */

/** Longest line accepted, in bytes, without the line end. */
#define VSI_PARSE_MAX_LINE 4096

/** Flags of vsi_parse_file_ex / vsi_parse_buffer_ex. */
enum {
    /* Accept a file with ray constraints but no point: the caller gives the
     * depth another way (an initial surface, `vsi reconstruct --init F.vdb`). */
    VSI_PARSE_ALLOW_NO_POINTS = 1u
};

/** What a successful parse found; filled by the _ex variants. */
typedef struct vsi_parse_info {
    size_t first_index; /* index of the first constraint added by this parse */
    size_t count;       /* constraints added */
    size_t *lines;      /* lines[k]: line of constraint first_index + k (malloc'ed) */
    size_t points, normals, speculars, contours;
    size_t domain_line; /* line of the domain record, 0 if none */
    size_t line_count;  /* lines read */
} vsi_parse_info;

/** Frees info->lines and zeroes *info. NULL is a no-op. */
VSI_API void vsi_parse_info_free(vsi_parse_info *info);

/** Reads the constraint file at path ("-" is standard input, named
 *  "<stdin>" in messages) into p. Returns VSI_OK; VSI_ERR_INVALID_ARGUMENT
 *  for bad content; VSI_ERR_IO if the file cannot be opened or read;
 *  VSI_ERR_OUT_OF_MEMORY. On failure err (if not NULL) holds the message,
 *  truncated to errlen - 1 bytes. Equivalent to vsi_parse_file_ex with
 *  flags 0 and no info. */
VSI_API vsi_status vsi_parse_file(const char *path, vsi_problem *p, char *err, size_t errlen);

/** The same from memory: data[0..len) need not be NUL-terminated and may
 *  hold any bytes; name is used in messages. */
VSI_API vsi_status vsi_parse_buffer(const char *name, const char *data, size_t len, vsi_problem *p,
                                    char *err, size_t errlen);

/** As above with flags (VSI_PARSE_*) and, if info is not NULL, a description
 *  of what was read (free it with vsi_parse_info_free; on failure *info is
 *  zeroed and holds nothing to free). */
VSI_API vsi_status vsi_parse_file_ex(const char *path, unsigned flags, vsi_problem *p,
                                     vsi_parse_info *info, char *err, size_t errlen);
VSI_API vsi_status vsi_parse_buffer_ex(const char *name, const char *data, size_t len,
                                       unsigned flags, vsi_problem *p, vsi_parse_info *info,
                                       char *err, size_t errlen);

/** The problem's check that the point constraints fix the depth: fails with
 *  "NAME: no point constraint (...)" when p holds no VSI_POINT. The parser
 *  runs it unless VSI_PARSE_ALLOW_NO_POINTS is given. */
VSI_API vsi_status vsi_parse_require_points(const char *name, const vsi_problem *p, char *err,
                                            size_t errlen);

/** How a token reads as a number. */
typedef enum vsi_number_status {
    VSI_NUMBER_OK = 0,
    VSI_NUMBER_SYNTAX,      /* not a number at all ("abc", "1.2.3", "") */
    VSI_NUMBER_NOT_DECIMAL, /* hexadecimal ("0x1p3") */
    VSI_NUMBER_NOT_FINITE,  /* nan, inf, infinity */
    VSI_NUMBER_RANGE        /* overflows a double, or |x| > 1e15 */
} vsi_number_status;

/** Parses a whole NUL-terminated token as a finite decimal number with the
 *  rules above (also used for the program's option values). Independent of
 *  the C locale's decimal point. */
VSI_API vsi_number_status vsi_parse_number(const char *token, double *out);

/** Largest magnitude a number may have (1e15, as the library). */
#define VSI_PARSE_MAX_ABS 1e15

/* ---- Photographs (COLMAP) (io/colmap.c) ------------------------------ */
/*
 * Reading a COLMAP sparse model and turning it into constraints
 * (docs/photographs.md; `vsi import colmap`).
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
 *
 * vsi_colmap_import_options and vsi_colmap_import_info may grow new fields
 * before 1.0 (no ABI promise at 0.x): initialise the options with
 * vsi_colmap_import_options_default, then set the fields wanted; zero the
 * info or let vsi_colmap_import fill it.
 */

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
    size_t camera; /* index into vsi_colmap.cameras */
    double q[4];   /* qw, qx, qy, qz as read, normalised */
    double t[3];
    double R[9];      /* world to camera, row-major, from q */
    double centre[3]; /* C = -R^T t */
    char *name;       /* as in the model (no spaces) */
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
VSI_API vsi_status vsi_colmap_read_dir(const char *dir, vsi_colmap **out, char *err, size_t errlen);

/** The same from memory: data[k], len[k] for cameras, images and points3D
 *  (k = 0, 1, 2), binary or text layout; names[k] are used in messages. */
VSI_API vsi_status vsi_colmap_read_memory(int binary, const char *const names[3],
                                          const void *const data[3], const size_t len[3],
                                          vsi_colmap **out, char *err, size_t errlen);

/** Frees a model; NULL is a no-op. */
VSI_API void vsi_colmap_free(vsi_colmap *m);

/** COLMAP's name of a camera model id ("OPENCV", "FULL_OPENCV", ...; also
 *  for the ids vsi refuses), NULL if COLMAP has no such id. */
VSI_API const char *vsi_colmap_model_name(int model_id);

/** The camera with this id / the image with this name, NULL if none. */
VSI_API const vsi_colmap_camera *vsi_colmap_find_camera(const vsi_colmap *m, uint32_t id);
VSI_API const vsi_colmap_image *vsi_colmap_find_image(const vsi_colmap *m, const char *name);

/** Projects the world point X into image img (camera cam): pixel (u, v),
 *  distortion applied. VSI_ERR_INVALID_ARGUMENT if X is not in front of
 *  the camera (z <= 0). */
VSI_API vsi_status vsi_colmap_project(const vsi_colmap_camera *cam, const vsi_colmap_image *img,
                                      const double X[3], double uv[2]);

/** The world ray of pixel (u, v): origin = the camera centre, dir = the
 *  unit vector R^T (xn, yn, 1), where (xn, yn) is the undistorted
 *  normalised image point (Newton's method to 1e-12, at most 100 steps).
 *  VSI_ERR_NUMERICAL with a message in err when the undistortion does not
 *  converge or the pixel lies beyond the fold of the distortion. */
VSI_API vsi_status vsi_colmap_backproject(const vsi_colmap_camera *cam, const vsi_colmap_image *img,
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
VSI_API int vsi_colmap_parse_light(const char *text, vsi_colmap_light *out, char *err,
                                   size_t errlen);

typedef struct vsi_colmap_import_options {
    uint64_t min_track_length; /* keep points seen by at least this many images (3) */
    double max_error;          /* and with a reprojection error at most this, px (2) */
    int crop;                  /* 1: keep only points inside [crop_min, crop_max] (0) */
    double crop_min[3], crop_max[3];
    const char *highlights; /* highlights file, NULL for none */
    vsi_colmap_light light; /* for highlight lines without their own (NONE) */
    int domain;             /* 1: a domain record around the kept points (1) */
    double margin;          /* that box grown by margin x its largest side (0.25) */
    const char *model_name; /* named in the header comment (NULL: "<model>") */
    /* Silhouette masks (docs/photographs.md, "Masks and contours"): the mask of
     * image NAME is masks/NAME.png (COLMAP's convention) or masks/NAME with its
     * extension replaced by .png; images without one are skipped. */
    const char *masks;   /* directory of masks, NULL for none */
    double contour_step; /* a contour record every this many pixels of boundary (10) */
    double mask_blur;    /* Gaussian blur of the mask before the 0.5 contour, px (1) */
} vsi_colmap_import_options;

/** The defaults above. */
VSI_API void vsi_colmap_import_options_default(vsi_colmap_import_options *o);

/** What an import made. */
typedef struct vsi_colmap_import_info {
    size_t points_read, points_kept;
    size_t dropped_track, dropped_error, dropped_crop;
    size_t dropped_duplicate; /* exact repeats of a kept point's position */
    size_t speculars;
    size_t masks, contours; /* masks read, contour records made from them */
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
VSI_API vsi_status vsi_colmap_import(const vsi_colmap *m, const vsi_colmap_import_options *o,
                                     vsi_problem *p, const char *out_path,
                                     vsi_colmap_import_info *info, char *err, size_t errlen);

/** The same with the highlights file's content in memory (name for
 *  messages; o->highlights is ignored). */
VSI_API vsi_status vsi_colmap_import_buffer(const vsi_colmap *m, const vsi_colmap_import_options *o,
                                            const char *hl_name, const char *hl_data, size_t hl_len,
                                            vsi_problem *p, const char *out_path,
                                            vsi_colmap_import_info *info, char *err, size_t errlen);

/* ---- Highlights in photographs (io/highlights.c) ------------------------ */
/*
 * `vsi highlights` (docs/photographs.md, "Finding the highlights"): small,
 * near-saturated blobs in a PNG (8 or 16 bits), JPEG or EXR image. A blob is
 * an 8-connected component of the pixels at or above the level (threshold x
 * the image's maximum, or an absolute level), kept if its area is within
 * [min_area, max_area], it does not touch the image's border, and
 * (peak - ring)/peak >= min_contrast, where ring is the mean of the pixels 3
 * to 4 pixels beyond its bounding box. Its position is the centroid of its
 * pixels weighted by (value - level), in COLMAP pixels (the top-left pixel's
 * centre is (0.5, 0.5)). Values: PNG and JPEG scaled to [0, 1] as stored (no
 * gamma decoding), EXR linear; colour as luminance 0.2126 R + 0.7152 G +
 * 0.0722 B. The options struct may grow before 1.0: initialise it with
 * vsi_highlight_options_default.
 */
typedef struct vsi_highlight_options {
    double threshold;    /* level = threshold x the image's maximum, in (0, 1] (0.9) */
    double level;        /* > 0: this absolute level instead (0) */
    size_t min_area;     /* pixels, >= 1 (1) */
    size_t max_area;     /* pixels; 0: 0.1% of the image, at least 16 (0) */
    double min_contrast; /* in [0, 1] (0.2) */
} vsi_highlight_options;

typedef struct vsi_highlight {
    double u, v; /* COLMAP pixels */
    double peak; /* the blob's brightest value */
    size_t area; /* pixels */
} vsi_highlight;

/** What the detector saw in one image. */
typedef struct vsi_highlight_info {
    int width, height;
    char format[8];    /* "PNG", "JPEG", "EXR" */
    double max, level; /* the image's maximum, the level used */
    size_t max_area;   /* the largest area accepted */
    size_t blobs;      /* components at or above the level */
    size_t rejected_small, rejected_large, rejected_border, rejected_contrast;
} vsi_highlight_info;

VSI_API void vsi_highlight_options_default(vsi_highlight_options *o);

/** The highlights of one image: *out (free with vsi_highlights_free) holds
 *  *n of them, in the order of their first pixel (rows top to bottom).
 *  VSI_ERR_INVALID_ARGUMENT with "FILE: what is wrong" in err for a file
 *  that is not a readable PNG, JPEG or EXR image (truncated, corrupt,
 *  unsupported); info (if not NULL) is filled. */
VSI_API vsi_status vsi_highlights_find(const char *image_path, const vsi_highlight_options *o,
                                       vsi_highlight **out, size_t *n, vsi_highlight_info *info,
                                       char *err, size_t errlen);

/** The same for an image in memory (name for messages). */
VSI_API vsi_status vsi_highlights_find_memory(const char *name, const void *data, size_t len,
                                              const vsi_highlight_options *o, vsi_highlight **out,
                                              size_t *n, vsi_highlight_info *info, char *err,
                                              size_t errlen);

VSI_API void vsi_highlights_free(vsi_highlight *h);

/** Writes png_path (8-bit RGB PNG): the image in grey (EXR scaled to its
 *  maximum) with a red circle and cross at each of the n highlights. The
 *  file is written directly (stage it for an all-or-nothing output). */
VSI_API vsi_status vsi_highlights_preview(const char *image_path, const vsi_highlight *h, size_t n,
                                          const char *png_path, char *err, size_t errlen);

#ifdef __cplusplus
}
#endif
#endif /* VSI_H */
