/*
 * cli.h — the `vsi` program's internal header: reconstruct, render, info,
 * demo, import (C11, against vsi.h only; the files of io/cli/).
 *
 * Every option is declared once, in OPTIONS (options.c); the same table drives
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
#ifndef VSI_CLI_H
#define VSI_CLI_H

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

#include "vsi.h"

#ifndef PATH_MAX
#define PATH_MAX 4096
#endif

enum { EXIT_RUN_FAILED = 1, EXIT_USAGE = 2, EXIT_INTERRUPTED = 130 };

/* ---- global state -------------------------------------------------------- */
/* Only what the signal thread (staging.c) shares with the solve, set and read
 * atomically, and the start time the messages' timings count from. */
extern atomic_int g_signal; /* the first signal received, 0 if none */
/* What a first signal interrupts, for its notice. */
enum { PHASE_SETUP = 0, PHASE_SOLVE, PHASE_WRITE, PHASE_RENDER };
extern atomic_int g_phase;
extern int g_quiet_signals; /* --quiet: no notice on the first signal (set before a solve) */
extern double g_start_time; /* now_seconds() when the program started */

/* ---- types ----------------------------------------------------------------- */
/* A growable string for the report's run object. */
typedef struct sbuf {
    char *s;
    size_t len, cap;
    int oom;
} sbuf;

enum {
    CMD_RECONSTRUCT = 1u,
    CMD_RENDER = 2u,
    CMD_INFO = 4u,
    CMD_DEMO = 8u,
    CMD_IMPORT = 16u,
    CMD_HIGHLIGHTS = 32u,
    CMD_ALL = 63u
};

typedef enum opt_kind {
    K_OUTPUT,     /* an output file; exts lists the extensions */
    K_OUTPUT_DIR, /* the demo's output directory */
    K_INPUT,      /* an input constraint file */
    K_PARAM_REAL, /* an engine parameter, a number */
    K_PARAM_INT,  /* an engine parameter, a whole number */
    K_PARAM_ENUM, /* an engine parameter, one of choices */
    K_INIT,       /* one of choices, or FILE.vdb */
    K_CHOICE,     /* one of choices, not an engine parameter */
    K_SIZE,       /* WxH */
    K_VEC3,       /* X,Y,Z */
    K_REAL,       /* a number */
    K_INT,        /* a whole number */
    K_BOX,        /* X0,Y0,Z0,X1,Y1,Z1 */
    K_TEXT,       /* a word the command reads itself (--light) */
    K_FLAG,
    K_HELP
} opt_kind;

typedef enum opt_id {
    O_OUTPUT_VDB,
    O_OUTPUT_IMAGE,
    O_OUTPUT_DIR,
    O_OUTPUT_TXT,
    O_MESH,
    O_REPORT,
    O_RENDER,
    O_CONSTRAINTS,
    O_RESOLUTION,
    O_VOXEL_SIZE,
    O_BAND,
    O_MARGIN,
    O_MEMORY_LIMIT,
    O_COARSE,
    O_INIT,
    O_INIT_ITERATIONS,
    O_CONVECT,
    O_ALPHA,
    O_ITERATIONS,
    O_TOLERANCE,
    O_SMOOTHING,
    O_POINT_TERM,
    O_BALL_RADIUS,
    O_POINT_WIDTH,
    O_WEIGHT_NORMAL,
    O_WEIGHT_POINT,
    O_CFL,
    O_STAGES,
    O_CURVATURE_VARIATION,
    O_NORMAL_SCALE,
    O_RECORD_EVERY,
    O_CLIP,
    O_FOG,
    O_SIZE,
    O_EYE,
    O_TARGET,
    O_UP,
    O_FOV,
    O_NO_MARKERS,
    O_HIGHLIGHTS,
    O_LIGHT,
    O_MIN_TRACK,
    O_MAX_ERROR,
    O_CROP,
    O_IMPORT_MARGIN,
    O_NO_DOMAIN,
    O_MASKS,
    O_CONTOUR_STEP,
    O_MASK_BLUR,
    O_HL_OUTPUT,
    O_HL_THRESHOLD,
    O_HL_LEVEL,
    O_HL_MIN_AREA,
    O_HL_MAX_AREA,
    O_HL_MIN_CONTRAST,
    O_HL_ROOT,
    O_HL_PREVIEW,
    O_THREADS,
    O_TIMINGS,
    O_QUIET,
    O_VERBOSE,
    O_HELP,
    O_COUNT
} opt_id;

/* An option's choices are the library's names of an enum: choice(v) is the
 * name of value v, NULL past the last (vsi_*_name). */
typedef const char *(*choice_fn)(int v);

typedef struct opt_spec {
    opt_id id;
    const char *name;  /* "--alpha" */
    const char *alias; /* "-o", or NULL */
    const char *arg;   /* the value's name, NULL for a flag; "" for an engine
                            parameter's choices, listed from the library */
    unsigned commands; /* CMD_* bits */
    const char *section;
    opt_kind kind;
    int param;         /* vsi_param, or -1 */
    choice_fn choices; /* K_PARAM_ENUM, K_INIT, K_CHOICE */
    const char *exts;  /* K_OUTPUT: accepted extensions, space-separated */
    const char *zero;  /* engine parameters: what 0 means, if special */
    const char *def;   /* default shown when not an engine parameter */
    const char *help;
} opt_spec;

typedef struct cmd_spec {
    const char *name;
    unsigned bit;
    const char *usage;
    const char *summary;
    const char *description;
} cmd_spec;

typedef struct args {
    const cmd_spec *cmd;
    const char *val[O_COUNT];
    int given[O_COUNT];
    int at[O_COUNT];   /* index in argv (after the command) of the given option */
    int span[O_COUNT]; /* 1, or 2 with its value as the next argument */
    const char **pos;  /* the positional arguments (malloc'd by parse_args, in argv) */
    int npos;
    int help;
} args;

typedef struct run_cfg {
    const char *command;
    const char *input; /* constraint file */
    const char *out_vdb, *out_mesh, *out_report, *out_render;
    const char *init_vdb; /* --init FILE.vdb */
    vsi_clip clip;
    vsi_render_options ropt;
    int quiet, verbose;
    int timings; /* --timings: VSI_WRITE_TIMINGS and the run's own facts */
    int fog;     /* --fog: VSI_WRITE_FOG, a 'density' grid beside the level set */
    int argc;
    char **argv;
    /* The options that change how the program runs but not what it writes
     * (--threads, --timings, --quiet, --verbose): where they are in argv
     * (index, count; count 0 if not given). The report's argv leaves them out
     * unless --timings. */
    int run_only_at[4], run_only_span[4];
} run_cfg;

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

extern const opt_spec OPTIONS[];
extern const int NOPTIONS;
extern const cmd_spec COMMANDS[];
extern const int NCOMMANDS;

/* errors.c */
double now_seconds(void);
void fail_msg(const char *fmt, ...);
const char *lib_error(const char *from, const char *to);
const char *path_shown(const char *msg, const char *from, const char *to);
void fail_path(const char *path, const char *msg);
void errf(char *err, size_t n, const char *fmt, ...);
int ends_with_ci(const char *s, const char *suffix);

/* json.c */
void sb_putn(sbuf *b, const char *s, size_t n);
void sb_puts(sbuf *b, const char *s);
void sb_printf(sbuf *b, const char *fmt, ...);
void sb_json_string(sbuf *b, const char *s);

/* staging.c */
void discard_stages(void);
const char *signal_name(int sig);
void setup_signals(void);
int stage_open(const char *final, const char **file, char *err, size_t errlen);
int commit_stages(char *err, size_t errlen);
int finish_uncancellable(void);

/* options.c */
const char *clip_choice(int v);
const char *option_arg(const opt_spec *o, char *buf, size_t n);
void print_command_help(FILE *f, const cmd_spec *c);
void print_global_help(FILE *f);
void print_version(void);
int parse_args(const cmd_spec *cmd, int argc, char **argv, args *a, char *err, size_t n);
int choice_index(const opt_spec *o, const char *s);
int parse_real(const char *opt, const char *s, double *out, char *err, size_t n);
int parse_int(const char *opt, const char *s, long *out, char *err, size_t n);
/* count comma-separated numbers; `shape` names them in the message
 * ("three numbers X,Y,Z"). */
int parse_numbers(const char *opt, const char *s, double *v, int count, const char *shape,
                  char *err, size_t n);
int check_output_file(const char *opt, const char *path, const char *exts, char *err, size_t n);
int check_input_file(const char *what, const char *path, char *err, size_t n);
int make_dirs(const char *dir, char *err, size_t n);
int validate_common(const args *a, run_cfg *cfg, char *err, size_t n);
int apply_engine_options(const args *a, vsi_problem *p, run_cfg *cfg, char *err, size_t n);
vsi_problem *problem_with_options(const args *a, run_cfg *cfg, int *code);

/* progress.c */
int on_progress(const vsi_progress *info, void *user);
void progress_end(progress_state *ps);

/* summary.c */
void print_residuals(const run_cfg *cfg, const vsi_result *r, const vsi_parse_info *info);
void print_summary(const run_cfg *cfg, const vsi_summary *s, int sig);

/* reconstruct.c */
int run_reconstruct(const run_cfg *cfg, vsi_problem *p);
int cmd_reconstruct(const args *a, int argc, char **argv);

/* demo.c */
int cmd_demo(const args *a, int argc, char **argv);

/* render.c */
int cmd_render(const args *a, int argc, char **argv);

/* info.c */
int cmd_info(const args *a, int argc, char **argv);

/* import.c */
int cmd_import(const args *a, int argc, char **argv);

/* highlights.c */
int cmd_highlights(const args *a, int argc, char **argv);

/* main.c */
int usage_error(const cmd_spec *c, const char *msg);

#endif /* VSI_CLI_H */
