/*
 * demo.c — `vsi demo`: the shipped example, reconstructed end to end.
 */
#include "cli.h"

/* The shipped example: beside the executable (build or install tree), else
 * in the source tree it was built from. */
static int find_example(const char *name, char *out, size_t n, char *tried, size_t tn) {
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

int cmd_demo(const args *a, int argc, char **argv) {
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
    int code = 0;
    vsi_problem *p = problem_with_options(a, &cfg, &code);
    if (!p) return code;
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
    code = run_reconstruct(&cfg, p);
    if (code == 0 && !cfg.quiet)
        fprintf(stderr, "vsi: demo: wrote %s, %s, %s and %s\n", o_vdb, o_ply, o_json, o_png);
    return code;
}
