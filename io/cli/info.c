/*
 * info.c — `vsi info`: a description of a .vdb file.
 */
#include "cli.h"

int cmd_info(const args *a, int argc, char **argv) {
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
