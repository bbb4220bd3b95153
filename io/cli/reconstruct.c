/*
 * reconstruct.c — `vsi reconstruct`: read the constraints, solve, write
 * every requested output (staged), with the report's run object.
 */
#include "cli.h"

/* The report's run object: the command line, input, and what the run did. */
static char *build_run_json(const run_cfg *cfg, const vsi_problem *p, const vsi_parse_info *info,
                            int interrupted_sig) {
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
        for (size_t k = 0; k < info->count; k++)
            sb_printf(&b, "%s%zu", k ? ", " : "", info->lines[k]);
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

/* Writes every requested output from r (staged, then all renamed). */
static int write_outputs(const run_cfg *cfg, const vsi_result *r, const char *run_json) {
    char err[PATH_MAX + 512];
    const char *file = NULL;
    double t0;
    struct {
        const char *path;
        const char *what;
    } outs[4] = {{cfg->out_vdb, "level set"},
                 {cfg->out_mesh, "mesh"},
                 {cfg->out_render, "picture"},
                 {cfg->out_report, "report"}};
    for (int i = 0; i < 4; i++) {
        if (!outs[i].path) continue;
        if (!stage_open(outs[i].path, &file, err, sizeof err)) {
            fail_msg("%s", err);
            discard_stages();
            return 0;
        }
        t0 = now_seconds();
        vsi_status st;
        const unsigned flags =
            (cfg->timings ? VSI_WRITE_TIMINGS : 0u) | (cfg->fog ? VSI_WRITE_FOG : 0u);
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
int run_reconstruct(const run_cfg *cfg, vsi_problem *p) {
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
            const int vanished = s.fault_code == VSI_FAULT_VANISHED;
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

int cmd_reconstruct(const args *a, int argc, char **argv) {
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
    } outs[] = {{O_OUTPUT_VDB, &cfg.out_vdb},
                {O_MESH, &cfg.out_mesh},
                {O_REPORT, &cfg.out_report},
                {O_RENDER, &cfg.out_render}};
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
    int code = 0;
    vsi_problem *p = problem_with_options(a, &cfg, &code);
    if (!p) return code;
    g_quiet_signals = cfg.quiet;
    return run_reconstruct(&cfg, p);
}
