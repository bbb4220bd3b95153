/*
 * options.c — the option table (every option once: parsing, validation and
 * --help come from it), the command table, help printing, argument parsing
 * and the checks of values, paths and engine parameters.
 */
#include "cli.h"

/* The choices of the enum options: the library's names (choice_fn, cli.h). */
static const char *init_choice(int v) { return vsi_init_name((vsi_init)v); }
static const char *smoothing_choice(int v) { return vsi_smoothing_name((vsi_smoothing)v); }
static const char *point_term_choice(int v) { return vsi_point_term_name((vsi_point_term)v); }
const char *clip_choice(int v) { return vsi_clip_name((vsi_clip)v); }

#define R CMD_RECONSTRUCT
#define N CMD_RENDER
#define D CMD_DEMO
#define I CMD_IMPORT
#define H CMD_HIGHLIGHTS
static const char S_OUT[] = "Outputs", S_GRID[] = "Grid", S_INIT[] = "Initial surface",
                  S_FLOW[] = "Flow (14)", S_PIC[] = "Mesh and picture", S_RUN[] = "Run",
                  S_MODEL[] = "Model", S_HL[] = "Highlights", S_MASK[] = "Masks",
                  S_DOM[] = "Domain", S_DET[] = "Detection";

const opt_spec OPTIONS[] = {
    {O_OUTPUT_VDB, "--output", "-o", "OUT.vdb", R, S_OUT, K_OUTPUT, -1, NULL, ".vdb", NULL, NULL,
     "the level set: an OpenVDB file with one level-set grid named \"surface\" (required)"},
    {O_OUTPUT_IMAGE, "--output", "-o", "OUT.exr|OUT.png", N, S_OUT, K_OUTPUT, -1, NULL, ".exr .png",
     NULL, NULL, "the picture, EXR (half RGBA) or PNG by extension (required)"},
    {O_OUTPUT_DIR, "--output", "-o", "DIR", D, S_OUT, K_OUTPUT_DIR, -1, NULL, NULL, NULL, "out",
     "directory for demo.vdb, demo.ply, demo.json and demo.png; created if missing"},
    {O_OUTPUT_TXT, "--output", "-o", "OUT.txt", I, S_OUT, K_OUTPUT, -1, NULL, ".txt", NULL, NULL,
     "the constraint file to write (required)"},
    {O_HL_OUTPUT, "--output", "-o", "OUT.txt", H, S_OUT, K_OUTPUT, -1, NULL, ".txt", NULL, NULL,
     "the highlights file to write, 'IMAGE_NAME U V' a line, as 'vsi import colmap' reads "
     "it (required)"},
    {O_HL_PREVIEW, "--preview", NULL, "DIR", H, S_OUT, K_TEXT, -1, NULL, NULL, NULL, NULL,
     "also DIR/IMAGE_NAME.png for each image: the image in grey with the highlights circled in "
     "red (DIR is created if missing)"},
    {O_HL_ROOT, "--root", NULL, "DIR", H, S_OUT, K_TEXT, -1, NULL, NULL, NULL, NULL,
     "name each image by its path relative to DIR, as COLMAP names the images under its "
     "image path (default: the file's base name)"},
    {O_HL_THRESHOLD, "--threshold", NULL, "F", H, S_DET, K_REAL, -1, NULL, NULL, NULL, NULL,
     "bright pixels: at least F times the image's maximum, F in (0, 1]"},
    {O_HL_LEVEL, "--level", NULL, "V", H, S_DET, K_REAL, -1, NULL, NULL, NULL, NULL,
     "bright pixels: at least V instead (0..1 for PNG and JPEG, linear values for EXR)"},
    {O_HL_MIN_AREA, "--min-area", NULL, "PX", H, S_DET, K_INT, -1, NULL, NULL, NULL, NULL,
     "smallest highlight, pixels"},
    {O_HL_MAX_AREA, "--max-area", NULL, "PX", H, S_DET, K_INT, -1, NULL, NULL, NULL,
     "0.1% of the image, at least 16",
     "largest highlight, pixels: a larger bright region (a lamp, a window, a white patch) is "
     "not a highlight"},
    {O_HL_MIN_CONTRAST, "--min-contrast", NULL, "C", H, S_DET, K_REAL, -1, NULL, NULL, NULL, NULL,
     "keep a blob whose peak exceeds the mean of the ring around it by C times the peak, C in "
     "[0, 1]"},
    {O_MESH, "--mesh", NULL, "OUT.ply|OUT.obj", R, S_OUT, K_OUTPUT, -1, NULL, ".ply .obj", NULL,
     NULL, "also a triangle mesh of the surface, binary PLY or OBJ by extension"},
    {O_REPORT, "--report", NULL, "OUT.json", R, S_OUT, K_OUTPUT, -1, NULL, ".json", NULL, NULL,
     "also the JSON report: parameters, energies over time, every constraint's residual"},
    {O_RENDER, "--render", NULL, "OUT.exr|OUT.png", R, S_OUT, K_OUTPUT, -1, NULL, ".exr .png", NULL,
     NULL, "also a shaded picture of the surface with the constraints marked"},
    {O_FOG, "--fog", NULL, NULL, R | D, S_OUT, K_FLAG, -1, NULL, NULL, NULL, NULL,
     "also a fog grid 'density' in the .vdb beside the level set 'surface' (0 outside, rising "
     "to 1 across the inner band): it renders as smoke in Blender and Houdini as dropped in"},
    {O_CONSTRAINTS, "--constraints", NULL, "INPUT", N, S_OUT, K_INPUT, -1, NULL, NULL, NULL, NULL,
     "mark the constraints of this constraint file in the picture"},

    {O_RESOLUTION, "--resolution", NULL, "N", R | D, S_GRID, K_PARAM_INT, VSI_PARAM_RESOLUTION,
     NULL, NULL, NULL, NULL, "voxels across the longest side of the domain"},
    {O_VOXEL_SIZE, "--voxel-size", NULL, "H", R | D, S_GRID, K_PARAM_REAL, VSI_PARAM_VOXEL_SIZE,
     NULL, NULL, "from --resolution", NULL, "voxel size in world units, instead of --resolution"},
    {O_BAND, "--band", NULL, "V", R | D, S_GRID, K_PARAM_INT, VSI_PARAM_BAND_HALF_WIDTH, NULL, NULL,
     NULL, NULL, "half-width of the narrow band, in voxels"},
    {O_MARGIN, "--margin", NULL, "F", R | D, S_GRID, K_PARAM_REAL, VSI_PARAM_DOMAIN_MARGIN, NULL,
     NULL, NULL, NULL,
     "margin around the constraints when the file has no domain record, as a fraction of "
     "their largest extent"},
    {O_MEMORY_LIMIT, "--memory-limit", NULL, "MB", R | D, S_GRID, K_PARAM_REAL,
     VSI_PARAM_MEMORY_LIMIT_MB, NULL, NULL, "physical memory", NULL,
     "refuse problems estimated to need more memory than this"},
    {O_COARSE, "--coarse", NULL, "N", R | D, S_GRID, K_PARAM_INT, VSI_PARAM_COARSE_RESOLUTION, NULL,
     NULL, NULL, NULL,
     "coarse-to-fine: solve first at half the resolution, recursively, while that is at least "
     "N voxels across, each level starting from the coarser one (0: off)"},

    {O_INIT, "--init", NULL, "", R | D, S_INIT, K_INIT, VSI_PARAM_INIT, init_choice, NULL, NULL,
     NULL,
     "the initial surface: auto (zhao with 3+ points not near a plane, else plane), Zhao's "
     "distance flow (15), a sphere or box around the constraints, the least-squares plane "
     "of the points, or a level set from a .vdb file (which also allows a file with no point)"},
    {O_INIT_ITERATIONS, "--init-iterations", NULL, "N", R | D, S_INIT, K_PARAM_INT,
     VSI_PARAM_INIT_ITERATIONS, NULL, NULL, NULL, NULL, "iteration cap of Zhao's flow (15)"},
    {O_CONVECT, "--convect", NULL, "C", R | D, S_INIT, K_PARAM_REAL, VSI_PARAM_CONVECT, NULL, NULL,
     "off", NULL,
     "passive convection (16) of the initial surface away from the points, to pick "
     "another minimum"},

    {O_ALPHA, "--alpha", NULL, "A", R | D, S_FLOW, K_PARAM_REAL, VSI_PARAM_ALPHA, NULL, NULL, NULL,
     NULL, "smoothing weight alpha of (12)"},
    {O_ITERATIONS, "--iterations", NULL, "N", R | D, S_FLOW, K_PARAM_INT, VSI_PARAM_MAX_ITERATIONS,
     NULL, NULL, NULL, NULL, "iteration cap of the flow"},
    {O_TOLERANCE, "--tolerance", NULL, "T", R | D, S_FLOW, K_PARAM_REAL, VSI_PARAM_TOLERANCE, NULL,
     NULL, NULL, NULL,
     "stop when the zero set's mean speed stays below T voxels per iteration (three "
     "records in a row; with --stages, the unpreconditioned speed per explicit step over "
     "30 explicit steps), or has stopped falling below 10 T ('settled'); with --smoothing "
     "bending, when the zero set's displacement left, estimated from the outer steps' "
     "motions, is under 100 T voxels, or a longest step moves it less than 50 T, twice in a "
     "row (docs/method.md)"},
    {O_SMOOTHING, "--smoothing", NULL, "", R | D, S_FLOW, K_PARAM_ENUM, VSI_PARAM_SMOOTHING,
     smoothing_choice, NULL, NULL, NULL,
     "the smoothing energy: area (mean-curvature motion, the paper), area at fixed volume, "
     "bending (alpha times the squared Hessian of phi on the band, the thin plate: a "
     "Willmore energy, with the curvature variation of --curvature-variation, solved by "
     "linearly implicit steps), or auto (bending, the accuracy "
     "study's pick; the paper's model is area, at fixed volume for a closed surface)"},
    {O_POINT_TERM, "--point-term", NULL, "", R | D, S_FLOW, K_PARAM_ENUM, VSI_PARAM_POINT_TERM,
     point_term_choice, NULL, NULL, NULL,
     "the point energy: sample (phi at the points (9), descended along the Gaussian "
     "delta_eps), kernel (phi read through the Gaussian), paper ((10)/(11) as written) or "
     "zhao (the distance potential (8))"},
    {O_BALL_RADIUS, "--ball-radius", NULL, "V", R | D, S_FLOW, K_PARAM_REAL, VSI_PARAM_BALL_RADIUS,
     NULL, NULL, NULL, NULL, "radius of the balls B_eps(x_i) of the normal constraints, in voxels"},
    {O_POINT_WIDTH, "--point-width", NULL, "V", R | D, S_FLOW, K_PARAM_REAL, VSI_PARAM_POINT_WIDTH,
     NULL, NULL, NULL, NULL, "standard deviation of the point Gaussians delta_eps, in voxels"},
    {O_WEIGHT_NORMAL, "--weight-normal", NULL, "W", R | D, S_FLOW, K_PARAM_REAL,
     VSI_PARAM_WEIGHT_NORMAL, NULL, NULL, NULL, NULL, "weight of the normal energy E_N in (13)"},
    {O_WEIGHT_POINT, "--weight-point", NULL, "W", R | D, S_FLOW, K_PARAM_REAL,
     VSI_PARAM_WEIGHT_POINT, NULL, NULL, NULL, NULL, "weight of the point energy E_P in (13)"},
    {O_CFL, "--cfl", NULL, "F", R | D, S_FLOW, K_PARAM_REAL, VSI_PARAM_CFL, NULL, NULL, NULL, NULL,
     "time step as a fraction of the explicit stability limit"},
    {O_STAGES, "--stages", NULL, "S", R | D, S_FLOW, K_PARAM_INT, VSI_PARAM_MAX_STAGES, NULL, NULL,
     NULL, NULL,
     "largest number of stages of an iteration: with S > 1 an iteration is one "
     "Runge-Kutta-Legendre super-step of the preconditioned flow (every term in every "
     "stage, slowed on the normal balls and the point supports to the smoothing's "
     "stiffness), as long as (S^2+S)/2 explicit steps, S adapted to the motion of the "
     "zero set (1: explicit steps); check the point residuals (docs/method.md)"},
    {O_CURVATURE_VARIATION, "--curvature-variation", NULL, "B", R | D, S_FLOW, K_PARAM_REAL,
     VSI_PARAM_CURVATURE_VARIATION, NULL, NULL, NULL, NULL,
     "bending only: weight B of the curvature variation B L^2 |grad H|^2 next to the thin "
     "plate's k1^2 + k2^2 (L the domain's longest side): a surface that keeps its "
     "curvature from point to point, as a triharmonic spline; 0: the thin plate alone "
     "(docs/method.md)"},
    {O_NORMAL_SCALE, "--normal-scale", NULL, "DEG", R | D, S_FLOW, K_PARAM_REAL,
     VSI_PARAM_NORMAL_SCALE, NULL, NULL, NULL, NULL,
     "bending only: robust scale of the normals, in degrees: a normal that meets the "
     "surface at its ray's hit off by an angle t pulls with weight 1/(1 + (t/s)^2), s the "
     "larger of DEG and 3 times the median angle, so a wrong highlight or a ray that "
     "grazes onto another part of the surface pulls little; 0: every normal at full "
     "weight, the paper's quadratic (docs/method.md)"},
    {O_RECORD_EVERY, "--record-every", NULL, "N", R | D, S_FLOW, K_PARAM_INT,
     VSI_PARAM_RECORD_EVERY, NULL, NULL, NULL, NULL,
     "record the energies every N iterations (the report's history)"},

    {O_CLIP, "--clip", NULL, "hull|none", R | D, S_PIC, K_CHOICE, -1, clip_choice, NULL, NULL,
     "none",
     "cut the mesh to the convex hull of the constraint positions (points and ray hits), "
     "grown by a voxel, as in the paper's figures"},
    {O_SIZE, "--size", NULL, "WxH", R | N | D, S_PIC, K_SIZE, -1, NULL, NULL, NULL, NULL,
     "picture size in pixels"},
    {O_EYE, "--eye", NULL, "X,Y,Z", R | N | D, S_PIC, K_VEC3, -1, NULL, NULL, NULL, NULL,
     "camera position (with --target); by default the camera frames the constraints"},
    {O_TARGET, "--target", NULL, "X,Y,Z", R | N | D, S_PIC, K_VEC3, -1, NULL, NULL, NULL, NULL,
     "point the camera looks at (with --eye)"},
    {O_UP, "--up", NULL, "X,Y,Z", R | N | D, S_PIC, K_VEC3, -1, NULL, NULL, NULL, NULL,
     "camera up direction (with --eye and --target)"},
    {O_FOV, "--fov", NULL, "DEG", R | N | D, S_PIC, K_REAL, -1, NULL, NULL, NULL, NULL,
     "vertical field of view, degrees, in (0, 180)"},
    {O_NO_MARKERS, "--no-markers", NULL, NULL, R | N | D, S_PIC, K_FLAG, -1, NULL, NULL, NULL, NULL,
     "draw the surface only, without the constraint markers"},

    {O_MIN_TRACK, "--min-track", NULL, "N", I, S_MODEL, K_INT, -1, NULL, NULL, NULL, NULL,
     "keep the points seen in at least N images"},
    {O_MAX_ERROR, "--max-error", NULL, "PX", I, S_MODEL, K_REAL, -1, NULL, NULL, NULL, NULL,
     "keep the points with a reprojection error of at most PX pixels"},
    {O_CROP, "--crop", NULL, "X0,Y0,Z0,X1,Y1,Z1", I, S_MODEL, K_BOX, -1, NULL, NULL, NULL, NULL,
     "keep only the points inside this box, in model units"},
    {O_HIGHLIGHTS, "--highlights", NULL, "FILE", I, S_HL, K_INPUT, -1, NULL, NULL, NULL, NULL,
     "a 'specular' record per line 'IMAGE_NAME U V [LIGHT]', in COLMAP pixels (the top-left "
     "pixel's centre is (0.5, 0.5))"},
    {O_LIGHT, "--light", NULL, "LIGHT", I, S_HL, K_TEXT, -1, NULL, NULL, NULL, NULL,
     "the light of the highlight lines that name none: flash (at the camera), sun:X,Y,Z "
     "(towards the sun) or point:X,Y,Z (a lamp, taken at the points' depth)"},
    {O_MASKS, "--masks", NULL, "DIR", I, S_MASK, K_TEXT, -1, NULL, NULL, NULL, NULL,
     "'contour' records from silhouette masks: DIR/IMAGE_NAME.png (or IMAGE_NAME with its "
     "extension replaced by .png), the image's size, the object white (> 0.5; the alpha channel "
     "if there is one); images without a mask are skipped"},
    {O_CONTOUR_STEP, "--contour-step", NULL, "PX", I, S_MASK, K_REAL, -1, NULL, NULL, NULL, NULL,
     "a contour record every PX pixels along each mask's boundary"},
    {O_MASK_BLUR, "--mask-blur", NULL, "PX", I, S_MASK, K_REAL, -1, NULL, NULL, NULL, NULL,
     "Gaussian blur (standard deviation, pixels) of each mask before its 0.5 contour is traced, "
     "so that a binary mask's staircase does not tilt the tangents (0: none)"},
    {O_IMPORT_MARGIN, "--margin", NULL, "F", I, S_DOM, K_REAL, -1, NULL, NULL, NULL, NULL,
     "the domain record: the kept points' box grown by F times its longest side"},
    {O_NO_DOMAIN, "--no-domain", NULL, NULL, I, S_DOM, K_FLAG, -1, NULL, NULL, NULL, NULL,
     "write no domain record ('vsi reconstruct' then chooses one)"},

    {O_THREADS, "--threads", NULL, "N", R | D, S_RUN, K_PARAM_INT, VSI_PARAM_THREADS, NULL, NULL,
     "all cores", NULL, "worker threads"},
    {O_TIMINGS, "--timings", NULL, NULL, R | D, S_RUN, K_FLAG, -1, NULL, NULL, NULL, NULL,
     "also record what varies from run to run in the report and the .vdb: wall-clock times, "
     "thread and core counts, the full command line (without it, the same input and options "
     "give byte-identical outputs whatever --threads)"},
    {O_QUIET, "--quiet", "-q", NULL, R | N | D | I | H, S_RUN, K_FLAG, -1, NULL, NULL, NULL, NULL,
     "print nothing but errors"},
    {O_VERBOSE, "--verbose", "-v", NULL, R | N | D, S_RUN, K_FLAG, -1, NULL, NULL, NULL, NULL,
     "also print the stage timings, the full summary and every constraint's residual"},
    {O_HELP, "--help", "-h", NULL, CMD_ALL, S_RUN, K_HELP, -1, NULL, NULL, NULL, NULL,
     "print this help and exit"},
};
#undef R
#undef N
#undef D
#undef I
#undef H
const int NOPTIONS = (int)(sizeof OPTIONS / sizeof OPTIONS[0]);

const cmd_spec COMMANDS[] = {
    {"reconstruct", CMD_RECONSTRUCT, "vsi reconstruct INPUT -o OUT.vdb [options]",
     "reconstruct a surface from a constraint file",
     "Finds the smoothest surface through the points of the constraint file INPUT ('-' reads "
     "standard input) that has the given normals where the rays first meet it, and writes it "
     "as an OpenVDB level set, optionally with a mesh, a report and a picture. The file format "
     "is in docs/cli.md."},
    {"render", CMD_RENDER, "vsi render FILE.vdb -o OUT.exr|OUT.png [options]",
     "render a .vdb level set to a picture",
     "Renders the level set of FILE.vdb (the grid \"surface\", else the first float level "
     "set) as a shaded picture; with --constraints, the constraints are marked."},
    {"info", CMD_INFO, "vsi info FILE.vdb", "describe a .vdb file",
     "Prints the grids of FILE.vdb: class, voxel size, active voxels, "
     "bounds and metadata."},
    {"demo", CMD_DEMO, "vsi demo [-o DIR] [options]", "run the shipped example end to end",
     "Reconstructs the shipped example examples/object.txt (an ellipsoid seen through 22 points "
     "and 25 camera-flash highlights, as in the paper's Figure 2) with the options given and "
     "writes DIR/demo.vdb, demo.ply, "
     "demo.json and demo.png."},
    {"import", CMD_IMPORT, "vsi import colmap MODEL -o OUT.txt [options]",
     "turn a COLMAP sparse model into a constraint file",
     "Turns the COLMAP sparse model MODEL (a directory with cameras, images and points3D, .bin "
     "or .txt) into a constraint file for 'vsi reconstruct': 'point' records from the 3D points "
     "that pass the filters, 'specular' records from a highlights file, a 'domain' record around "
     "them, 'contour' records from silhouette masks. The workflow, the camera models, the masks "
     "and the lights are in docs/photographs.md."},
    {"highlights", CMD_HIGHLIGHTS, "vsi highlights IMAGE... -o OUT.txt [options]",
     "find specular highlights in photographs",
     "Finds the specular highlights in each IMAGE (PNG, JPEG or EXR): small blobs of pixels near "
     "the image's maximum, not touching its border, standing out from their surroundings; "
     "writes their intensity-weighted centroids in COLMAP pixels (the top-left pixel's centre "
     "is (0.5, 0.5)) as a highlights file for 'vsi import colmap'. Nothing is "
     "written if any image cannot be read. docs/photographs.md describes the detector."},
};
const int NCOMMANDS = (int)(sizeof COMMANDS / sizeof COMMANDS[0]);

/* ---- help --------------------------------------------------------------- */

/* Prints text from column `col`, wrapped at 79 columns, continuing at `indent`. */
static void print_wrapped(FILE *f, const char *text, int col, int indent) {
    const int width = 79;
    const char *s = text;
    while (*s) {
        while (*s == ' ') s++;
        if (!*s) break;
        const char *e = s;
        while (*e && *e != ' ') e++;
        int wlen = (int)(e - s);
        if (col > indent && col + 1 + wlen > width) {
            fprintf(f, "\n%*s", indent, "");
            col = indent;
        } else if (col > indent) {
            fputc(' ', f);
            col++;
        }
        fwrite(s, 1, (size_t)wlen, f);
        col += wlen;
        s = e;
    }
    fputc('\n', f);
}

static void fmt_number(char *buf, size_t n, double v, int integer) {
    if (integer)
        snprintf(buf, n, "%.0f", v);
    else
        snprintf(buf, n, "%g", v);
}

/* "range [lo, hi], default X" for an option, from the table and the library. */
static void option_defaults(const opt_spec *o, char *buf, size_t n) {
    buf[0] = '\0';
    if (o->param >= 0) {
        double lo = 0, hi = 0, def = 0;
        if (vsi_param_bounds((vsi_param)o->param, &lo, &hi, &def) != VSI_OK) return;
        char slo[32], shi[32], sdef[64];
        int integer = o->kind == K_PARAM_INT;
        if (o->choices) {
            const char *name = o->choices((int)def);
            snprintf(sdef, sizeof sdef, "%s", name ? name : "?");
            snprintf(buf, n, "default %s", sdef);
            return;
        }
        fmt_number(slo, sizeof slo, lo, integer);
        fmt_number(shi, sizeof shi, hi, integer);
        fmt_number(sdef, sizeof sdef, def, integer);
        if (o->zero && def == 0)
            snprintf(buf, n, "range [%s, %s]; default 0 = %s", slo, shi, o->zero);
        else if (o->zero)
            snprintf(buf, n, "range [%s, %s], 0 = %s; default %s", slo, shi, o->zero, sdef);
        else
            snprintf(buf, n, "range [%s, %s]; default %s", slo, shi, sdef);
        return;
    }
    if (o->id == O_HL_THRESHOLD || o->id == O_HL_MIN_AREA || o->id == O_HL_MIN_CONTRAST) {
        vsi_highlight_options ho;
        vsi_highlight_options_default(&ho);
        if (o->id == O_HL_THRESHOLD) snprintf(buf, n, "default %g", ho.threshold);
        if (o->id == O_HL_MIN_AREA) snprintf(buf, n, "default %zu", ho.min_area);
        if (o->id == O_HL_MIN_CONTRAST) snprintf(buf, n, "default %g", ho.min_contrast);
        return;
    }
    if (o->id == O_CONTOUR_STEP || o->id == O_MASK_BLUR) {
        vsi_colmap_import_options io;
        vsi_colmap_import_options_default(&io);
        if (o->id == O_CONTOUR_STEP)
            snprintf(buf, n, "range [0.5, 1e6]; default %g", io.contour_step);
        if (o->id == O_MASK_BLUR) snprintf(buf, n, "range [0, 100]; default %g", io.mask_blur);
        return;
    }
    if (o->id == O_MIN_TRACK || o->id == O_MAX_ERROR || o->id == O_IMPORT_MARGIN) {
        vsi_colmap_import_options io;
        vsi_colmap_import_options_default(&io);
        if (o->id == O_MIN_TRACK)
            snprintf(buf, n, "default %llu", (unsigned long long)io.min_track_length);
        if (o->id == O_MAX_ERROR) snprintf(buf, n, "default %g", io.max_error);
        if (o->id == O_IMPORT_MARGIN) snprintf(buf, n, "range [0, 100]; default %g", io.margin);
        return;
    }
    if (o->id == O_SIZE || o->id == O_FOV || o->id == O_UP) {
        vsi_render_options ro;
        vsi_render_options_default(&ro);
        if (o->id == O_SIZE) snprintf(buf, n, "default %dx%d", ro.width, ro.height);
        if (o->id == O_FOV) snprintf(buf, n, "default %g", ro.fov_deg);
        if (o->id == O_UP) snprintf(buf, n, "default %g,%g,%g", ro.up[0], ro.up[1], ro.up[2]);
        return;
    }
    if (o->def) snprintf(buf, n, "default %s", o->def);
}

/* Whether value v is offered: --init takes a FILE.vdb, not "user". */
static int choice_shown(const opt_spec *o, int v) {
    return !(o->kind == K_INIT && v == VSI_INIT_USER);
}

/* The value's name shown in help and messages: o->arg, or for "" the
 * choices joined by '|', the default first ("sample|kernel|paper|zhao"). */
const char *option_arg(const opt_spec *o, char *buf, size_t n) {
    if (!o->arg || o->arg[0] || !o->choices || o->param < 0) return o->arg;
    double def = 0;
    vsi_param_bounds((vsi_param)o->param, NULL, NULL, &def);
    const char *first = o->choices((int)def);
    snprintf(buf, n, "%s", first ? first : "");
    for (int v = 0; o->choices(v); v++) {
        size_t l = strlen(buf);
        if (v != (int)def && choice_shown(o, v))
            snprintf(buf + l, n - l, "%s%s", l ? "|" : "", o->choices(v));
    }
    if (o->kind == K_INIT) {
        size_t l = strlen(buf);
        snprintf(buf + l, n - l, "|FILE.vdb");
    }
    return buf;
}

static void print_option_help(FILE *f, const opt_spec *o) {
    char head[160], abuf[96];
    const char *arg = option_arg(o, abuf, sizeof abuf);
    if (o->alias)
        snprintf(head, sizeof head, "  %s, %s%s%s", o->alias, o->name, arg ? " " : "",
                 arg ? arg : "");
    else
        snprintf(head, sizeof head, "      %s%s%s", o->name, arg ? " " : "", arg ? arg : "");
    const int col = 30;
    fputs(head, f);
    int len = (int)strlen(head);
    if (len + 1 >= col) {
        fprintf(f, "\n%*s", col, "");
    } else {
        fprintf(f, "%*s", col - len, "");
    }
    char defs[200], text[1024];
    option_defaults(o, defs, sizeof defs);
    if (defs[0])
        snprintf(text, sizeof text, "%s (%s)", o->help, defs);
    else
        snprintf(text, sizeof text, "%s", o->help);
    print_wrapped(f, text, col, col);
}

void print_command_help(FILE *f, const cmd_spec *c) {
    fprintf(f, "Usage: %s\n\n", c->usage);
    print_wrapped(f, c->description, 0, 0);
    const char *section = NULL;
    for (int i = 0; i < NOPTIONS; i++) {
        const opt_spec *o = &OPTIONS[i];
        if (!(o->commands & c->bit)) continue;
        if (!section || strcmp(section, o->section) != 0) {
            section = o->section;
            fprintf(f, "\n%s:\n", section);
        }
        print_option_help(f, o);
    }
    fputc('\n', f);
    print_wrapped(f,
                  "Exit status: 0 success, 2 usage or input error, 1 failure while running, "
                  "130 interrupted.",
                  0, 0);
}

void print_global_help(FILE *f) {
    fprintf(f, "vsi %s - variational surface interpolation from sparse point and normal data\n\n",
            vsi_version_string());
    fputs("Usage: vsi COMMAND [options]\n\nCommands:\n", f);
    for (int i = 0; i < NCOMMANDS; i++)
        fprintf(f, "  %-13s %s\n", COMMANDS[i].name, COMMANDS[i].summary);
    fputs("\nOptions:\n"
          "  -h, --help    print this help (with a command: that command's options)\n"
          "      --version print the versions of vsi, OpenVDB and the .vdb file format\n"
          "\n",
          f);
    print_wrapped(f,
                  "Run 'vsi COMMAND --help' for a command's options. The constraint file "
                  "format, the outputs, progress and signals are described in docs/cli.md.",
                  0, 0);
    print_wrapped(f,
                  "Exit status: 0 success, 2 usage or input error, 1 failure while running, "
                  "130 interrupted.",
                  0, 0);
}

void print_version(void) {
    printf("vsi %s\n", vsi_version_string());
    if (strcmp(vsi_version_string(), VSI_VERSION_STRING) != 0)
        printf("  (built against vsi.h %s)\n", VSI_VERSION_STRING);
    printf("OpenVDB %s\n", vsi_openvdb_version());
    printf(".vdb file format %s\n", vsi_openvdb_file_version());
}

/* ---- parsing the command line ------------------------------------------- */

static const opt_spec *find_option(const char *name, unsigned cmdbit, unsigned *other_cmds) {
    *other_cmds = 0;
    for (int i = 0; i < NOPTIONS; i++) {
        const opt_spec *o = &OPTIONS[i];
        int match = strcmp(name, o->name) == 0 || (o->alias && strcmp(name, o->alias) == 0);
        if (!match) continue;
        if (o->commands & cmdbit) return o;
        *other_cmds |= o->commands;
    }
    return NULL;
}

static void command_list(unsigned bits, char *buf, size_t n) {
    buf[0] = '\0';
    for (int i = 0; i < NCOMMANDS; i++) {
        if (!(bits & COMMANDS[i].bit)) continue;
        size_t l = strlen(buf);
        snprintf(buf + l, n - l, "%s%s", l ? ", " : "", COMMANDS[i].name);
    }
}

int parse_args(const cmd_spec *cmd, int argc, char **argv, args *a, char *err, size_t n) {
    memset(a, 0, sizeof *a);
    a->cmd = cmd;
    a->pos = calloc((size_t)argc + 1, sizeof *a->pos);
    if (!a->pos) {
        errf(err, n, "out of memory");
        return 0;
    }
    int only_positional = 0;
    for (int i = 0; i < argc; i++) {
        const char *s = argv[i];
        if (only_positional || s[0] != '-' || s[1] == '\0') {
            a->pos[a->npos++] = s;
            continue;
        }
        if (strcmp(s, "--") == 0) {
            only_positional = 1;
            continue;
        }
        char name[64];
        const char *inline_val = NULL;
        const char *eq = s[1] == '-' ? strchr(s, '=') : NULL;
        size_t nl = eq ? (size_t)(eq - s) : strlen(s);
        if (nl >= sizeof name) nl = sizeof name - 1;
        memcpy(name, s, nl);
        name[nl] = '\0';
        if (eq) inline_val = eq + 1;
        unsigned other = 0;
        const opt_spec *o = find_option(name, cmd->bit, &other);
        if (!o) {
            if (other) {
                char cl[80];
                command_list(other, cl, sizeof cl);
                errf(err, n, "option '%s' does not apply to 'vsi %s' (it is an option of: %s)",
                     name, cmd->name, cl);
            } else if (strcmp(name, "--version") == 0) {
                errf(err, n, "'--version' goes before the command: vsi --version");
            } else {
                errf(err, n, "unknown option '%s' (see 'vsi %s --help')", name, cmd->name);
            }
            return 0;
        }
        if (o->kind == K_HELP) {
            a->help = 1;
            continue;
        }
        const char *v = NULL;
        if (o->arg) {
            if (inline_val) {
                v = inline_val;
            } else if (i + 1 < argc) {
                v = argv[++i];
            } else {
                char abuf[96];
                errf(err, n, "option '%s' needs a value %s", name,
                     option_arg(o, abuf, sizeof abuf));
                return 0;
            }
        } else if (inline_val) {
            errf(err, n, "option '%s' takes no value", o->name);
            return 0;
        }
        if (a->given[o->id]) {
            errf(err, n, "option '%s' given twice", o->name);
            return 0;
        }
        a->given[o->id] = 1;
        a->val[o->id] = v;
        a->at[o->id] = i - (o->arg && !inline_val ? 1 : 0);
        a->span[o->id] = o->arg && !inline_val ? 2 : 1;
    }
    return 1;
}

/* ---- validating values -------------------------------------------------- */

int parse_real(const char *opt, const char *s, double *out, char *err, size_t n) {
    switch (vsi_parse_number(s, out)) {
    case VSI_NUMBER_OK: return 1;
    case VSI_NUMBER_NOT_FINITE: errf(err, n, "%s '%s': not a finite number", opt, s); return 0;
    case VSI_NUMBER_RANGE: errf(err, n, "%s '%s': out of range (|x| > 1e15)", opt, s); return 0;
    case VSI_NUMBER_NOT_DECIMAL: errf(err, n, "%s '%s': not a decimal number", opt, s); return 0;
    default: errf(err, n, "%s '%s': not a number", opt, s); return 0;
    }
}

int parse_int(const char *opt, const char *s, long *out, char *err, size_t n) {
    double v;
    if (!parse_real(opt, s, &v, err, n)) return 0;
    if (v != floor(v) || fabs(v) > 2147483647.0) {
        errf(err, n, "%s '%s': not a whole number", opt, s);
        return 0;
    }
    *out = (long)v;
    return 1;
}

/* The enum value an option's word names, -1 if none. */
int choice_index(const opt_spec *o, const char *s) {
    for (int v = 0; o->choices(v); v++)
        if (choice_shown(o, v) && strcmp(o->choices(v), s) == 0) return v;
    return -1;
}

/* "a, b or c" (with `last`, if not NULL, as the final alternative). */
static void choices_text(const opt_spec *o, const char *last, char *buf, size_t n) {
    const char *names[64];
    int count = 0;
    for (int v = 0; o->choices(v) && count < 63; v++)
        if (choice_shown(o, v)) names[count++] = o->choices(v);
    if (last) names[count++] = last;
    buf[0] = '\0';
    for (int i = 0; i < count; i++) {
        size_t l = strlen(buf);
        snprintf(buf + l, n - l, "%s%s", i == 0 ? "" : i == count - 1 ? " or " : ", ", names[i]);
    }
}

int parse_numbers(const char *opt, const char *s, double *v, int count, const char *shape,
                  char *err, size_t n) {
    char buf[256];
    if (strlen(s) >= sizeof buf) {
        errf(err, n, "%s: value too long", opt);
        return 0;
    }
    strcpy(buf, s);
    char *parts[8];
    int k = 0;
    char *p = buf;
    for (;;) {
        if (k == count || k == 8) {
            errf(err, n, "%s '%s': expected %s", opt, s, shape);
            return 0;
        }
        parts[k++] = p;
        char *c = strchr(p, ',');
        if (!c) break;
        *c = '\0';
        p = c + 1;
    }
    if (k != count) {
        errf(err, n, "%s '%s': expected %s", opt, s, shape);
        return 0;
    }
    for (int i = 0; i < count; i++)
        if (!parse_real(opt, parts[i], &v[i], err, n)) return 0;
    return 1;
}

static int parse_vec3(const char *opt, const char *s, double v[3], char *err, size_t n) {
    return parse_numbers(opt, s, v, 3, "three numbers X,Y,Z", err, n);
}

enum { MAX_IMAGE_SIDE = 16384 };

static int parse_size(const char *opt, const char *s, int *w, int *h, char *err, size_t n) {
    const char *x = strchr(s, 'x');
    int ok = x != NULL && x != s && x[1] != '\0';
    long vals[2] = {0, 0};
    for (int part = 0; ok && part < 2; part++) {
        const char *b = part == 0 ? s : x + 1;
        const char *e = part == 0 ? x : s + strlen(s);
        if (e - b > 6) ok = 0;
        for (const char *c = b; ok && c < e; c++)
            if (*c < '0' || *c > '9') ok = 0;
        if (ok) vals[part] = strtol(b, NULL, 10);
    }
    if (!ok) {
        errf(err, n, "%s '%s': expected WIDTHxHEIGHT in pixels, e.g. 640x480", opt, s);
        return 0;
    }
    if (vals[0] < 1 || vals[1] < 1 || vals[0] > MAX_IMAGE_SIDE || vals[1] > MAX_IMAGE_SIDE) {
        errf(err, n, "%s '%s': each side must be 1 to %d pixels", opt, s, MAX_IMAGE_SIDE);
        return 0;
    }
    *w = (int)vals[0];
    *h = (int)vals[1];
    return 1;
}

/* The extension of an output path must be one of exts (space-separated). */
static int check_extension(const char *opt, const char *path, const char *exts, char *err,
                           size_t n) {
    char buf[64];
    snprintf(buf, sizeof buf, "%s", exts);
    for (char *tok = strtok(buf, " "); tok; tok = strtok(NULL, " "))
        if (ends_with_ci(path, tok) && strlen(path) > strlen(tok) &&
            path[strlen(path) - strlen(tok) - 1] != '/')
            return 1;
    char list[80] = "";
    snprintf(buf, sizeof buf, "%s", exts);
    int count = 0;
    for (char *tok = strtok(buf, " "); tok; tok = strtok(NULL, " ")) {
        size_t l = strlen(list);
        snprintf(list + l, sizeof list - l, "%s%s", count++ ? " or " : "", tok);
    }
    errf(err, n, "%s '%s': the file name must end in %s", opt, path, list);
    return 0;
}

/* The directory part of path ("." if none). */
static void dir_of(const char *path, char *dir, size_t n) {
    const char *slash = strrchr(path, '/');
    if (!slash)
        snprintf(dir, n, ".");
    else if (slash == path)
        snprintf(dir, n, "/");
    else
        snprintf(dir, n, "%.*s", (int)(slash - path), path);
}

static int check_dir_writable(const char *opt, const char *path, const char *dir, char *err,
                              size_t n) {
    struct stat sb;
    if (stat(dir, &sb) != 0) {
        errf(err, n, "%s '%s': directory '%s' does not exist", opt, path, dir);
        return 0;
    }
    if (!S_ISDIR(sb.st_mode)) {
        errf(err, n, "%s '%s': '%s' is not a directory", opt, path, dir);
        return 0;
    }
    if (access(dir, W_OK | X_OK) != 0) {
        errf(err, n, "%s '%s': directory '%s' is not writable (%s)", opt, path, dir,
             strerror(errno));
        return 0;
    }
    return 1;
}

int check_output_file(const char *opt, const char *path, const char *exts, char *err, size_t n) {
    if (!*path) {
        errf(err, n, "%s: empty file name", opt);
        return 0;
    }
    if (strlen(path) >= PATH_MAX - 64) {
        errf(err, n, "%s: path too long", opt);
        return 0;
    }
    struct stat sb;
    if (stat(path, &sb) == 0) {
        if (S_ISDIR(sb.st_mode)) {
            errf(err, n, "%s '%s': is a directory", opt, path);
            return 0;
        }
        if (!S_ISREG(sb.st_mode)) {
            errf(err, n, "%s '%s': exists and is not a regular file", opt, path);
            return 0;
        }
    }
    if (path[strlen(path) - 1] == '/') {
        errf(err, n, "%s '%s': is a directory", opt, path);
        return 0;
    }
    if (!check_extension(opt, path, exts, err, n)) return 0;
    char dir[PATH_MAX];
    dir_of(path, dir, sizeof dir);
    return check_dir_writable(opt, path, dir, err, n);
}

int check_input_file(const char *what, const char *path, char *err, size_t n) {
    if (strcmp(path, "-") == 0) return 1;
    struct stat sb;
    if (stat(path, &sb) != 0) {
        errf(err, n, "%s '%s': %s", what, path, strerror(errno));
        return 0;
    }
    if (S_ISDIR(sb.st_mode)) {
        errf(err, n, "%s '%s': is a directory", what, path);
        return 0;
    }
    if (access(path, R_OK) != 0) {
        errf(err, n, "%s '%s': not readable (%s)", what, path, strerror(errno));
        return 0;
    }
    return 1;
}

/* Creates dir and its missing parents (the demo's output directory). */
int make_dirs(const char *dir, char *err, size_t n) {
    char buf[PATH_MAX];
    if (snprintf(buf, sizeof buf, "%s", dir) >= (int)sizeof buf) {
        errf(err, n, "-o '%s': path too long", dir);
        return 0;
    }
    size_t len = strlen(buf);
    while (len > 1 && buf[len - 1] == '/') buf[--len] = '\0';
    for (char *p = buf + 1;; p++) {
        if (*p == '/' || *p == '\0') {
            char c = *p;
            *p = '\0';
            struct stat sb;
            if (stat(buf, &sb) != 0) {
                if (mkdir(buf, 0777) != 0 && errno != EEXIST) {
                    errf(err, n, "-o '%s': cannot create directory '%s': %s", dir, buf,
                         strerror(errno));
                    return 0;
                }
            } else if (!S_ISDIR(sb.st_mode)) {
                errf(err, n, "-o '%s': '%s' is not a directory", dir, buf);
                return 0;
            }
            *p = c;
            if (c == '\0') break;
        }
    }
    return 1;
}

/* Options common to reconstruct, render and demo: the picture, verbosity. */
int validate_common(const args *a, run_cfg *cfg, char *err, size_t n) {
    cfg->quiet = a->given[O_QUIET];
    cfg->verbose = a->given[O_VERBOSE];
    cfg->timings = a->given[O_TIMINGS];
    cfg->fog = a->given[O_FOG];
    static const opt_id run_only[4] = {O_THREADS, O_TIMINGS, O_QUIET, O_VERBOSE};
    for (int k = 0; k < 4; k++) {
        cfg->run_only_at[k] = 2 + a->at[run_only[k]]; /* argv: vsi COMMAND options... */
        cfg->run_only_span[k] = a->given[run_only[k]] ? a->span[run_only[k]] : 0;
    }
    if (cfg->quiet && cfg->verbose) {
        errf(err, n, "--quiet and --verbose contradict each other");
        return 0;
    }
    vsi_render_options_default(&cfg->ropt);
    if (a->given[O_SIZE] &&
        !parse_size("--size", a->val[O_SIZE], &cfg->ropt.width, &cfg->ropt.height, err, n))
        return 0;
    if (a->given[O_FOV]) {
        double f;
        if (!parse_real("--fov", a->val[O_FOV], &f, err, n)) return 0;
        if (!(f > 0 && f < 180)) {
            errf(err, n, "--fov '%s': must be in (0, 180) degrees", a->val[O_FOV]);
            return 0;
        }
        cfg->ropt.fov_deg = f;
    }
    if (a->given[O_EYE] != a->given[O_TARGET]) {
        errf(err, n, "%s needs %s too", a->given[O_EYE] ? "--eye" : "--target",
             a->given[O_EYE] ? "--target" : "--eye");
        return 0;
    }
    if (a->given[O_UP] && !a->given[O_EYE]) {
        errf(err, n, "--up needs --eye and --target");
        return 0;
    }
    if (a->given[O_EYE]) {
        if (!parse_vec3("--eye", a->val[O_EYE], cfg->ropt.eye, err, n)) return 0;
        if (!parse_vec3("--target", a->val[O_TARGET], cfg->ropt.target, err, n)) return 0;
        if (a->given[O_UP] && !parse_vec3("--up", a->val[O_UP], cfg->ropt.up, err, n)) return 0;
        double d[3], len2 = 0, up2 = 0, dot = 0;
        for (int i = 0; i < 3; i++) {
            d[i] = cfg->ropt.target[i] - cfg->ropt.eye[i];
            len2 += d[i] * d[i];
            up2 += cfg->ropt.up[i] * cfg->ropt.up[i];
            dot += d[i] * cfg->ropt.up[i];
        }
        if (!(len2 > 0)) {
            errf(err, n, "--eye and --target are the same point");
            return 0;
        }
        if (!(up2 > 0) || dot * dot >= len2 * up2 * (1.0 - 1e-12)) {
            errf(err, n,
                 "--up must not be zero or along the view direction (--target minus --eye)");
            return 0;
        }
        cfg->ropt.has_camera = 1;
    }
    if (a->given[O_NO_MARKERS]) cfg->ropt.draw_constraints = 0;
    return 1;
}

/* The engine options onto the problem, each value checked by vsi_set_param. */
int apply_engine_options(const args *a, vsi_problem *p, run_cfg *cfg, char *err, size_t n) {
    if (a->given[O_RESOLUTION] && a->given[O_VOXEL_SIZE]) {
        errf(err, n, "give --resolution or --voxel-size, not both");
        return 0;
    }
    for (int i = 0; i < NOPTIONS; i++) {
        const opt_spec *o = &OPTIONS[i];
        if (!(o->commands & a->cmd->bit) || !a->given[o->id] || o->param < 0) continue;
        const char *v = a->val[o->id];
        double value;
        if (o->kind == K_PARAM_REAL) {
            if (!parse_real(o->name, v, &value, err, n)) return 0;
        } else if (o->kind == K_PARAM_INT) {
            long l;
            if (!parse_int(o->name, v, &l, err, n)) return 0;
            value = (double)l;
        } else { /* K_PARAM_ENUM, K_INIT */
            int idx = choice_index(o, v);
            if (idx < 0 && o->kind == K_INIT && ends_with_ci(v, ".vdb")) {
                if (!check_input_file("--init", v, err, n)) return 0;
                cfg->init_vdb = v;
                continue;
            }
            if (idx < 0) {
                char ch[128];
                choices_text(o, o->kind == K_INIT ? "a FILE.vdb" : NULL, ch, sizeof ch);
                errf(err, n, "%s '%s': expected %s", o->name, v, ch);
                return 0;
            }
            value = idx;
        }
        if (vsi_set_param(p, (vsi_param)o->param, value) != VSI_OK) {
            errf(err, n, "%s '%s': %s", o->name, v, vsi_last_error());
            return 0;
        }
    }
    /* A model's own options are refused, not ignored, with the others: the
     * bending model's with the area models, the explicit flows' with the
     * bending model (the default). */
    const int sm = (int)vsi_get_param(p, VSI_PARAM_SMOOTHING);
    const int bending = sm == VSI_SMOOTH_AUTO || sm == VSI_SMOOTH_BENDING;
    for (int i = 0; i < NOPTIONS; i++) {
        const opt_spec *o = &OPTIONS[i];
        const int id = o->id;
        if (!(o->commands & a->cmd->bit) || !a->given[id]) continue;
        if (!bending && (id == O_CURVATURE_VARIATION || id == O_NORMAL_SCALE)) {
            errf(err, n, "%s applies to the bending model (--smoothing bending)", o->name);
            return 0;
        }
        if (bending && (id == O_STAGES || id == O_POINT_TERM || id == O_BALL_RADIUS)) {
            errf(err, n,
                 "%s applies to the explicit flows (--smoothing area or volume); the bending "
                 "model%s takes implicit steps",
                 o->name, sm == VSI_SMOOTH_AUTO ? ", the default," : "");
            return 0;
        }
    }
    if (a->given[O_CLIP]) {
        const opt_spec clip = {.kind = K_CHOICE, .choices = clip_choice};
        int idx = choice_index(&clip, a->val[O_CLIP]);
        if (idx < 0) {
            errf(err, n, "--clip '%s': expected hull or none", a->val[O_CLIP]);
            return 0;
        }
        cfg->clip = (vsi_clip)idx;
    }
    return 1;
}

/* A new problem with the command's engine options; NULL, the message printed
 * and the exit status in *code, when out of memory or an option is refused. */
vsi_problem *problem_with_options(const args *a, run_cfg *cfg, int *code) {
    char err[PATH_MAX + 512];
    vsi_problem *p = vsi_problem_new();
    if (!p) {
        fail_msg("out of memory");
        *code = EXIT_RUN_FAILED;
        return NULL;
    }
    if (!apply_engine_options(a, p, cfg, err, sizeof err)) {
        vsi_problem_free(p);
        *code = usage_error(a->cmd, err);
        return NULL;
    }
    return p;
}
