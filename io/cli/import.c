/*
 * import.c — `vsi import colmap MODEL -o OUT.txt`: a COLMAP sparse model (and
 * a highlights file) to a constraint file for `vsi reconstruct`
 * (docs/photographs.md; the library's vsi_colmap_*).
 *
 * Like the other commands' outputs, the file is written into a staging
 * directory beside it and renamed into place when complete.
 */
#include "cli.h"

int cmd_import(const args *a, int argc, char **argv) {
    (void)argc;
    (void)argv;
    char err[PATH_MAX + 2048];
    if (a->npos == 0)
        return usage_error(a->cmd, "which format? (vsi import colmap MODEL -o OUT.txt)");
    if (strcmp(a->pos[0], "colmap") != 0) {
        errf(err, sizeof err, "unknown format '%s' (vsi reads: colmap)", a->pos[0]);
        return usage_error(a->cmd, err);
    }
    if (a->npos == 1)
        return usage_error(a->cmd, "no model directory (vsi import colmap MODEL -o OUT.txt)");
    if (a->npos > 2) {
        errf(err, sizeof err, "one model directory only ('%s' and '%s')", a->pos[1], a->pos[2]);
        return usage_error(a->cmd, err);
    }
    const char *model = a->pos[1];
    if (!a->given[O_OUTPUT_TXT]) return usage_error(a->cmd, "no output: give -o OUT.txt");
    const char *out = a->val[O_OUTPUT_TXT];
    if (!check_output_file("-o", out, ".txt", err, sizeof err)) return usage_error(a->cmd, err);

    vsi_colmap_import_options o;
    vsi_colmap_import_options_default(&o);
    o.model_name = model;
    if (a->given[O_HIGHLIGHTS]) {
        o.highlights = a->val[O_HIGHLIGHTS];
        if (!check_input_file("--highlights", o.highlights, err, sizeof err))
            return usage_error(a->cmd, err);
    }
    if (a->given[O_LIGHT]) {
        if (!o.highlights) return usage_error(a->cmd, "--light without --highlights does nothing");
        char lerr[512];
        if (vsi_colmap_parse_light(a->val[O_LIGHT], &o.light, lerr, sizeof lerr) != 0) {
            errf(err, sizeof err, "--light: %s", lerr);
            return usage_error(a->cmd, err);
        }
    }
    if (a->given[O_MASKS]) {
        struct stat sb;
        o.masks = a->val[O_MASKS];
        if (stat(o.masks, &sb) != 0 || !S_ISDIR(sb.st_mode)) {
            errf(err, sizeof err, "--masks '%s': not a directory", o.masks);
            return usage_error(a->cmd, err);
        }
    }
    if ((a->given[O_CONTOUR_STEP] || a->given[O_MASK_BLUR]) && !o.masks)
        return usage_error(a->cmd, a->given[O_CONTOUR_STEP]
                                       ? "--contour-step without --masks does nothing"
                                       : "--mask-blur without --masks does nothing");
    if (a->given[O_CONTOUR_STEP]) {
        if (!parse_real("--contour-step", a->val[O_CONTOUR_STEP], &o.contour_step, err, sizeof err))
            return usage_error(a->cmd, err);
        if (!(o.contour_step >= 0.5 && o.contour_step <= 1e6)) {
            errf(err, sizeof err, "--contour-step '%s': must be within [0.5, 1e6] pixels",
                 a->val[O_CONTOUR_STEP]);
            return usage_error(a->cmd, err);
        }
    }
    if (a->given[O_MASK_BLUR]) {
        if (!parse_real("--mask-blur", a->val[O_MASK_BLUR], &o.mask_blur, err, sizeof err))
            return usage_error(a->cmd, err);
        if (!(o.mask_blur >= 0 && o.mask_blur <= 100)) {
            errf(err, sizeof err, "--mask-blur '%s': must be within [0, 100] pixels",
                 a->val[O_MASK_BLUR]);
            return usage_error(a->cmd, err);
        }
    }
    if (a->given[O_MIN_TRACK]) {
        long v;
        if (!parse_int("--min-track", a->val[O_MIN_TRACK], &v, err, sizeof err))
            return usage_error(a->cmd, err);
        if (v < 0 || v > 1000000000L) {
            errf(err, sizeof err, "--min-track '%s': a whole number of images, 0..1e9",
                 a->val[O_MIN_TRACK]);
            return usage_error(a->cmd, err);
        }
        o.min_track_length = (uint64_t)v;
    }
    if (a->given[O_MAX_ERROR]) {
        if (!parse_real("--max-error", a->val[O_MAX_ERROR], &o.max_error, err, sizeof err))
            return usage_error(a->cmd, err);
        if (!(o.max_error >= 0)) {
            errf(err, sizeof err, "--max-error '%s': must be at least 0 pixels",
                 a->val[O_MAX_ERROR]);
            return usage_error(a->cmd, err);
        }
    }
    if (a->given[O_CROP]) {
        double v[6];
        if (!parse_numbers("--crop", a->val[O_CROP], v, 6, "six numbers X0,Y0,Z0,X1,Y1,Z1", err,
                           sizeof err))
            return usage_error(a->cmd, err);
        for (int i = 0; i < 3; i++) {
            o.crop_min[i] = v[i];
            o.crop_max[i] = v[3 + i];
            if (!(v[i] < v[3 + i])) {
                errf(err, sizeof err, "--crop '%s': min must be below max on every axis (axis %c)",
                     a->val[O_CROP], "xyz"[i]);
                return usage_error(a->cmd, err);
            }
        }
        o.crop = 1;
    }
    if (a->given[O_IMPORT_MARGIN]) {
        if (a->given[O_NO_DOMAIN])
            return usage_error(a->cmd, "--margin with --no-domain does nothing");
        if (!parse_real("--margin", a->val[O_IMPORT_MARGIN], &o.margin, err, sizeof err))
            return usage_error(a->cmd, err);
        if (!(o.margin >= 0 && o.margin <= 100)) {
            errf(err, sizeof err, "--margin '%s': must be within [0, 100]",
                 a->val[O_IMPORT_MARGIN]);
            return usage_error(a->cmd, err);
        }
    }
    o.domain = !a->given[O_NO_DOMAIN];
    int quiet = a->given[O_QUIET];
    g_quiet_signals = quiet;

    /* Bad content is an input error (2), as a bad constraint file is. */
    vsi_colmap *m = NULL;
    vsi_status st = vsi_colmap_read_dir(model, &m, err, sizeof err);
    if (st != VSI_OK) {
        fail_msg("%s", err);
        return st == VSI_ERR_OUT_OF_MEMORY ? EXIT_RUN_FAILED : EXIT_USAGE;
    }
    int code = 0;
    const char *file = NULL;
    if (!stage_open(out, &file, err, sizeof err)) {
        fail_msg("%s", err);
        code = EXIT_RUN_FAILED;
        goto done;
    }
    atomic_store(&g_phase, PHASE_WRITE);
    vsi_colmap_import_info info;
    st = vsi_colmap_import(m, &o, NULL, file, &info, err, sizeof err);
    if (st != VSI_OK) {
        discard_stages();
        fail_msg("%s", path_shown(err, file, out));
        code = st == VSI_ERR_INVALID_ARGUMENT ? EXIT_USAGE : EXIT_RUN_FAILED;
        goto done;
    }
    if ((code = finish_uncancellable()) != 0) goto done;
    char cbuf[96] = "";
    if (o.masks)
        snprintf(cbuf, sizeof cbuf, ", %zu contours from %zu masks", info.contours, info.masks);
    if (!quiet)
        fprintf(stderr,
                "vsi: %s: %zu cameras, %zu images (%s); kept %zu of %zu points (%zu short tracks, "
                "%zu large errors, %zu outside the crop, %zu repeats), %zu speculars%s%s -> %s\n",
                model, m->ncameras, m->nimages, m->binary ? "binary" : "text", info.points_kept,
                info.points_read, info.dropped_track, info.dropped_error, info.dropped_crop,
                info.dropped_duplicate, info.speculars, cbuf, info.has_domain ? ", a domain" : "",
                out);
done:
    vsi_colmap_free(m);
    return code;
}
