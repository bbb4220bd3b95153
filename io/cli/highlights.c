/*
 * highlights.c — `vsi highlights IMAGE... -o OUT.txt`: the specular
 * highlights of photographs (the library's vsi_highlights_find) written as
 * the highlights file `vsi import colmap --highlights` reads, and with
 * --preview a marked copy of each image (docs/photographs.md).
 *
 * Every image is read and searched before anything is written; the file
 * and the previews are staged and committed together, so an unreadable
 * image leaves no output at all.
 */
#define _XOPEN_SOURCE 700 /* realpath */
#include "cli.h"

/* The name of image `path` as COLMAP names it: its base name, or with
 * --root its path relative to root (both resolved). 0 with a message. */
static int image_name(const char *path, const char *root_real, char *name, size_t n, char *err,
                      size_t errlen) {
    if (!root_real) {
        const char *slash = strrchr(path, '/');
        snprintf(name, n, "%s", slash ? slash + 1 : path);
    } else {
        char real[PATH_MAX];
        if (!realpath(path, real)) {
            errf(err, errlen, "'%s': %s", path, strerror(errno));
            return 0;
        }
        size_t rl = strlen(root_real);
        if (strncmp(real, root_real, rl) != 0 || real[rl] != '/') {
            errf(err, errlen, "'%s' is not under --root '%s'", path, root_real);
            return 0;
        }
        snprintf(name, n, "%s", real + rl + 1);
    }
    for (const char *c = name; *c; c++)
        if (*c == ' ' || *c == '\t' || *c == '#' || (unsigned char)*c < 0x20) {
            errf(err, errlen,
                 "'%s': its name '%s' holds a space, a tab, a '#' or a control character, which "
                 "a highlights file cannot hold (COLMAP's names have none)",
                 path, name);
            return 0;
        }
    if (!name[0]) {
        errf(err, errlen, "'%s': empty image name", path);
        return 0;
    }
    return 1;
}

typedef struct found {
    char name[PATH_MAX];
    vsi_highlight *h;
    size_t n;
    vsi_highlight_info info;
} found;

static int real_option(const args *a, int id, const char *opt, double lo, double hi, double *out,
                       char *err, size_t n) {
    if (!a->given[id]) return 1;
    if (!parse_real(opt, a->val[id], out, err, n)) return 0;
    if (!(*out >= lo && *out <= hi)) {
        errf(err, n, "%s '%s': must be within [%g, %g]", opt, a->val[id], lo, hi);
        return 0;
    }
    return 1;
}

int cmd_highlights(const args *a, int argc, char **argv) {
    (void)argc;
    (void)argv;
    char err[PATH_MAX + 2048];
    if (a->npos == 0) return usage_error(a->cmd, "no image (vsi highlights IMAGE... -o OUT.txt)");
    if (!a->given[O_HL_OUTPUT]) return usage_error(a->cmd, "no output: give -o OUT.txt");
    const char *out = a->val[O_HL_OUTPUT];
    if (!check_output_file("-o", out, ".txt", err, sizeof err)) return usage_error(a->cmd, err);
    vsi_highlight_options o;
    vsi_highlight_options_default(&o);
    if (a->given[O_HL_THRESHOLD] && a->given[O_HL_LEVEL])
        return usage_error(a->cmd, "--threshold and --level: give one (the level is absolute)");
    if (a->given[O_HL_THRESHOLD]) {
        if (!parse_real("--threshold", a->val[O_HL_THRESHOLD], &o.threshold, err, sizeof err))
            return usage_error(a->cmd, err);
        if (!(o.threshold > 0 && o.threshold <= 1)) {
            errf(err, sizeof err, "--threshold '%s': must be within (0, 1]",
                 a->val[O_HL_THRESHOLD]);
            return usage_error(a->cmd, err);
        }
    }
    if (a->given[O_HL_LEVEL]) {
        if (!parse_real("--level", a->val[O_HL_LEVEL], &o.level, err, sizeof err))
            return usage_error(a->cmd, err);
        if (!(o.level > 0)) {
            errf(err, sizeof err, "--level '%s': must be above 0", a->val[O_HL_LEVEL]);
            return usage_error(a->cmd, err);
        }
    }
    if (a->given[O_HL_MIN_AREA]) {
        long iv;
        if (!parse_int("--min-area", a->val[O_HL_MIN_AREA], &iv, err, sizeof err))
            return usage_error(a->cmd, err);
        if (iv < 1) {
            errf(err, sizeof err, "--min-area '%s': at least 1 pixel", a->val[O_HL_MIN_AREA]);
            return usage_error(a->cmd, err);
        }
        o.min_area = (size_t)iv;
    }
    if (a->given[O_HL_MAX_AREA]) {
        long iv;
        if (!parse_int("--max-area", a->val[O_HL_MAX_AREA], &iv, err, sizeof err))
            return usage_error(a->cmd, err);
        if (iv < (long)o.min_area) {
            errf(err, sizeof err, "--max-area '%s': at least --min-area (%zu pixels)",
                 a->val[O_HL_MAX_AREA], o.min_area);
            return usage_error(a->cmd, err);
        }
        o.max_area = (size_t)iv;
    }
    if (!real_option(a, O_HL_MIN_CONTRAST, "--min-contrast", 0, 1, &o.min_contrast, err,
                     sizeof err))
        return usage_error(a->cmd, err);
    char root_real[PATH_MAX];
    const char *root = NULL;
    if (a->given[O_HL_ROOT]) {
        if (!realpath(a->val[O_HL_ROOT], root_real)) {
            errf(err, sizeof err, "--root '%s': %s", a->val[O_HL_ROOT], strerror(errno));
            return usage_error(a->cmd, err);
        }
        root = root_real;
    }
    const char *preview = a->given[O_HL_PREVIEW] ? a->val[O_HL_PREVIEW] : NULL;
    if (preview && !*preview) return usage_error(a->cmd, "--preview: empty directory name");
    int quiet = a->given[O_QUIET];
    g_quiet_signals = quiet;

    const int n = a->npos;
    found *f = calloc((size_t)n, sizeof *f);
    if (!f) {
        fail_msg("out of memory");
        return EXIT_RUN_FAILED;
    }
    int code = 0;
    for (int i = 0; i < n && code == 0; i++) {
        const char *path = a->pos[i];
        if (!check_input_file("IMAGE", path, err, sizeof err) ||
            !image_name(path, root, f[i].name, sizeof f[i].name, err, sizeof err)) {
            code = usage_error(a->cmd, err);
            break;
        }
        for (int j = 0; j < i; j++)
            if (strcmp(f[j].name, f[i].name) == 0) {
                errf(err, sizeof err,
                     "'%s' and '%s' have the same name '%s' (give --root to name images by "
                     "their path)",
                     a->pos[j], path, f[i].name);
                code = usage_error(a->cmd, err);
                break;
            }
        if (code) break;
        vsi_status st =
            vsi_highlights_find(path, &o, &f[i].h, &f[i].n, &f[i].info, err, sizeof err);
        if (st != VSI_OK) {
            fail_msg("%s", err);
            code = st == VSI_ERR_OUT_OF_MEMORY ? EXIT_RUN_FAILED : EXIT_USAGE;
        }
        if (atomic_load(&g_signal)) {
            fail_msg("interrupted (%s); nothing written", signal_name(atomic_load(&g_signal)));
            code = EXIT_INTERRUPTED;
        }
    }
    size_t total = 0, large = 0, border = 0, contrast = 0, small = 0;
    for (int i = 0; i < n; i++) {
        total += f[i].n;
        large += f[i].info.rejected_large;
        border += f[i].info.rejected_border;
        contrast += f[i].info.rejected_contrast;
        small += f[i].info.rejected_small;
    }
    const char *file = NULL;
    if (code == 0 && !stage_open(out, &file, err, sizeof err)) {
        fail_msg("%s", err);
        code = EXIT_RUN_FAILED;
    }
    if (code == 0) {
        atomic_store(&g_phase, PHASE_WRITE);
        FILE *fp = fopen(file, "wb");
        if (!fp) {
            fail_msg("%s: cannot write: %s", out, strerror(errno));
            code = EXIT_RUN_FAILED;
        } else {
            char lv[64];
            if (o.level > 0)
                snprintf(lv, sizeof lv, "level %g", o.level);
            else
                snprintf(lv, sizeof lv, "level %g x each image's maximum", o.threshold);
            char ma[32];
            if (o.max_area)
                snprintf(ma, sizeof ma, "%zu px", o.max_area);
            else
                snprintf(ma, sizeof ma, "0.1%% of each image");
            fprintf(fp,
                    "# vsi highlights: %d images, %zu highlights; %s, area %zu px to %s, min "
                    "contrast %g\n"
                    "# IMAGE_NAME U V, COLMAP pixels (the top-left pixel's centre is (0.5, 0.5))\n",
                    n, total, lv, o.min_area, ma, o.min_contrast);
            for (int i = 0; i < n; i++) {
                const vsi_highlight_info *in = &f[i].info;
                fprintf(fp,
                        "# %s: %dx%d %s, maximum %.9g, level %.9g: %zu highlights of %zu blobs "
                        "(%zu too small, %zu larger than %zu px, %zu at the border, %zu of low "
                        "contrast)\n",
                        f[i].name, in->width, in->height, in->format, in->max, in->level, f[i].n,
                        in->blobs, in->rejected_small, in->rejected_large, in->max_area,
                        in->rejected_border, in->rejected_contrast);
                for (size_t k = 0; k < f[i].n; k++)
                    fprintf(fp, "%s %.4f %.4f  # peak %.6g, %zu px\n", f[i].name, f[i].h[k].u,
                            f[i].h[k].v, f[i].h[k].peak, f[i].h[k].area);
            }
            int bad = ferror(fp);
            if (fclose(fp) != 0) bad = 1;
            if (bad) {
                fail_msg("%s: cannot write: %s", out, strerror(errno));
                code = EXIT_RUN_FAILED;
            }
        }
    }
    if (code == 0 && preview) {
        if (!make_dirs(preview, err, sizeof err)) {
            fail_msg("--preview: %s", err);
            code = EXIT_RUN_FAILED;
        }
        for (int i = 0; i < n && code == 0; i++) {
            char target[PATH_MAX + 64], flat[PATH_MAX];
            snprintf(flat, sizeof flat, "%s", f[i].name);
            for (char *c = flat; *c; c++)
                if (*c == '/') *c = '_';
            if (snprintf(target, sizeof target, "%s/%s.png", preview, flat) >= (int)sizeof target) {
                fail_msg("--preview: path too long for %s", f[i].name);
                code = EXIT_RUN_FAILED;
                break;
            }
            const char *pf = NULL;
            if (!stage_open(target, &pf, err, sizeof err) ||
                vsi_highlights_preview(a->pos[i], f[i].h, f[i].n, pf, err, sizeof err) != VSI_OK) {
                fail_msg("%s", err);
                code = EXIT_RUN_FAILED;
            }
        }
    }
    if (code != 0)
        discard_stages();
    else
        code = finish_uncancellable();
    if (code == 0 && !quiet)
        fprintf(stderr,
                "vsi: %d images: %zu highlights (rejected: %zu too small, %zu too large, %zu at "
                "the border, %zu of low contrast) -> %s%s%s\n",
                n, total, small, large, border, contrast, out, preview ? ", previews in " : "",
                preview ? preview : "");
    for (int i = 0; i < n; i++) vsi_highlights_free(f[i].h);
    free(f);
    return code;
}
