/*
 * render.c — `vsi render`: a .vdb level set to a shaded picture.
 */
#include "cli.h"

int cmd_render(const args *a, int argc, char **argv) {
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
        if (vsi_parse_file_ex(cons, VSI_PARSE_ALLOW_NO_POINTS, p, NULL, err, sizeof err) !=
            VSI_OK) {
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
        fail_msg("cannot write the picture %s: %s", cfg.out_render,
                 lib_error(file, cfg.out_render));
        discard_stages();
        code = EXIT_RUN_FAILED;
        goto done;
    }
    if ((code = finish_uncancellable()) != 0) goto done;
    if (!cfg.quiet)
        fprintf(stderr, "vsi: wrote %s (%dx%d) in %.2f s\n", cfg.out_render, cfg.ropt.width,
                cfg.ropt.height, now_seconds() - t0);
done:
    vsi_result_free(r);
    vsi_problem_free(p);
    return code;
}
