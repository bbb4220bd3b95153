/*
 * main.c — the `vsi` program: reconstruct, render, info, demo (C11, vsi.h only).
 *
 * Every option is declared once, in OPTIONS below; the same table drives
 * parsing, validation and the generated --help, and the defaults it shows
 * for engine parameters come from vsi_param_bounds(), so help, behaviour and
 * the library cannot drift apart. All options are validated before any work
 * starts. Exit status: 0 success, 2 usage or input error, 1 failure while
 * running, 130 interrupted.
 *
 * Outputs are whole or absent. Each output is first written by the library
 * into a private staging directory beside it (".NAME.vsi-tmp-PID/NAME"),
 * and only when every requested output has been written are they renamed
 * into place; any failure removes every staging directory. They are
 * reproducible: nothing that varies from run to run (wall-clock times, the
 * thread and core counts, the run-only options in argv) is written unless
 * --timings asks for it (docs/cli.md, "Reproducible outputs").
 *
 * Signals (SIGINT, SIGTERM, SIGHUP) are blocked in every thread and taken by
 * one thread with sigwait(), so the code that reacts to them runs as
 * ordinary code: the first sets a flag that the progress callback turns into
 * "stop at this iteration boundary", after which the outputs are written
 * from that state and the program exits 130; a second removes the staging
 * directories and calls _exit(130) at once.
 */
#define _POSIX_C_SOURCE 200809L

#include <dirent.h>
#include <errno.h>
#include <limits.h>
#include <math.h>
#include <pthread.h>
#include <signal.h>
#include <stdarg.h>
#include <stdatomic.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/stat.h>
#include <sys/types.h>
#include <time.h>
#include <unistd.h>

#include "parse.h"
#include "vsi.h"

#ifndef PATH_MAX
#define PATH_MAX 4096
#endif

enum { EXIT_RUN_FAILED = 1, EXIT_USAGE = 2, EXIT_INTERRUPTED = 130 };

/* ======================================================================== */
/* Small helpers                                                             */
/* ======================================================================== */

static double now_seconds(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static double g_start_time;

static void fail_msg(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("vsi: error: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

/* The library's last message with every occurrence of `from` (a staging
 * path) shown as `to` (the output the user asked for). */
static const char *lib_error(const char *from, const char *to)
{
    static char buf[4 * PATH_MAX];
    const char *msg = vsi_last_error();
    if (!msg || !*msg) return "unknown error";
    if (!from || !*from || !to) return msg;
    size_t fl = strlen(from), tl = strlen(to), w = 0;
    for (const char *r = msg; *r && w + 1 < sizeof buf;) {
        if (strncmp(r, from, fl) == 0 && w + tl + 1 < sizeof buf) {
            memcpy(buf + w, to, tl);
            w += tl;
            r += fl;
        } else {
            buf[w++] = *r++;
        }
    }
    buf[w] = '\0';
    return buf;
}

/* "PATH: message", unless the library's message names the path already. */
static void fail_path(const char *path, const char *msg)
{
    if (strstr(msg, path))
        fail_msg("%s", msg);
    else
        fail_msg("%s: %s", path, msg);
}

static void errf(char *err, size_t n, const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(err, n, fmt, ap);
    va_end(ap);
}

/* Case-insensitive (ASCII) suffix test: the library picks formats by the
 * lower-cased extension, so "OUT.PNG" is a PNG. */
static int ends_with_ci(const char *s, const char *suffix)
{
    size_t n = strlen(s), m = strlen(suffix);
    if (n < m) return 0;
    for (size_t i = 0; i < m; i++) {
        char a = s[n - m + i], b = suffix[i];
        if (a >= 'A' && a <= 'Z') a = (char)(a - 'A' + 'a');
        if (a != b) return 0;
    }
    return 1;
}

/* A growable string for the report's run object. */
typedef struct sbuf {
    char *s;
    size_t len, cap;
    int oom;
} sbuf;

static void sb_putn(sbuf *b, const char *s, size_t n)
{
    if (b->oom) return;
    if (b->len + n + 1 > b->cap) {
        size_t ncap = b->cap ? b->cap : 256;
        while (ncap < b->len + n + 1) ncap *= 2;
        char *ns = realloc(b->s, ncap);
        if (!ns) {
            b->oom = 1;
            return;
        }
        b->s = ns;
        b->cap = ncap;
    }
    memcpy(b->s + b->len, s, n);
    b->len += n;
    b->s[b->len] = '\0';
}

static void sb_puts(sbuf *b, const char *s) { sb_putn(b, s, strlen(s)); }

static void sb_printf(sbuf *b, const char *fmt, ...)
{
    char tmp[256];
    va_list ap;
    va_start(ap, fmt);
    int n = vsnprintf(tmp, sizeof tmp, fmt, ap);
    va_end(ap);
    if (n < 0) return;
    if ((size_t)n < sizeof tmp) {
        sb_putn(b, tmp, (size_t)n);
        return;
    }
    char *big = malloc((size_t)n + 1);
    if (!big) {
        b->oom = 1;
        return;
    }
    va_start(ap, fmt);
    vsnprintf(big, (size_t)n + 1, fmt, ap);
    va_end(ap);
    sb_putn(b, big, (size_t)n);
    free(big);
}

/* A JSON string: quotes, escapes, and U+FFFD for bytes that are not UTF-8
 * (a path may hold any bytes; the report must stay valid JSON). */
static void sb_json_string(sbuf *b, const char *s)
{
    const unsigned char *u = (const unsigned char *)(s ? s : "");
    sb_putn(b, "\"", 1);
    while (*u) {
        unsigned c = *u;
        if (c == '"' || c == '\\') {
            char e[2] = {'\\', (char)c};
            sb_putn(b, e, 2);
            u++;
        } else if (c < 0x20 || c == 0x7f) {
            sb_printf(b, "\\u%04x", c);
            u++;
        } else if (c < 0x80) {
            sb_putn(b, (const char *)u, 1);
            u++;
        } else {
            size_t len = c >= 0xC2 && c <= 0xDF ? 2 : c >= 0xE0 && c <= 0xEF ? 3
                       : c >= 0xF0 && c <= 0xF4 ? 4 : 0;
            size_t ok = len;
            for (size_t j = 1; j < len && ok; j++)
                if ((u[j] & 0xC0) != 0x80) ok = 0;
            if (ok) {
                unsigned cp = c & (len == 2 ? 0x1F : len == 3 ? 0x0F : 0x07);
                for (size_t j = 1; j < len; j++) cp = (cp << 6) | (u[j] & 0x3F);
                if ((len == 3 && cp < 0x800) || (len == 4 && (cp < 0x10000 || cp > 0x10FFFF)) ||
                    (cp >= 0xD800 && cp <= 0xDFFF))
                    ok = 0;
            }
            if (ok) {
                sb_putn(b, (const char *)u, len);
                u += len;
            } else {
                sb_puts(b, "\\ufffd");
                u++;
            }
        }
    }
    sb_putn(b, "\"", 1);
}

/* ======================================================================== */
/* Signals and staged outputs                                                */
/* ======================================================================== */

static atomic_int g_signal; /* the first signal received, 0 if none */

/* What a first signal interrupts, for its notice. */
enum { PHASE_SETUP = 0, PHASE_SOLVE, PHASE_WRITE, PHASE_RENDER };
static atomic_int g_phase;

typedef struct stage {
    char dir[PATH_MAX];   /* the private staging directory */
    char file[PATH_MAX];  /* where the library writes */
    char final[PATH_MAX]; /* where it goes when every output is written */
    int active;           /* dir exists and is ours */
    int committed;        /* renamed into place */
} stage;

enum { MAX_STAGES = 8 };
static stage g_stages[MAX_STAGES];
static int g_nstages;
static pthread_mutex_t g_stage_mu = PTHREAD_MUTEX_INITIALIZER;

/* Removes every file in a staging directory, then the directory. The
 * library writes only plain files there (its own temp file and the output). */
static void remove_stage_dir(const char *dir)
{
    for (int attempt = 0; attempt < 5; attempt++) {
        DIR *d = opendir(dir);
        if (!d) return;
        struct dirent *e;
        while ((e = readdir(d)) != NULL) {
            if (strcmp(e->d_name, ".") == 0 || strcmp(e->d_name, "..") == 0) continue;
            char path[PATH_MAX];
            if ((size_t)snprintf(path, sizeof path, "%s/%s", dir, e->d_name) < sizeof path)
                unlink(path);
        }
        closedir(d);
        if (rmdir(dir) == 0 || errno == ENOENT) return;
    }
}

/* Discards every staging directory not yet committed. Caller holds g_stage_mu. */
static void discard_stages_locked(void)
{
    for (int i = 0; i < g_nstages; i++) {
        if (g_stages[i].active && !g_stages[i].committed) {
            remove_stage_dir(g_stages[i].dir);
            g_stages[i].active = 0;
        }
    }
}

static void discard_stages(void)
{
    pthread_mutex_lock(&g_stage_mu);
    discard_stages_locked();
    pthread_mutex_unlock(&g_stage_mu);
}

static const char *signal_name(int sig)
{
    switch (sig) {
    case SIGINT: return "SIGINT";
    case SIGTERM: return "SIGTERM";
    case SIGHUP: return "SIGHUP";
    default: return "signal";
    }
}

static int g_quiet_signals; /* --quiet: no notice on the first signal */

static void *signal_thread(void *arg)
{
    sigset_t set = *(sigset_t *)arg;
    free(arg);
    for (;;) {
        int sig = 0;
        if (sigwait(&set, &sig) != 0) continue;
        int expected = 0;
        if (atomic_compare_exchange_strong(&g_signal, &expected, sig)) {
            if (!g_quiet_signals) {
                static const char *const what[] = {
                    "stopping before the solve; nothing will be written",
                    "stopping at the next iteration and writing the outputs",
                    "finishing the outputs of the finished solve",
                    "the picture will be discarded when the render ends"};
                int ph = atomic_load(&g_phase);
                char msg[200];
                int n = snprintf(msg, sizeof msg, "%svsi: %s: %s (again to quit at once, writing "
                                 "nothing)\n",
                                 isatty(STDERR_FILENO) ? "\r\033[K" : "", signal_name(sig),
                                 what[ph >= 0 && ph <= 3 ? ph : 0]);
                if (n > 0) {
                    ssize_t w = write(STDERR_FILENO, msg, (size_t)n);
                    (void)w;
                }
            }
            continue;
        }
        /* Second signal: nothing partial may remain. The lock waits out a
         * commit in progress (whose outputs are then whole). */
        pthread_mutex_lock(&g_stage_mu);
        discard_stages_locked();
        if (!g_quiet_signals) {
            char msg[96];
            int n = snprintf(msg, sizeof msg, "%svsi: %s again: quit, nothing written\n",
                             isatty(STDERR_FILENO) ? "\r\033[K" : "", signal_name(sig));
            if (n > 0) {
                ssize_t w = write(STDERR_FILENO, msg, (size_t)n);
                (void)w;
            }
        }
        _exit(EXIT_INTERRUPTED);
    }
    return NULL;
}

static void setup_signals(void)
{
    sigset_t *set = malloc(sizeof *set);
    if (!set) return;
    sigemptyset(set);
    sigaddset(set, SIGINT);
    sigaddset(set, SIGTERM);
    sigaddset(set, SIGHUP);
    sigset_t old;
    if (pthread_sigmask(SIG_BLOCK, set, &old) != 0) {
        free(set);
        return;
    }
    pthread_t th;
    if (pthread_create(&th, NULL, signal_thread, set) != 0) {
        pthread_sigmask(SIG_SETMASK, &old, NULL); /* default handling then */
        free(set);
        return;
    }
    pthread_detach(th);
}

/* Opens a staging directory for the output `final`; *file receives where
 * the library should write. */
static int stage_open(const char *final, const char **file, char *err, size_t errlen)
{
    if (g_nstages == MAX_STAGES) {
        errf(err, errlen, "%s: too many outputs", final);
        return 0;
    }
    const char *slash = strrchr(final, '/');
    const char *base = slash ? slash + 1 : final;
    int dirlen = slash ? (int)(slash - final) : 0;
    stage st;
    memset(&st, 0, sizeof st);
    int n1 = slash ? snprintf(st.dir, sizeof st.dir, "%.*s/.%s.vsi-tmp-%ld", dirlen, final, base,
                              (long)getpid())
                   : snprintf(st.dir, sizeof st.dir, ".%s.vsi-tmp-%ld", base, (long)getpid());
    int n2 = snprintf(st.file, sizeof st.file, "%s/%s", st.dir, base);
    int n3 = snprintf(st.final, sizeof st.final, "%s", final);
    if (n1 < 0 || n2 < 0 || n3 < 0 || (size_t)n1 >= sizeof st.dir || (size_t)n2 >= sizeof st.file ||
        (size_t)n3 >= sizeof st.final) {
        errf(err, errlen, "%s: path too long", final);
        return 0;
    }
    pthread_mutex_lock(&g_stage_mu);
    int made = mkdir(st.dir, 0700) == 0;
    if (!made && errno == EEXIST) { /* left by a killed run that had our pid */
        remove_stage_dir(st.dir);
        made = mkdir(st.dir, 0700) == 0;
    }
    if (!made) {
        int e = errno;
        pthread_mutex_unlock(&g_stage_mu);
        errf(err, errlen, "%s: cannot create a staging directory beside it: %s", final, strerror(e));
        return 0;
    }
    st.active = 1;
    g_stages[g_nstages] = st;
    *file = g_stages[g_nstages].file;
    g_nstages++;
    pthread_mutex_unlock(&g_stage_mu);
    return 1;
}

/* Renames every staged output into place. On a failure the outputs already
 * renamed by this call are removed again and every stage is discarded. */
static int commit_stages(char *err, size_t errlen)
{
    int ok = 1;
    pthread_mutex_lock(&g_stage_mu);
    for (int i = 0; i < g_nstages && ok; i++) {
        stage *s = &g_stages[i];
        if (!s->active || s->committed) continue;
        if (rename(s->file, s->final) != 0) {
            errf(err, errlen, "%s: cannot move the finished file into place: %s", s->final,
                 strerror(errno));
            ok = 0;
            break;
        }
        s->committed = 1;
        rmdir(s->dir);
    }
    if (!ok) {
        for (int i = 0; i < g_nstages; i++)
            if (g_stages[i].committed) unlink(g_stages[i].final);
        discard_stages_locked();
    }
    pthread_mutex_unlock(&g_stage_mu);
    return ok;
}

/* ======================================================================== */
/* The option table                                                          */
/* ======================================================================== */

enum { CMD_RECONSTRUCT = 1u, CMD_RENDER = 2u, CMD_INFO = 4u, CMD_DEMO = 8u, CMD_ALL = 15u };

typedef enum opt_kind {
    K_OUTPUT,      /* an output file; exts lists the extensions */
    K_OUTPUT_DIR,  /* the demo's output directory */
    K_INPUT,       /* an input constraint file */
    K_PARAM_REAL,  /* an engine parameter, a number */
    K_PARAM_INT,   /* an engine parameter, a whole number */
    K_PARAM_ENUM,  /* an engine parameter, one of choices */
    K_INIT,        /* one of choices, or FILE.vdb */
    K_CHOICE,      /* one of choices, not an engine parameter */
    K_SIZE,        /* WxH */
    K_VEC3,        /* X,Y,Z */
    K_REAL,        /* a number */
    K_FLAG,
    K_HELP
} opt_kind;

typedef enum opt_id {
    O_OUTPUT_VDB, O_OUTPUT_IMAGE, O_OUTPUT_DIR, O_MESH, O_REPORT, O_RENDER, O_CONSTRAINTS,
    O_RESOLUTION, O_VOXEL_SIZE, O_BAND, O_MARGIN, O_MEMORY_LIMIT, O_COARSE,
    O_INIT, O_INIT_ITERATIONS, O_CONVECT,
    O_ALPHA, O_ITERATIONS, O_TOLERANCE, O_SMOOTHING, O_POINT_TERM, O_BALL_RADIUS,
    O_POINT_WIDTH, O_WEIGHT_NORMAL, O_WEIGHT_POINT, O_CFL, O_STAGES, O_RECORD_EVERY,
    O_CLIP, O_SIZE, O_EYE, O_TARGET, O_UP, O_FOV, O_NO_MARKERS,
    O_THREADS, O_TIMINGS, O_QUIET, O_VERBOSE, O_HELP,
    O_COUNT
} opt_id;

static const char *const INIT_CHOICES[] = {"auto", "zhao", "sphere", "box", "plane", NULL};
static const char *const SMOOTH_CHOICES[] = {"auto", "area", "volume", NULL};
/* Indexed by the enum's values: vsi_point_term. */
static const char *const POINT_TERM_CHOICES[] = {"kernel", "paper", "zhao", "sample", NULL};
static const char *const CLIP_CHOICES[] = {"none", "hull", NULL}; /* = vsi_clip values */

typedef struct opt_spec {
    opt_id id;
    const char *name;    /* "--alpha" */
    const char *alias;   /* "-o", or NULL */
    const char *arg;     /* the value's name, NULL for a flag */
    unsigned commands;   /* CMD_* bits */
    const char *section;
    opt_kind kind;
    int param;           /* vsi_param, or -1 */
    const char *const *choices;
    const char *exts;    /* K_OUTPUT: accepted extensions, space-separated */
    const char *zero;    /* engine parameters: what 0 means, if special */
    const char *def;     /* default shown when not an engine parameter */
    const char *help;
} opt_spec;

#define R CMD_RECONSTRUCT
#define N CMD_RENDER
#define D CMD_DEMO
static const char S_OUT[] = "Outputs", S_GRID[] = "Grid", S_INIT[] = "Initial surface",
                  S_FLOW[] = "Flow (14)", S_PIC[] = "Mesh and picture", S_RUN[] = "Run";

static const opt_spec OPTIONS[] = {
    {O_OUTPUT_VDB, "--output", "-o", "OUT.vdb", R, S_OUT, K_OUTPUT, -1, NULL, ".vdb", NULL, NULL,
     "the level set: an OpenVDB file with one level-set grid named \"surface\" (required)"},
    {O_OUTPUT_IMAGE, "--output", "-o", "OUT.exr|OUT.png", N, S_OUT, K_OUTPUT, -1, NULL, ".exr .png",
     NULL, NULL, "the picture, EXR (half RGBA) or PNG by extension (required)"},
    {O_OUTPUT_DIR, "--output", "-o", "DIR", D, S_OUT, K_OUTPUT_DIR, -1, NULL, NULL, NULL, "out",
     "directory for demo.vdb, demo.ply, demo.json and demo.png; created if missing"},
    {O_MESH, "--mesh", NULL, "OUT.ply|OUT.obj", R, S_OUT, K_OUTPUT, -1, NULL, ".ply .obj", NULL,
     NULL, "also a triangle mesh of the surface, binary PLY or OBJ by extension"},
    {O_REPORT, "--report", NULL, "OUT.json", R, S_OUT, K_OUTPUT, -1, NULL, ".json", NULL, NULL,
     "also the JSON report: parameters, energies over time, every constraint's residual"},
    {O_RENDER, "--render", NULL, "OUT.exr|OUT.png", R, S_OUT, K_OUTPUT, -1, NULL, ".exr .png", NULL,
     NULL, "also a shaded picture of the surface with the constraints marked"},
    {O_CONSTRAINTS, "--constraints", NULL, "INPUT", N, S_OUT, K_INPUT, -1, NULL, NULL, NULL, NULL,
     "mark the constraints of this constraint file in the picture"},

    {O_RESOLUTION, "--resolution", NULL, "N", R | D, S_GRID, K_PARAM_INT, VSI_PARAM_RESOLUTION,
     NULL, NULL, NULL, NULL, "voxels across the longest side of the domain"},
    {O_VOXEL_SIZE, "--voxel-size", NULL, "H", R | D, S_GRID, K_PARAM_REAL, VSI_PARAM_VOXEL_SIZE,
     NULL, NULL, "from --resolution", NULL,
     "voxel size in world units, instead of --resolution"},
    {O_BAND, "--band", NULL, "V", R | D, S_GRID, K_PARAM_INT, VSI_PARAM_BAND_HALF_WIDTH, NULL, NULL,
     NULL, NULL, "half-width of the narrow band, in voxels"},
    {O_MARGIN, "--margin", NULL, "F", R | D, S_GRID, K_PARAM_REAL, VSI_PARAM_DOMAIN_MARGIN, NULL,
     NULL, NULL, NULL,
     "margin around the constraints when the file has no domain record, as a fraction of "
     "their largest extent"},
    {O_MEMORY_LIMIT, "--memory-limit", NULL, "MB", R | D, S_GRID, K_PARAM_REAL,
     VSI_PARAM_MEMORY_LIMIT_MB, NULL, NULL, "physical memory", NULL,
     "refuse problems estimated to need more memory than this"},
    {O_COARSE, "--coarse", NULL, "N", R | D, S_GRID, K_PARAM_INT, VSI_PARAM_COARSE_RESOLUTION,
     NULL, NULL, NULL, NULL,
     "coarse-to-fine: solve first at half the resolution, recursively, while that is at least "
     "N voxels across, each level starting from the coarser one (0: off)"},

    {O_INIT, "--init", NULL, "auto|zhao|sphere|box|plane|FILE.vdb", R | D, S_INIT, K_INIT,
     VSI_PARAM_INIT, INIT_CHOICES, NULL, NULL, NULL,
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
    {O_ITERATIONS, "--iterations", NULL, "N", R | D, S_FLOW, K_PARAM_INT,
     VSI_PARAM_MAX_ITERATIONS, NULL, NULL, NULL, NULL, "iteration cap of the flow"},
    {O_TOLERANCE, "--tolerance", NULL, "T", R | D, S_FLOW, K_PARAM_REAL, VSI_PARAM_TOLERANCE, NULL,
     NULL, NULL, NULL,
     "stop when the zero set's mean speed stays below T voxels per iteration (three "
     "records in a row; with --stages, the unpreconditioned speed per explicit step over "
     "30 explicit steps), or has stopped falling below 10 T ('settled')"},
    {O_SMOOTHING, "--smoothing", NULL, "auto|area|volume", R | D, S_FLOW, K_PARAM_ENUM,
     VSI_PARAM_SMOOTHING, SMOOTH_CHOICES, NULL, NULL, NULL,
     "the smoothing energy: area (mean-curvature motion, the paper), area at fixed volume, "
     "or auto (volume for a closed initial surface, area for an open one)"},
    {O_POINT_TERM, "--point-term", NULL, "sample|kernel|paper|zhao", R | D, S_FLOW, K_PARAM_ENUM,
     VSI_PARAM_POINT_TERM, POINT_TERM_CHOICES, NULL, NULL, NULL,
     "the point energy: sample (phi at the points (9), descended along the Gaussian "
     "delta_eps), kernel (phi read through the Gaussian), paper ((10)/(11) as written) or "
     "zhao (the distance potential (8))"},
    {O_BALL_RADIUS, "--ball-radius", NULL, "V", R | D, S_FLOW, K_PARAM_REAL,
     VSI_PARAM_BALL_RADIUS, NULL, NULL, NULL, NULL,
     "radius of the balls B_eps(x_i) of the normal constraints, in voxels"},
    {O_POINT_WIDTH, "--point-width", NULL, "V", R | D, S_FLOW, K_PARAM_REAL,
     VSI_PARAM_POINT_WIDTH, NULL, NULL, NULL, NULL,
     "standard deviation of the point Gaussians delta_eps, in voxels"},
    {O_WEIGHT_NORMAL, "--weight-normal", NULL, "W", R | D, S_FLOW, K_PARAM_REAL,
     VSI_PARAM_WEIGHT_NORMAL, NULL, NULL, NULL, NULL, "weight of the normal energy E_N in (13)"},
    {O_WEIGHT_POINT, "--weight-point", NULL, "W", R | D, S_FLOW, K_PARAM_REAL,
     VSI_PARAM_WEIGHT_POINT, NULL, NULL, NULL, NULL, "weight of the point energy E_P in (13)"},
    {O_CFL, "--cfl", NULL, "F", R | D, S_FLOW, K_PARAM_REAL, VSI_PARAM_CFL, NULL, NULL, NULL, NULL,
     "time step as a fraction of the explicit stability limit"},
    {O_STAGES, "--stages", NULL, "S", R | D, S_FLOW, K_PARAM_INT, VSI_PARAM_MAX_STAGES, NULL,
     NULL, NULL, NULL,
     "largest number of stages of an iteration: with S > 1 an iteration is one "
     "Runge-Kutta-Legendre super-step of the preconditioned flow (every term in every "
     "stage, slowed on the normal balls and the point supports to the smoothing's "
     "stiffness), as long as (S^2+S)/2 explicit steps, S adapted to the motion of the "
     "zero set (1: explicit steps); check the point residuals (docs/method.md)"},
    {O_RECORD_EVERY, "--record-every", NULL, "N", R | D, S_FLOW, K_PARAM_INT,
     VSI_PARAM_RECORD_EVERY, NULL, NULL, NULL, NULL,
     "record the energies every N iterations (the report's history)"},

    {O_CLIP, "--clip", NULL, "hull|none", R | D, S_PIC, K_CHOICE, -1, CLIP_CHOICES, NULL, NULL,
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

    {O_THREADS, "--threads", NULL, "N", R | D, S_RUN, K_PARAM_INT, VSI_PARAM_THREADS, NULL, NULL,
     "all cores", NULL, "worker threads"},
    {O_TIMINGS, "--timings", NULL, NULL, R | D, S_RUN, K_FLAG, -1, NULL, NULL, NULL, NULL,
     "also record what varies from run to run in the report and the .vdb: wall-clock times, "
     "thread and core counts, the full command line (without it, the same input and options "
     "give byte-identical outputs whatever --threads)"},
    {O_QUIET, "--quiet", "-q", NULL, R | N | D, S_RUN, K_FLAG, -1, NULL, NULL, NULL, NULL,
     "print nothing but errors"},
    {O_VERBOSE, "--verbose", "-v", NULL, R | N | D, S_RUN, K_FLAG, -1, NULL, NULL, NULL, NULL,
     "also print the stage timings, the full summary and every constraint's residual"},
    {O_HELP, "--help", "-h", NULL, CMD_ALL, S_RUN, K_HELP, -1, NULL, NULL, NULL, NULL,
     "print this help and exit"},
};
#undef R
#undef N
#undef D
enum { NOPTIONS = (int)(sizeof OPTIONS / sizeof OPTIONS[0]) };

typedef struct cmd_spec {
    const char *name;
    unsigned bit;
    const char *usage;
    const char *summary;
    const char *description;
} cmd_spec;

static const cmd_spec COMMANDS[] = {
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
    {"info", CMD_INFO, "vsi info FILE.vdb",
     "describe a .vdb file", "Prints the grids of FILE.vdb: class, voxel size, active voxels, "
     "bounds and metadata."},
    {"demo", CMD_DEMO, "vsi demo [-o DIR] [options]",
     "run the shipped example end to end",
     "Reconstructs the shipped example examples/object.txt (an ellipsoid seen through 22 points "
     "and 25 camera-flash highlights, as in the paper's Figure 2) with the options given and "
     "writes DIR/demo.vdb, demo.ply, "
     "demo.json and demo.png."},
};
enum { NCOMMANDS = (int)(sizeof COMMANDS / sizeof COMMANDS[0]) };

/* ---- help --------------------------------------------------------------- */

/* Prints text from column `col`, wrapped at 79 columns, continuing at `indent`. */
static void print_wrapped(FILE *f, const char *text, int col, int indent)
{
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

static void fmt_number(char *buf, size_t n, double v, int integer)
{
    if (integer)
        snprintf(buf, n, "%.0f", v);
    else
        snprintf(buf, n, "%g", v);
}

/* "range [lo, hi], default X" for an option, from the table and the library. */
static void option_defaults(const opt_spec *o, char *buf, size_t n)
{
    buf[0] = '\0';
    if (o->param >= 0) {
        double lo = 0, hi = 0, def = 0;
        if (vsi_param_bounds((vsi_param)o->param, &lo, &hi, &def) != VSI_OK) return;
        char slo[32], shi[32], sdef[64];
        int integer = o->kind == K_PARAM_INT;
        if (o->choices) {
            int idx = (int)def;
            int count = 0;
            while (o->choices[count]) count++;
            snprintf(sdef, sizeof sdef, "%s", idx >= 0 && idx < count ? o->choices[idx] : "?");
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

static void print_option_help(FILE *f, const opt_spec *o)
{
    char head[160];
    if (o->alias)
        snprintf(head, sizeof head, "  %s, %s%s%s", o->alias, o->name, o->arg ? " " : "",
                 o->arg ? o->arg : "");
    else
        snprintf(head, sizeof head, "      %s%s%s", o->name, o->arg ? " " : "",
                 o->arg ? o->arg : "");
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

static void print_command_help(FILE *f, const cmd_spec *c)
{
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
    print_wrapped(f, "Exit status: 0 success, 2 usage or input error, 1 failure while running, "
                     "130 interrupted.", 0, 0);
}

static void print_global_help(FILE *f)
{
    fprintf(f, "vsi %s - variational surface interpolation from sparse point and normal data\n\n",
            vsi_version_string());
    fputs("Usage: vsi COMMAND [options]\n\nCommands:\n", f);
    for (int i = 0; i < NCOMMANDS; i++) fprintf(f, "  %-13s %s\n", COMMANDS[i].name, COMMANDS[i].summary);
    fputs("\nOptions:\n"
          "  -h, --help    print this help (with a command: that command's options)\n"
          "      --version print the versions of vsi, OpenVDB and the .vdb file format\n"
          "\n",
          f);
    print_wrapped(f, "Run 'vsi COMMAND --help' for a command's options. The constraint file "
                     "format, the outputs, progress and signals are described in docs/cli.md.",
                  0, 0);
    print_wrapped(f, "Exit status: 0 success, 2 usage or input error, 1 failure while running, "
                     "130 interrupted.", 0, 0);
}

static void print_version(void)
{
    printf("vsi %s\n", vsi_version_string());
    if (strcmp(vsi_version_string(), VSI_VERSION_STRING) != 0)
        printf("  (built against vsi.h %s)\n", VSI_VERSION_STRING);
    printf("OpenVDB %s\n", vsi_openvdb_version());
    printf(".vdb file format %s\n", vsi_openvdb_file_version());
}

/* ---- parsing the command line ------------------------------------------- */

typedef struct args {
    const cmd_spec *cmd;
    const char *val[O_COUNT];
    int given[O_COUNT];
    int at[O_COUNT];   /* index in argv (after the command) of the given option */
    int span[O_COUNT]; /* 1, or 2 with its value as the next argument */
    const char *pos[8];
    int npos;
    int help;
} args;

static const opt_spec *find_option(const char *name, unsigned cmdbit, unsigned *other_cmds)
{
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

static void command_list(unsigned bits, char *buf, size_t n)
{
    buf[0] = '\0';
    for (int i = 0; i < NCOMMANDS; i++) {
        if (!(bits & COMMANDS[i].bit)) continue;
        size_t l = strlen(buf);
        snprintf(buf + l, n - l, "%s%s", l ? ", " : "", COMMANDS[i].name);
    }
}

static int parse_args(const cmd_spec *cmd, int argc, char **argv, args *a, char *err, size_t n)
{
    memset(a, 0, sizeof *a);
    a->cmd = cmd;
    int only_positional = 0;
    for (int i = 0; i < argc; i++) {
        const char *s = argv[i];
        if (only_positional || s[0] != '-' || s[1] == '\0') {
            if (a->npos == (int)(sizeof a->pos / sizeof a->pos[0])) {
                errf(err, n, "too many arguments");
                return 0;
            }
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
                errf(err, n, "option '%s' does not apply to 'vsi %s' (it is an option of: %s)", name,
                     cmd->name, cl);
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
                errf(err, n, "option '%s' needs a value %s", name, o->arg);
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

static int parse_real(const char *opt, const char *s, double *out, char *err, size_t n)
{
    switch (vsi_parse_number(s, out)) {
    case VSI_NUMBER_OK: return 1;
    case VSI_NUMBER_NOT_FINITE: errf(err, n, "%s '%s': not a finite number", opt, s); return 0;
    case VSI_NUMBER_RANGE: errf(err, n, "%s '%s': out of range (|x| > 1e15)", opt, s); return 0;
    case VSI_NUMBER_NOT_DECIMAL: errf(err, n, "%s '%s': not a decimal number", opt, s); return 0;
    default: errf(err, n, "%s '%s': not a number", opt, s); return 0;
    }
}

static int parse_int(const char *opt, const char *s, long *out, char *err, size_t n)
{
    double v;
    if (!parse_real(opt, s, &v, err, n)) return 0;
    if (v != floor(v) || fabs(v) > 2147483647.0) {
        errf(err, n, "%s '%s': not a whole number", opt, s);
        return 0;
    }
    *out = (long)v;
    return 1;
}

static int choice_index(const char *const *choices, const char *s)
{
    for (int i = 0; choices[i]; i++)
        if (strcmp(choices[i], s) == 0) return i;
    return -1;
}

/* "a, b or c" (with `last`, if not NULL, as the final alternative). */
static void choices_text(const char *const *choices, const char *last, char *buf, size_t n)
{
    buf[0] = '\0';
    int count = 0;
    while (choices[count]) count++;
    int total = count + (last ? 1 : 0);
    for (int i = 0; i < total; i++) {
        size_t l = strlen(buf);
        snprintf(buf + l, n - l, "%s%s", i == 0 ? "" : i == total - 1 ? " or " : ", ",
                 i < count ? choices[i] : last);
    }
}

static int parse_vec3(const char *opt, const char *s, double v[3], char *err, size_t n)
{
    char buf[256];
    if (strlen(s) >= sizeof buf) {
        errf(err, n, "%s: value too long", opt);
        return 0;
    }
    strcpy(buf, s);
    char *parts[3];
    int k = 0;
    char *p = buf;
    for (;;) {
        if (k == 3) {
            errf(err, n, "%s '%s': expected three numbers X,Y,Z", opt, s);
            return 0;
        }
        parts[k++] = p;
        char *c = strchr(p, ',');
        if (!c) break;
        *c = '\0';
        p = c + 1;
    }
    if (k != 3) {
        errf(err, n, "%s '%s': expected three numbers X,Y,Z", opt, s);
        return 0;
    }
    for (int i = 0; i < 3; i++)
        if (!parse_real(opt, parts[i], &v[i], err, n)) return 0;
    return 1;
}

enum { MAX_IMAGE_SIDE = 16384 };

static int parse_size(const char *opt, const char *s, int *w, int *h, char *err, size_t n)
{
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
                           size_t n)
{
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
static void dir_of(const char *path, char *dir, size_t n)
{
    const char *slash = strrchr(path, '/');
    if (!slash)
        snprintf(dir, n, ".");
    else if (slash == path)
        snprintf(dir, n, "/");
    else
        snprintf(dir, n, "%.*s", (int)(slash - path), path);
}

static int check_dir_writable(const char *opt, const char *path, const char *dir, char *err,
                              size_t n)
{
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

static int check_output_file(const char *opt, const char *path, const char *exts, char *err,
                             size_t n)
{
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

static int check_input_file(const char *what, const char *path, char *err, size_t n)
{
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
static int make_dirs(const char *dir, char *err, size_t n)
{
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

/* ======================================================================== */
/* Running                                                                   */
/* ======================================================================== */

typedef struct run_cfg {
    const char *command;
    const char *input;       /* constraint file */
    const char *out_vdb, *out_mesh, *out_report, *out_render;
    const char *init_vdb;    /* --init FILE.vdb */
    vsi_clip clip;
    vsi_render_options ropt;
    int quiet, verbose;
    int timings;             /* --timings: VSI_WRITE_TIMINGS and the run's own facts */
    int argc;
    char **argv;
    /* The options that change how the program runs but not what it writes
     * (--threads, --timings, --quiet, --verbose): where they are in argv
     * (index, count; count 0 if not given). The report's argv leaves them out
     * unless --timings. */
    int run_only_at[4], run_only_span[4];
} run_cfg;

/* Options common to reconstruct, render and demo: the picture, verbosity. */
static int validate_common(const args *a, run_cfg *cfg, char *err, size_t n)
{
    cfg->quiet = a->given[O_QUIET];
    cfg->verbose = a->given[O_VERBOSE];
    cfg->timings = a->given[O_TIMINGS];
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
            errf(err, n, "--up must not be zero or along the view direction (--target minus --eye)");
            return 0;
        }
        cfg->ropt.has_camera = 1;
    }
    if (a->given[O_NO_MARKERS]) cfg->ropt.draw_constraints = 0;
    return 1;
}

/* The engine options onto the problem, each value checked by vsi_set_param. */
static int apply_engine_options(const args *a, vsi_problem *p, run_cfg *cfg, char *err, size_t n)
{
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
            int idx = choice_index(o->choices, v);
            if (idx < 0 && o->kind == K_INIT && ends_with_ci(v, ".vdb")) {
                if (!check_input_file("--init", v, err, n)) return 0;
                cfg->init_vdb = v;
                continue;
            }
            if (idx < 0) {
                char ch[128];
                choices_text(o->choices, o->kind == K_INIT ? "a FILE.vdb" : NULL, ch, sizeof ch);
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
    if (a->given[O_CLIP]) {
        int idx = choice_index(CLIP_CHOICES, a->val[O_CLIP]);
        if (idx < 0) {
            errf(err, n, "--clip '%s': expected hull or none", a->val[O_CLIP]);
            return 0;
        }
        cfg->clip = (vsi_clip)idx;
    }
    return 1;
}

/* ---- progress ----------------------------------------------------------- */

typedef struct progress_state {
    int quiet, verbose, tty;
    double last_print;
    int last_decile;
    int stage, started;
    double stage_start;
    int stage_it0;
    int line_open; /* a live line is on the terminal */
    double init_seen_seconds;
} progress_state;

static void format_eta(char *buf, size_t n, double seconds)
{
    if (!(seconds >= 0) || seconds > 1e7)
        snprintf(buf, n, "?");
    else if (seconds < 60)
        snprintf(buf, n, "%.0fs", seconds);
    else if (seconds < 3600)
        snprintf(buf, n, "%dm%02ds", (int)(seconds / 60), (int)fmod(seconds, 60));
    else
        snprintf(buf, n, "%dh%02dm", (int)(seconds / 3600), (int)fmod(seconds / 60, 60));
}

static int on_progress(const vsi_progress *info, void *user)
{
    progress_state *ps = user;
    if (atomic_load(&g_signal)) return 1;
    if (ps->quiet || !info) return 0;
    double t = info->elapsed_seconds;
    if (!ps->started || (int)info->stage != ps->stage) {
        if (ps->started && ps->verbose && ps->stage == VSI_STAGE_INIT) {
            if (ps->line_open) fputs("\r\033[K", stderr);
            ps->line_open = 0;
            fprintf(stderr, "vsi: initial surface built in %.2f s\n", t - ps->stage_start);
        }
        ps->started = 1;
        ps->stage = (int)info->stage;
        ps->stage_start = t;
        ps->stage_it0 = info->iteration;
        ps->last_decile = -1;
        ps->last_print = -1e9;
    }
    int it = info->iteration, max = info->max_iterations;
    const char *stage = info->stage == VSI_STAGE_INIT ? "init" : "flow";
    /* Time per iteration since this stage's first report (iteration 0 of
     * the stage includes its setup). The ETA is to the cap: an upper bound,
     * as the flow usually settles before. */
    char eta[32];
    if (it - ps->stage_it0 >= 1)
        format_eta(eta, sizeof eta,
                   (t - ps->stage_start) / (double)(it - ps->stage_it0) *
                       (double)(max > it + 1 ? max - it - 1 : 0));
    else
        snprintf(eta, sizeof eta, "?");
    char rays[32] = "";
    if (info->rays_total > 0) snprintf(rays, sizeof rays, "  rays %d/%d", info->rays_hit, info->rays_total);
    /* The main flow's speed is the mean over the zero set, what --tolerance
     * is compared with (the largest jumps as ray hits cross voxels); the
     * initial surface's flow has only its largest. */
    const int flow = info->stage == VSI_STAGE_FLOW;
    const double speed = flow ? info->mean_speed : info->max_speed;
    const char *what = flow ? "mean speed" : "max speed";
    if (ps->tty) {
        if (t - ps->last_print < 0.1 && it + 1 < max) return 0;
        ps->last_print = t;
        /* One terminal row, or the \r would only rewind its last one. */
        char line[256];
        int n = snprintf(line, sizeof line, "%s %d/%d  E %.4g  %s %.3g vox/it%s  ETA<=%s", stage,
                         it + 1, max, info->e_total, what, speed, rays, eta);
        struct winsize ws;
        int cols = ioctl(STDERR_FILENO, TIOCGWINSZ, &ws) == 0 && ws.ws_col > 0 ? ws.ws_col : 80;
        if (n > cols - 1) n = cols - 1;
        if (n < 0) n = 0;
        fprintf(stderr, "\r%.*s\033[K", n, line);
        fflush(stderr);
        ps->line_open = 1;
    } else {
        int decile = max > 0 ? (int)(10.0 * (double)(it + 1) / (double)max) : 0;
        /* every 2 s, and at each tenth of the cap (but not more than twice a second) */
        if (t - ps->last_print < 2.0 && (decile == ps->last_decile || t - ps->last_print < 0.5))
            return 0;
        ps->last_print = t;
        ps->last_decile = decile;
        fprintf(stderr, "vsi: %s %d/%d  E %.6g  %s %.4g vox/it%s  %.1fs  ETA<=%s\n", stage,
                it + 1, max, info->e_total, what, speed, rays, t, eta);
    }
    return 0;
}

static void progress_end(progress_state *ps)
{
    if (ps->line_open) {
        fputs("\r\033[K", stderr);
        fflush(stderr);
        ps->line_open = 0;
    }
}

/* ---- the report's run object -------------------------------------------- */

static char *build_run_json(const run_cfg *cfg, const vsi_problem *p, const vsi_parse_info *info,
                            int interrupted_sig)
{
    sbuf b = {0};
    sb_puts(&b, "{\"command\": ");
    sb_json_string(&b, cfg->command);
    sb_puts(&b, ", \"input\": ");
    sb_json_string(&b, cfg->input);
    /* Without --timings, only what the outputs are a function of: argv
     * without the run-only options, no thread or core count. */
    sb_puts(&b, ", \"argv\": [");
    int nargs = 0;
    for (int i = 0; i < cfg->argc; i++) {
        int hide = 0;
        for (int k = 0; k < 4 && !cfg->timings; k++)
            if (i >= cfg->run_only_at[k] && i < cfg->run_only_at[k] + cfg->run_only_span[k])
                hide = 1;
        if (hide) continue;
        if (nargs++) sb_puts(&b, ", ");
        sb_json_string(&b, cfg->argv[i]);
    }
    sb_puts(&b, "]");
    if (cfg->timings) {
        sb_printf(&b, ", \"threads\": %.0f", vsi_get_param(p, VSI_PARAM_THREADS));
        long cores = sysconf(_SC_NPROCESSORS_ONLN);
        sb_printf(&b, ", \"cores\": %ld", cores > 0 ? cores : 0L);
    }
    sb_puts(&b, ", \"outputs\": {");
    const char *names[4] = {"vdb", "mesh", "report", "render"};
    const char *paths[4] = {cfg->out_vdb, cfg->out_mesh, cfg->out_report, cfg->out_render};
    int first = 1;
    for (int i = 0; i < 4; i++) {
        if (!paths[i]) continue;
        sb_printf(&b, "%s\"%s\": ", first ? "" : ", ", names[i]);
        sb_json_string(&b, paths[i]);
        first = 0;
    }
    sb_puts(&b, "}");
    if (cfg->init_vdb) {
        sb_puts(&b, ", \"init_vdb\": ");
        sb_json_string(&b, cfg->init_vdb);
    }
    if (info && info->lines) {
        sb_puts(&b, ", \"constraint_lines\": [");
        for (size_t k = 0; k < info->count; k++) sb_printf(&b, "%s%zu", k ? ", " : "", info->lines[k]);
        sb_puts(&b, "]");
        if (info->domain_line) sb_printf(&b, ", \"domain_line\": %zu", info->domain_line);
    }
    if (interrupted_sig)
        sb_printf(&b, ", \"interrupted\": true, \"signal\": \"%s\"}", signal_name(interrupted_sig));
    else
        sb_puts(&b, ", \"interrupted\": false}");
    if (b.oom) {
        free(b.s);
        return NULL;
    }
    return b.s;
}

static const char *kind_name(vsi_constraint_kind k)
{
    switch (k) {
    case VSI_POINT: return "point";
    case VSI_NORMAL: return "normal";
    case VSI_SPECULAR: return "specular";
    case VSI_CONTOUR: return "contour";
    }
    return "?";
}

static size_t line_of(const vsi_parse_info *info, size_t i)
{
    if (!info->lines || i < info->first_index || i - info->first_index >= info->count) return 0;
    return info->lines[i - info->first_index];
}

/* Warnings (rays that miss) and, with --verbose, every residual. */
static void print_residuals(const run_cfg *cfg, const vsi_result *r, const vsi_parse_info *info)
{
    if (cfg->quiet) return;
    size_t n = vsi_result_residual_count(r);
    size_t missed = 0;
    for (size_t i = 0; i < n; i++) {
        vsi_residual res;
        if (vsi_result_residual(r, i, &res) != VSI_OK) continue;
        size_t line = line_of(info, i);
        if (cfg->verbose) {
            if (res.kind == VSI_POINT)
                fprintf(stderr, "vsi:   %s:%zu point: phi %+.4f voxels\n", cfg->input, line,
                        res.phi_voxels);
            else if (res.hit)
                fprintf(stderr, "vsi:   %s:%zu %s: hit at depth %.6g, normal off by %.3f deg\n",
                        cfg->input, line, kind_name(res.kind), res.depth, res.angle_deg);
            else
                fprintf(stderr, "vsi:   %s:%zu %s: the ray misses the surface\n", cfg->input, line,
                        kind_name(res.kind));
        }
        if (res.kind != VSI_POINT && !res.hit) {
            if (!cfg->verbose && missed < 10)
                fprintf(stderr,
                        "vsi: warning: %s:%zu: the %s ray misses the surface; this constraint had "
                        "no effect\n",
                        cfg->input, line, kind_name(res.kind));
            missed++;
        }
    }
    if (!cfg->verbose && missed > 10)
        fprintf(stderr, "vsi: warning: ... and %zu more rays miss the surface\n", missed - 10);
}

static void print_summary(const run_cfg *cfg, const vsi_summary *s, int sig)
{
    if (cfg->quiet) return;
    char stop[64];
    if (s->stop_reason == VSI_STOP_CANCELLED && sig)
        snprintf(stop, sizeof stop, "cancelled (%s)", signal_name(sig));
    else
        snprintf(stop, sizeof stop, "%s", vsi_stop_reason_string(s->stop_reason));
    char angles[96];
    if (s->rays_total == 0)
        snprintf(angles, sizeof angles, "no normal constraints");
    else if (s->rays_hit == 0)
        snprintf(angles, sizeof angles, "normal error n/a (no ray hits the surface)");
    else
        snprintf(angles, sizeof angles, "normal error mean %.2f deg, max %.2f deg",
                 s->mean_angle_deg, s->max_angle_deg);
    char init[64] = "";
    if (s->init_iterations > 0)
        snprintf(init, sizeof init, " (after %d of the initial surface)", s->init_iterations);
    fprintf(stderr,
            "vsi: %d iterations%s, %s; max point residual %.3g voxels; %s; rays hit %d/%d; %.2f s\n",
            s->iterations, init, stop, s->max_point_residual_voxels, angles, s->rays_hit,
            s->rays_total, now_seconds() - g_start_time);
    if (cfg->verbose) {
        const char *init_names[] = {"auto", "zhao", "sphere", "box", "plane", "user"};
        const char *smooth_names[] = {"auto", "area", "volume"};
        int iu = (int)s->init_used, su = (int)s->smoothing_used;
        fprintf(stderr, "vsi:   initial surface %s (%d iterations, %.2f s); flow %.2f s\n",
                iu >= 0 && iu <= 5 ? init_names[iu] : "?", s->init_iterations, s->seconds_init,
                s->seconds_flow);
        fprintf(stderr, "vsi:   smoothing %s; voxel size %.6g; domain [%g, %g, %g] - [%g, %g, %g]\n",
                su >= 0 && su <= 2 ? smooth_names[su] : "?", s->voxel_size, s->domain_min[0],
                s->domain_min[1], s->domain_min[2], s->domain_max[0], s->domain_max[1],
                s->domain_max[2]);
        fprintf(stderr, "vsi:   %llu active voxels, %.1f MB; E %.6g (E_N %.6g, E_P %.6g, "
                        "area %.6g); volume %.6g\n",
                (unsigned long long)s->active_voxels, (double)s->grid_bytes / 1048576.0,
                s->e_total, s->e_normal, s->e_point, s->area, s->volume);
    }
}

/* Writes every requested output from r (staged, then all renamed). */
static int write_outputs(const run_cfg *cfg, const vsi_result *r, const char *run_json)
{
    char err[PATH_MAX + 512];
    const char *file = NULL;
    double t0;
    struct {
        const char *path;
        const char *what;
    } outs[4] = {{cfg->out_vdb, "level set"}, {cfg->out_mesh, "mesh"},
                 {cfg->out_render, "picture"}, {cfg->out_report, "report"}};
    for (int i = 0; i < 4; i++) {
        if (!outs[i].path) continue;
        if (!stage_open(outs[i].path, &file, err, sizeof err)) {
            fail_msg("%s", err);
            discard_stages();
            return 0;
        }
        t0 = now_seconds();
        vsi_status st;
        const unsigned flags = cfg->timings ? VSI_WRITE_TIMINGS : 0u;
        if (i == 0)
            st = vsi_result_write_vdb_ex(r, file, flags);
        else if (i == 1)
            st = vsi_result_write_mesh(r, file, cfg->clip);
        else if (i == 2)
            st = vsi_result_render(r, file, &cfg->ropt);
        else
            st = vsi_result_write_report_ex(r, file, run_json, flags);
        if (st != VSI_OK) {
            fail_msg("cannot write the %s %s: %s", outs[i].what, outs[i].path,
                     lib_error(file, outs[i].path));
            discard_stages();
            return 0;
        }
        if (cfg->verbose)
            fprintf(stderr, "vsi: %s written in %.2f s\n", outs[i].path, now_seconds() - t0);
    }
    if (!commit_stages(err, sizeof err)) {
        fail_msg("%s", err);
        return 0;
    }
    return 1;
}

/* Parse, solve, write: reconstruct and demo. Takes ownership of p. */
static int run_reconstruct(const run_cfg *cfg, vsi_problem *p)
{
    char err[2048];
    int code = 0;
    vsi_result *r = NULL;
    char *run_json = NULL;
    vsi_parse_info info;
    memset(&info, 0, sizeof info);

    double t0 = now_seconds();
    unsigned flags = cfg->init_vdb ? VSI_PARSE_ALLOW_NO_POINTS : 0u;
    vsi_status st = vsi_parse_file_ex(cfg->input, flags, p, &info, err, sizeof err);
    if (st != VSI_OK) {
        if (ends_with_ci(cfg->input, ".vdb") && strstr(err, "binary data"))
            fail_msg("%s; INPUT is a constraint file (text); a .vdb level set can be the initial "
                     "surface, with --init FILE.vdb",
                     err);
        else
            fail_msg("%s", err);
        code = EXIT_USAGE;
        goto done;
    }
    if (cfg->verbose)
        fprintf(stderr,
                "vsi: %s: %zu constraints (%zu points, %zu normals, %zu specular, %zu contour)%s "
                "read in %.3f s\n",
                cfg->input, info.count, info.points, info.normals, info.speculars, info.contours,
                info.domain_line ? ", a domain" : "", now_seconds() - t0);
    if (cfg->init_vdb && vsi_set_init_vdb(p, cfg->init_vdb) != VSI_OK) {
        fail_msg("--init '%s': %s", cfg->init_vdb, lib_error(NULL, NULL));
        code = EXIT_USAGE;
        goto done;
    }
    if (atomic_load(&g_signal)) {
        fail_msg("interrupted (%s) before the solve started; nothing written",
                 signal_name(atomic_load(&g_signal)));
        code = EXIT_INTERRUPTED;
        goto done;
    }

    progress_state ps;
    memset(&ps, 0, sizeof ps);
    ps.quiet = cfg->quiet;
    ps.verbose = cfg->verbose;
    ps.tty = isatty(STDERR_FILENO);
    atomic_store(&g_phase, PHASE_SOLVE);
    st = vsi_solve(p, on_progress, &ps, &r);
    atomic_store(&g_phase, PHASE_WRITE);
    progress_end(&ps);
    if (st != VSI_OK) {
        const char *msg = vsi_last_error();
        vsi_summary s;
        if (r && vsi_result_summary(r, &s) == VSI_OK && s.fault[0] && st == VSI_ERR_NUMERICAL) {
            /* Keep the last good state: the outputs are written from it and
             * the report says stop_reason "fault" with the message. */
            run_json = build_run_json(cfg, p, &info, 0);
            const int wrote = run_json && write_outputs(cfg, r, run_json);
            /* A vanished surface is the model, not the step: Zhao's term
             * (8) shrinks what few points do not hold. */
            const int vanished = strstr(s.fault, "vanished") != NULL;
            fail_msg("the flow failed after %d iterations: %s; %s (%s)", s.iterations, s.fault,
                     wrote ? "the outputs hold the last good state" : "nothing written",
                     vanished ? "the smoothing and the point term shrank it: try a larger "
                                "--weight-point, or --point-term sample"
                              : "try a smaller --cfl or a larger --alpha");
        } else
            fail_msg("%s", msg && *msg ? msg : vsi_status_string(st));
        /* A problem refused before any work (bad input, or a grid whose
         * memory estimate exceeds the limit) is an input error. */
        code = (st == VSI_ERR_INVALID_ARGUMENT || (st == VSI_ERR_OUT_OF_MEMORY && !r))
                   ? EXIT_USAGE
                   : EXIT_RUN_FAILED;
        goto done;
    }
    vsi_summary sum;
    if (vsi_result_summary(r, &sum) != VSI_OK) {
        fail_msg("%s", vsi_last_error());
        code = EXIT_RUN_FAILED;
        goto done;
    }
    int sig = atomic_load(&g_signal);
    int cancelled = sum.stop_reason == VSI_STOP_CANCELLED;
    run_json = build_run_json(cfg, p, &info, cancelled ? (sig ? sig : SIGINT) : 0);
    if (!run_json) {
        fail_msg("out of memory");
        code = EXIT_RUN_FAILED;
        goto done;
    }
    if (!write_outputs(cfg, r, run_json)) {
        code = EXIT_RUN_FAILED;
        goto done;
    }
    print_residuals(cfg, r, &info);
    print_summary(cfg, &sum, sig);
    sig = atomic_load(&g_signal);
    if (sig) {
        if (!cfg->quiet)
            fprintf(stderr, "vsi: interrupted (%s); the outputs hold the state %s\n",
                    signal_name(sig), cancelled ? "at the stop" : "of the finished solve");
        code = EXIT_INTERRUPTED;
    }
done:
    free(run_json);
    vsi_parse_info_free(&info);
    vsi_result_free(r);
    vsi_problem_free(p);
    return code;
}

/* ---- commands ----------------------------------------------------------- */

static int usage_error(const cmd_spec *c, const char *msg)
{
    fail_msg("%s", msg);
    if (c)
        fprintf(stderr, "usage: %s\n(see 'vsi %s --help')\n", c->usage, c->name);
    else
        fputs("usage: vsi COMMAND [options]  (see 'vsi --help')\n", stderr);
    return EXIT_USAGE;
}

static int cmd_reconstruct(const args *a, int argc, char **argv)
{
    char err[PATH_MAX + 512];
    run_cfg cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.command = "reconstruct";
    cfg.argc = argc;
    cfg.argv = argv;
    if (a->npos == 0) return usage_error(a->cmd, "missing INPUT (a constraint file)");
    if (a->npos > 1) {
        errf(err, sizeof err, "unexpected argument '%s'", a->pos[1]);
        return usage_error(a->cmd, err);
    }
    cfg.input = a->pos[0];
    if (!a->given[O_OUTPUT_VDB]) return usage_error(a->cmd, "missing -o OUT.vdb");
    if (!check_input_file("INPUT", cfg.input, err, sizeof err)) return usage_error(a->cmd, err);

    struct {
        opt_id id;
        const char **dst;
    } outs[] = {{O_OUTPUT_VDB, &cfg.out_vdb}, {O_MESH, &cfg.out_mesh},
                {O_REPORT, &cfg.out_report}, {O_RENDER, &cfg.out_render}};
    for (size_t i = 0; i < sizeof outs / sizeof outs[0]; i++) {
        if (!a->given[outs[i].id]) continue;
        const opt_spec *o = NULL;
        for (int k = 0; k < NOPTIONS; k++)
            if (OPTIONS[k].id == outs[i].id) o = &OPTIONS[k];
        if (!check_output_file(outs[i].id == O_OUTPUT_VDB ? "-o" : o->name, a->val[outs[i].id],
                               o->exts, err, sizeof err))
            return usage_error(a->cmd, err);
        *outs[i].dst = a->val[outs[i].id];
    }
    if (!validate_common(a, &cfg, err, sizeof err)) return usage_error(a->cmd, err);
    if (a->given[O_CLIP] && !a->given[O_MESH])
        return usage_error(a->cmd, "--clip applies to the mesh, and no --mesh is given");
    static const opt_id picture_opts[] = {O_SIZE, O_EYE, O_TARGET, O_UP, O_FOV, O_NO_MARKERS};
    for (size_t i = 0; i < sizeof picture_opts / sizeof picture_opts[0]; i++) {
        if (a->given[picture_opts[i]] && !a->given[O_RENDER]) {
            const char *name = "?";
            for (int k = 0; k < NOPTIONS; k++)
                if (OPTIONS[k].id == picture_opts[i]) name = OPTIONS[k].name;
            errf(err, sizeof err, "%s applies to the picture, and no --render is given", name);
            return usage_error(a->cmd, err);
        }
    }
    vsi_problem *p = vsi_problem_new();
    if (!p) {
        fail_msg("out of memory");
        return EXIT_RUN_FAILED;
    }
    if (!apply_engine_options(a, p, &cfg, err, sizeof err)) {
        vsi_problem_free(p);
        return usage_error(a->cmd, err);
    }
    g_quiet_signals = cfg.quiet;
    return run_reconstruct(&cfg, p);
}

/* The shipped example: beside the executable (build or install tree), else
 * in the source tree it was built from. */
static int find_example(const char *name, char *out, size_t n, char *tried, size_t tn)
{
    char exe[PATH_MAX];
    ssize_t len = readlink("/proc/self/exe", exe, sizeof exe - 1);
    const char *cands[4];
    char c1[PATH_MAX + 64], c2[PATH_MAX + 64], c3[PATH_MAX + 64];
    int nc = 0;
    if (len > 0) {
        exe[len] = '\0';
        char *slash = strrchr(exe, '/');
        if (slash) *slash = '\0';
        snprintf(c1, sizeof c1, "%s/../examples/%s", exe, name);
        snprintf(c2, sizeof c2, "%s/../share/vsi/examples/%s", exe, name);
        snprintf(c3, sizeof c3, "%s/examples/%s", exe, name);
        cands[nc++] = c1;
        cands[nc++] = c2;
        cands[nc++] = c3;
    }
#ifdef VSI_SOURCE_DIR
    static char c4[PATH_MAX + 64];
    snprintf(c4, sizeof c4, "%s/examples/%s", VSI_SOURCE_DIR, name);
    cands[nc++] = c4;
#endif
    tried[0] = '\0';
    for (int i = 0; i < nc; i++) {
        struct stat sb;
        if (stat(cands[i], &sb) == 0 && S_ISREG(sb.st_mode) && access(cands[i], R_OK) == 0) {
            snprintf(out, n, "%s", cands[i]);
            return 1;
        }
        size_t l = strlen(tried);
        snprintf(tried + l, tn - l, "%s%s", l ? ", " : "", cands[i]);
    }
    return 0;
}

static int cmd_demo(const args *a, int argc, char **argv)
{
    char err[PATH_MAX + 512];
    static char input[PATH_MAX + 64], tried[4 * PATH_MAX], o_vdb[PATH_MAX], o_ply[PATH_MAX],
        o_json[PATH_MAX], o_png[PATH_MAX];
    run_cfg cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.command = "demo";
    cfg.argc = argc;
    cfg.argv = argv;
    if (a->npos > 0) {
        errf(err, sizeof err, "unexpected argument '%s'", a->pos[0]);
        return usage_error(a->cmd, err);
    }
    if (!validate_common(a, &cfg, err, sizeof err)) return usage_error(a->cmd, err);
    const char *dir = a->given[O_OUTPUT_DIR] ? a->val[O_OUTPUT_DIR] : "out";
    if (!*dir) return usage_error(a->cmd, "-o: empty directory name");
    if (strlen(dir) > PATH_MAX - 64) return usage_error(a->cmd, "-o: path too long");
    vsi_problem *p = vsi_problem_new();
    if (!p) {
        fail_msg("out of memory");
        return EXIT_RUN_FAILED;
    }
    if (!apply_engine_options(a, p, &cfg, err, sizeof err)) {
        vsi_problem_free(p);
        return usage_error(a->cmd, err);
    }
    if (!find_example("object.txt", input, sizeof input, tried, sizeof tried)) {
        vsi_problem_free(p);
        fail_msg("cannot find the shipped example object.txt (looked for %s)", tried);
        return EXIT_RUN_FAILED;
    }
    struct stat sb;
    if (stat(dir, &sb) == 0 && !S_ISDIR(sb.st_mode)) {
        vsi_problem_free(p);
        errf(err, sizeof err, "-o '%s': exists and is not a directory", dir);
        return usage_error(a->cmd, err);
    }
    if (!make_dirs(dir, err, sizeof err)) {
        vsi_problem_free(p);
        return usage_error(a->cmd, err);
    }
    snprintf(o_vdb, sizeof o_vdb, "%s/demo.vdb", dir);
    snprintf(o_ply, sizeof o_ply, "%s/demo.ply", dir);
    snprintf(o_json, sizeof o_json, "%s/demo.json", dir);
    snprintf(o_png, sizeof o_png, "%s/demo.png", dir);
    const char *paths[4] = {o_vdb, o_ply, o_json, o_png};
    const char *exts[4] = {".vdb", ".ply", ".json", ".png"};
    for (int i = 0; i < 4; i++)
        if (!check_output_file("-o", paths[i], exts[i], err, sizeof err)) {
            vsi_problem_free(p);
            return usage_error(a->cmd, err);
        }
    cfg.input = input;
    cfg.out_vdb = o_vdb;
    cfg.out_mesh = o_ply;
    cfg.out_report = o_json;
    cfg.out_render = o_png;
    g_quiet_signals = cfg.quiet;
    if (!cfg.quiet) fprintf(stderr, "vsi: demo: %s -> %s/demo.{vdb,ply,json,png}\n", input, dir);
    int code = run_reconstruct(&cfg, p);
    if (code == 0 && !cfg.quiet)
        fprintf(stderr, "vsi: demo: wrote %s, %s, %s and %s\n", o_vdb, o_ply, o_json, o_png);
    return code;
}

static int cmd_render(const args *a, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    char err[PATH_MAX + 512];
    run_cfg cfg;
    memset(&cfg, 0, sizeof cfg);
    cfg.command = "render";
    if (a->npos == 0) return usage_error(a->cmd, "missing FILE.vdb");
    if (a->npos > 1) {
        errf(err, sizeof err, "unexpected argument '%s'", a->pos[1]);
        return usage_error(a->cmd, err);
    }
    const char *vdb = a->pos[0];
    if (!check_input_file("FILE.vdb", vdb, err, sizeof err)) return usage_error(a->cmd, err);
    if (!a->given[O_OUTPUT_IMAGE]) return usage_error(a->cmd, "missing -o OUT.exr|OUT.png");
    if (!check_output_file("-o", a->val[O_OUTPUT_IMAGE], ".exr .png", err, sizeof err))
        return usage_error(a->cmd, err);
    cfg.out_render = a->val[O_OUTPUT_IMAGE];
    if (!validate_common(a, &cfg, err, sizeof err)) return usage_error(a->cmd, err);
    const char *cons = a->given[O_CONSTRAINTS] ? a->val[O_CONSTRAINTS] : NULL;
    if (cons && !check_input_file("--constraints", cons, err, sizeof err))
        return usage_error(a->cmd, err);
    g_quiet_signals = cfg.quiet;

    int code = 0;
    vsi_problem *p = NULL;
    vsi_result *r = NULL;
    if (cons) {
        p = vsi_problem_new();
        if (!p) {
            fail_msg("out of memory");
            return EXIT_RUN_FAILED;
        }
        if (vsi_parse_file_ex(cons, VSI_PARSE_ALLOW_NO_POINTS, p, NULL, err, sizeof err) != VSI_OK) {
            fail_msg("%s", err);
            code = EXIT_USAGE;
            goto done;
        }
    }
    vsi_status st = vsi_result_read_vdb(vdb, p, &r);
    if (st != VSI_OK) {
        fail_path(vdb, lib_error(NULL, NULL));
        code = st == VSI_ERR_OUT_OF_MEMORY ? EXIT_RUN_FAILED : EXIT_USAGE;
        goto done;
    }
    const char *file = NULL;
    if (!stage_open(cfg.out_render, &file, err, sizeof err)) {
        fail_msg("%s", err);
        code = EXIT_RUN_FAILED;
        goto done;
    }
    double t0 = now_seconds();
    atomic_store(&g_phase, PHASE_RENDER);
    if (vsi_result_render(r, file, &cfg.ropt) != VSI_OK) {
        fail_msg("cannot write the picture %s: %s", cfg.out_render, lib_error(file, cfg.out_render));
        discard_stages();
        code = EXIT_RUN_FAILED;
        goto done;
    }
    if (atomic_load(&g_signal)) { /* not cancellable: interrupted means no output */
        discard_stages();
        fail_msg("interrupted (%s); nothing written", signal_name(atomic_load(&g_signal)));
        code = EXIT_INTERRUPTED;
        goto done;
    }
    if (!commit_stages(err, sizeof err)) {
        fail_msg("%s", err);
        code = EXIT_RUN_FAILED;
        goto done;
    }
    if (!cfg.quiet)
        fprintf(stderr, "vsi: wrote %s (%dx%d) in %.2f s\n", cfg.out_render, cfg.ropt.width,
                cfg.ropt.height, now_seconds() - t0);
done:
    vsi_result_free(r);
    vsi_problem_free(p);
    return code;
}

static int cmd_info(const args *a, int argc, char **argv)
{
    (void)argc;
    (void)argv;
    char err[PATH_MAX + 512];
    if (a->npos == 0) return usage_error(a->cmd, "missing FILE.vdb");
    if (a->npos > 1) {
        errf(err, sizeof err, "unexpected argument '%s'", a->pos[1]);
        return usage_error(a->cmd, err);
    }
    if (!check_input_file("FILE.vdb", a->pos[0], err, sizeof err)) return usage_error(a->cmd, err);
    char *text = NULL;
    vsi_status st = vsi_vdb_describe(a->pos[0], &text);
    if (st != VSI_OK) {
        fail_path(a->pos[0], lib_error(NULL, NULL));
        return st == VSI_ERR_OUT_OF_MEMORY ? EXIT_RUN_FAILED : EXIT_USAGE;
    }
    fputs(text, stdout);
    if (*text && text[strlen(text) - 1] != '\n') fputc('\n', stdout);
    vsi_free(text);
    if (fflush(stdout) != 0) {
        fail_msg("cannot write to standard output: %s", strerror(errno));
        return EXIT_RUN_FAILED;
    }
    return 0;
}

int main(int argc, char **argv)
{
    g_start_time = now_seconds();
    setup_signals();
    if (argc < 2) return usage_error(NULL, "no command given");
    const char *c = argv[1];
    if (strcmp(c, "--help") == 0 || strcmp(c, "-h") == 0) {
        print_global_help(stdout);
        return 0;
    }
    if (strcmp(c, "--version") == 0) {
        print_version();
        return 0;
    }
    const cmd_spec *cmd = NULL;
    if (strcmp(c, "help") == 0) {
        if (argc == 2) {
            print_global_help(stdout);
            return 0;
        }
        for (int i = 0; i < NCOMMANDS; i++)
            if (strcmp(argv[2], COMMANDS[i].name) == 0) cmd = &COMMANDS[i];
        if (!cmd || argc > 3) {
            char msg[256];
            snprintf(msg, sizeof msg, "'vsi help' takes one command name (reconstruct, render, info or demo)");
            return usage_error(NULL, msg);
        }
        print_command_help(stdout, cmd);
        return 0;
    }
    for (int i = 0; i < NCOMMANDS; i++)
        if (strcmp(c, COMMANDS[i].name) == 0) cmd = &COMMANDS[i];
    if (!cmd) {
        char msg[256];
        snprintf(msg, sizeof msg, "unknown %s '%.60s' (expected reconstruct, render, info or demo)",
                 c[0] == '-' ? "option" : "command", c);
        return usage_error(NULL, msg);
    }
    /* --help wins over everything else on the line, errors included. */
    for (int i = 2; i < argc && strcmp(argv[i], "--") != 0; i++) {
        if (strcmp(argv[i], "--help") == 0 || strcmp(argv[i], "-h") == 0) {
            print_command_help(stdout, cmd);
            return 0;
        }
    }
    args a;
    char err[512];
    int ok = parse_args(cmd, argc - 2, argv + 2, &a, err, sizeof err);
    if (!ok) return usage_error(cmd, err);
    int code;
    switch (cmd->bit) {
    case CMD_RECONSTRUCT: code = cmd_reconstruct(&a, argc, argv); break;
    case CMD_RENDER: code = cmd_render(&a, argc, argv); break;
    case CMD_INFO: code = cmd_info(&a, argc, argv); break;
    default: code = cmd_demo(&a, argc, argv); break;
    }
    /* A signal that came too late to stop anything still says "interrupted". */
    if (code == 0 && atomic_load(&g_signal)) code = EXIT_INTERRUPTED;
    return code;
}
