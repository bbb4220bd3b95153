/*
 * main.c — the `vsi` program's entry: command dispatch, global --help and
 * --version, and the usage-error exit.
 */
#include "cli.h"

double g_start_time;

/* Prints msg and the command's usage line (or the global hint); exit 2. */
int usage_error(const cmd_spec *c, const char *msg) {
    fail_msg("%s", msg);
    if (c)
        fprintf(stderr, "usage: %s\n(see 'vsi %s --help')\n", c->usage, c->name);
    else
        fputs("usage: vsi COMMAND [options]  (see 'vsi --help')\n", stderr);
    return EXIT_USAGE;
}

int main(int argc, char **argv) {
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
            snprintf(msg, sizeof msg,
                     "'vsi help' takes one command name (reconstruct, render, info, demo, import "
                     "or highlights)");
            return usage_error(NULL, msg);
        }
        print_command_help(stdout, cmd);
        return 0;
    }
    for (int i = 0; i < NCOMMANDS; i++)
        if (strcmp(c, COMMANDS[i].name) == 0) cmd = &COMMANDS[i];
    if (!cmd) {
        char msg[256];
        snprintf(
            msg, sizeof msg,
            "unknown %s '%.60s' (expected reconstruct, render, info, demo, import or highlights)",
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
    if (!ok) {
        free(a.pos);
        return usage_error(cmd, err);
    }
    int code;
    switch (cmd->bit) {
    case CMD_RECONSTRUCT: code = cmd_reconstruct(&a, argc, argv); break;
    case CMD_RENDER: code = cmd_render(&a, argc, argv); break;
    case CMD_INFO: code = cmd_info(&a, argc, argv); break;
    case CMD_IMPORT: code = cmd_import(&a, argc, argv); break;
    case CMD_HIGHLIGHTS: code = cmd_highlights(&a, argc, argv); break;
    default: code = cmd_demo(&a, argc, argv); break;
    }
    free(a.pos);
    /* A signal that came too late to stop anything still says "interrupted". */
    if (code == 0 && atomic_load(&g_signal)) code = EXIT_INTERRUPTED;
    return code;
}
