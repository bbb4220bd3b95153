/*
 * progress.c — the live progress line of a solve (the library's progress
 * callback), and the stop a first signal asks for.
 */
#include "cli.h"

static void format_eta(char *buf, size_t n, double seconds) {
    if (!(seconds >= 0) || seconds > 1e7)
        snprintf(buf, n, "?");
    else if (seconds < 60)
        snprintf(buf, n, "%.0fs", seconds);
    else if (seconds < 3600)
        snprintf(buf, n, "%dm%02ds", (int)(seconds / 60), (int)fmod(seconds, 60));
    else
        snprintf(buf, n, "%dh%02dm", (int)(seconds / 3600), (int)fmod(seconds / 60, 60));
}

int on_progress(const vsi_progress *info, void *user) {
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
    if (info->rays_total > 0)
        snprintf(rays, sizeof rays, "  rays %d/%d", info->rays_hit, info->rays_total);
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
        fprintf(stderr, "vsi: %s %d/%d  E %.6g  %s %.4g vox/it%s  %.1fs  ETA<=%s\n", stage, it + 1,
                max, info->e_total, what, speed, rays, t, eta);
    }
    return 0;
}

void progress_end(progress_state *ps) {
    if (ps->line_open) {
        fputs("\r\033[K", stderr);
        fflush(stderr);
        ps->line_open = 0;
    }
}
