/*
 * import.c — `vsi import colmap MODEL -o OUT.txt [options]` (C11).
 *
 * Reads a COLMAP sparse model (and a highlights file) and writes a
 * constraint file for `vsi reconstruct` (docs/photographs.md). Uses only
 * the library's API: vsi_colmap_* and vsi_parse_number (colmap.h and
 * parse.h today, vsi.h after the merge).
 *
 * NOT YET WIRED into the program: the lead adds it to io/cli/ beside the
 * other commands. Until then the few helpers it needs from the program's
 * shared code are local (marked CLI-SHARED below: replace them by cli.h's);
 * built with -DVSI_IMPORT_STANDALONE it is a program of its own
 * (tests/CMakeLists.txt: vsi_import_colmap) so that it is compiled and
 * tested. Exit status: 0 success, 2 usage or input error, 1 failure while
 * running (as the program's).
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <stddef.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "colmap.h"
#include "parse.h"
#include "vsi.h"

/* ---- CLI-SHARED: what cli.h is expected to provide ------------------------ */
enum { IMPORT_EXIT_OK = 0, IMPORT_EXIT_FAILED = 1, IMPORT_EXIT_USAGE = 2 };

static void import_error(const char *fmt, ...)
{
    va_list ap;
    va_start(ap, fmt);
    fputs("vsi: error: ", stderr);
    vfprintf(stderr, fmt, ap);
    fputc('\n', stderr);
    va_end(ap);
}

/* A finite decimal number (the constraint file's rules). */
static int opt_number(const char *opt, const char *s, double *out)
{
    if (vsi_parse_number(s, out) == VSI_NUMBER_OK) return 1;
    import_error("%s '%s': not a finite decimal number", opt, s);
    return 0;
}

/* N comma-separated numbers. */
static int opt_numbers(const char *opt, const char *s, double *v, int n)
{
    char buf[512];
    if (strlen(s) >= sizeof buf) {
        import_error("%s: value too long", opt);
        return 0;
    }
    strcpy(buf, s);
    char *p = buf;
    for (int i = 0; i < n; i++) {
        char *c = strchr(p, ',');
        if ((i < n - 1) != (c != NULL)) {
            import_error("%s '%s': expected %d numbers separated by commas", opt, s, n);
            return 0;
        }
        if (c) *c = '\0';
        if (!opt_number(opt, p, &v[i])) return 0;
        p = c ? c + 1 : p;
    }
    return 1;
}
/* ---- end of CLI-SHARED ------------------------------------------------------ */

static const char IMPORT_HELP[] =
    "Usage: vsi import colmap MODEL -o OUT.txt [options]\n"
    "\n"
    "Turns a COLMAP sparse model (a directory with cameras, images and points3D,\n"
    ".bin or .txt) into a constraint file: 'point' records from the 3D points,\n"
    "'specular' records from a highlights file, a 'domain' record around them.\n"
    "\n"
    "Options:\n"
    "  -o, --output FILE.txt   the constraint file to write (required)\n"
    "  --highlights FILE       highlights, 'IMAGE_NAME U V [LIGHT]' a line, in\n"
    "                          COLMAP pixels (top-left pixel centre (0.5, 0.5))\n"
    "  --light LIGHT           light of highlight lines without their own: flash\n"
    "                          (at the camera), sun:X,Y,Z (towards the sun) or\n"
    "                          point:X,Y,Z (a lamp; placed at the points' depth)\n"
    "  --min-track N           keep points seen in at least N images (default 3)\n"
    "  --max-error PX          keep points with a reprojection error of at most\n"
    "                          PX pixels (default 2)\n"
    "  --crop X0,Y0,Z0,X1,Y1,Z1  keep points inside this box (model units)\n"
    "  --margin F              domain: the kept points' box grown by F times its\n"
    "                          longest side (default 0.25)\n"
    "  --no-domain             write no domain record (vsi reconstruct chooses)\n"
    "  --quiet                 no summary line\n"
    "  -h, --help              this help\n"
    "\n"
    "Not yet: --masks DIR (silhouette contours).\n";

typedef struct import_args {
    const char *model, *output, *highlights, *light, *min_track, *max_error, *crop, *margin;
    int no_domain, quiet;
} import_args;

/* argv[0] is the command's own name ("import"), argv[1] the format. */
int cmd_import(int argc, char **argv);

int cmd_import(int argc, char **argv)
{
    for (int i = 1; i < argc; i++) {
        if (strcmp(argv[i], "--") == 0) break;
        if (strcmp(argv[i], "-h") == 0 || strcmp(argv[i], "--help") == 0) {
            fputs(IMPORT_HELP, stdout);
            return IMPORT_EXIT_OK;
        }
    }
    if (argc < 2) {
        import_error("import: which format? (vsi import colmap MODEL -o OUT.txt)");
        return IMPORT_EXIT_USAGE;
    }
    if (strcmp(argv[1], "colmap") != 0) {
        import_error("import: unknown format '%s' (vsi reads: colmap)", argv[1]);
        return IMPORT_EXIT_USAGE;
    }
    import_args a;
    memset(&a, 0, sizeof a);
    static const struct {
        const char *name;
        size_t field; /* offsetof in import_args; flags below */
    } VALUED[] = {
        {"--output", offsetof(import_args, output)},       {"--highlights", offsetof(import_args, highlights)},
        {"--light", offsetof(import_args, light)},         {"--min-track", offsetof(import_args, min_track)},
        {"--max-error", offsetof(import_args, max_error)}, {"--crop", offsetof(import_args, crop)},
        {"--margin", offsetof(import_args, margin)},
    };
    int only_positional = 0;
    for (int i = 2; i < argc; i++) {
        const char *s = argv[i];
        if (!only_positional && strcmp(s, "--") == 0) {
            only_positional = 1;
            continue;
        }
        if (only_positional || s[0] != '-' || s[1] == '\0') {
            if (a.model) {
                import_error("import colmap: one model directory only ('%s' and '%s')", a.model, s);
                return IMPORT_EXIT_USAGE;
            }
            a.model = s;
            continue;
        }
        if (strcmp(s, "--no-domain") == 0 || strcmp(s, "--quiet") == 0) {
            int *flag = s[2] == 'n' ? &a.no_domain : &a.quiet;
            if (*flag) {
                import_error("%s given twice", s);
                return IMPORT_EXIT_USAGE;
            }
            *flag = 1;
            continue;
        }
        if (strncmp(s, "--masks", 7) == 0 && (s[7] == '\0' || s[7] == '=')) {
            import_error("--masks: silhouette contours are not implemented yet (docs/photographs.md)");
            return IMPORT_EXIT_USAGE;
        }
        const char *name = strcmp(s, "-o") == 0 ? "--output" : s, *value = NULL;
        char nbuf[64];
        const char *eq = strchr(s, '=');
        if (eq && s[1] == '-' && (size_t)(eq - s) < sizeof nbuf) {
            memcpy(nbuf, s, (size_t)(eq - s));
            nbuf[eq - s] = '\0';
            name = nbuf;
            value = eq + 1;
        }
        size_t k = 0, nv = sizeof VALUED / sizeof VALUED[0];
        while (k < nv && strcmp(name, VALUED[k].name) != 0) k++;
        if (k == nv) {
            import_error("import colmap: unknown option '%s' (vsi import colmap --help)", s);
            return IMPORT_EXIT_USAGE;
        }
        if (!value) {
            if (i + 1 >= argc) {
                import_error("%s needs a value", name);
                return IMPORT_EXIT_USAGE;
            }
            value = argv[++i];
        }
        const char **slot = (const char **)((char *)&a + VALUED[k].field);
        if (*slot) {
            import_error("%s given twice", VALUED[k].name);
            return IMPORT_EXIT_USAGE;
        }
        *slot = value;
    }
    if (!a.model) {
        import_error("import colmap: no model directory (vsi import colmap MODEL -o OUT.txt)");
        return IMPORT_EXIT_USAGE;
    }
    if (!a.output) {
        import_error("import colmap: no output: give -o OUT.txt");
        return IMPORT_EXIT_USAGE;
    }
    struct stat sb;
    if (stat(a.output, &sb) == 0 && !S_ISREG(sb.st_mode)) {
        import_error("-o '%s': exists and is not a regular file", a.output);
        return IMPORT_EXIT_USAGE;
    }

    vsi_colmap_import_options o;
    vsi_colmap_import_options_default(&o);
    o.model_name = a.model;
    o.highlights = a.highlights;
    char err[2048];
    if (a.light && vsi_colmap_parse_light(a.light, &o.light, err, sizeof err) != 0) {
        import_error("--light: %s", err);
        return IMPORT_EXIT_USAGE;
    }
    if (a.light && !a.highlights) {
        import_error("--light without --highlights does nothing");
        return IMPORT_EXIT_USAGE;
    }
    double v[6];
    if (a.min_track) {
        if (!opt_number("--min-track", a.min_track, &v[0])) return IMPORT_EXIT_USAGE;
        if (!(v[0] >= 0 && v[0] <= 1e9) || v[0] != (double)(uint64_t)v[0]) {
            import_error("--min-track '%s': a whole number of images, 0..1e9", a.min_track);
            return IMPORT_EXIT_USAGE;
        }
        o.min_track_length = (uint64_t)v[0];
    }
    if (a.max_error) {
        if (!opt_number("--max-error", a.max_error, &o.max_error)) return IMPORT_EXIT_USAGE;
        if (!(o.max_error >= 0)) {
            import_error("--max-error '%s': must be at least 0 pixels", a.max_error);
            return IMPORT_EXIT_USAGE;
        }
    }
    if (a.crop) {
        if (!opt_numbers("--crop", a.crop, v, 6)) return IMPORT_EXIT_USAGE;
        for (int i = 0; i < 3; i++) {
            o.crop_min[i] = v[i];
            o.crop_max[i] = v[3 + i];
            if (!(v[i] < v[3 + i])) {
                import_error("--crop '%s': min must be below max on every axis (axis %c)", a.crop, "xyz"[i]);
                return IMPORT_EXIT_USAGE;
            }
        }
        o.crop = 1;
    }
    if (a.margin) {
        if (a.no_domain) {
            import_error("--margin with --no-domain does nothing");
            return IMPORT_EXIT_USAGE;
        }
        if (!opt_number("--margin", a.margin, &o.margin)) return IMPORT_EXIT_USAGE;
        if (!(o.margin >= 0 && o.margin <= 100)) {
            import_error("--margin '%s': must be within [0, 100]", a.margin);
            return IMPORT_EXIT_USAGE;
        }
    }
    o.domain = !a.no_domain;

    vsi_colmap *m = NULL;
    vsi_status st = vsi_colmap_read_dir(a.model, &m, err, sizeof err);
    if (st != VSI_OK) {
        import_error("%s", err);
        return st == VSI_ERR_OUT_OF_MEMORY ? IMPORT_EXIT_FAILED : IMPORT_EXIT_USAGE;
    }
    vsi_colmap_import_info info;
    st = vsi_colmap_import(m, &o, NULL, a.output, &info, err, sizeof err);
    if (st != VSI_OK) {
        import_error("%s", err);
        vsi_colmap_free(m);
        return st == VSI_ERR_INVALID_ARGUMENT ? IMPORT_EXIT_USAGE : IMPORT_EXIT_FAILED;
    }
    if (!a.quiet)
        fprintf(stderr,
                "vsi: %s: %zu cameras, %zu images (%s); kept %zu of %zu points (%zu short tracks, "
                "%zu large errors, %zu outside the crop, %zu repeats), %zu speculars%s -> %s\n",
                a.model, m->ncameras, m->nimages, m->binary ? "binary" : "text", info.points_kept,
                info.points_read, info.dropped_track, info.dropped_error, info.dropped_crop,
                info.dropped_duplicate, info.speculars, info.has_domain ? ", a domain" : "", a.output);
    vsi_colmap_free(m);
    return IMPORT_EXIT_OK;
}

#ifdef VSI_IMPORT_STANDALONE
/* vsi_import_colmap colmap MODEL -o OUT.txt ...: the command alone, until wired. */
int main(int argc, char **argv) { return cmd_import(argc, argv); }
#endif
