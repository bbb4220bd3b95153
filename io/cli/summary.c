/*
 * summary.c — what a solve prints when it ends: the residual of each
 * constraint (with -v) and the one-line summary.
 */
#include "cli.h"

static const char *kind_name(vsi_constraint_kind k) {
    const char *name = vsi_constraint_kind_name(k);
    return name ? name : "?";
}

static size_t line_of(const vsi_parse_info *info, size_t i) {
    if (!info->lines || i < info->first_index || i - info->first_index >= info->count) return 0;
    return info->lines[i - info->first_index];
}

/* Warnings (rays that miss) and, with --verbose, every residual. */
void print_residuals(const run_cfg *cfg, const vsi_result *r, const vsi_parse_info *info) {
    if (cfg->quiet) return;
    size_t n = vsi_result_residual_count(r);
    size_t missed = 0;
    for (size_t i = 0; i < n; i++) {
        vsi_residual res;
        if (vsi_result_residual(r, i, &res) != VSI_OK) continue;
        size_t line = line_of(info, i);
        if (cfg->verbose) {
            if (res.kind == VSI_POINT)
                fprintf(stderr, "vsi:   %s:%zu point: phi %+.4f voxels\n", cfg->input, line,
                        res.phi_voxels);
            else if (res.hit)
                fprintf(stderr, "vsi:   %s:%zu %s: hit at depth %.6g, normal off by %.3f deg\n",
                        cfg->input, line, kind_name(res.kind), res.depth, res.angle_deg);
            else
                fprintf(stderr, "vsi:   %s:%zu %s: the ray misses the surface\n", cfg->input, line,
                        kind_name(res.kind));
        }
        if (res.kind != VSI_POINT && !res.hit) {
            if (!cfg->verbose && missed < 10)
                fprintf(stderr,
                        "vsi: warning: %s:%zu: the %s ray misses the surface; this constraint had "
                        "no effect\n",
                        cfg->input, line, kind_name(res.kind));
            missed++;
        }
    }
    if (!cfg->verbose && missed > 10)
        fprintf(stderr, "vsi: warning: ... and %zu more rays miss the surface\n", missed - 10);
}

void print_summary(const run_cfg *cfg, const vsi_summary *s, int sig) {
    if (cfg->quiet) return;
    char stop[64];
    if (s->stop_reason == VSI_STOP_CANCELLED && sig)
        snprintf(stop, sizeof stop, "cancelled (%s)", signal_name(sig));
    else
        snprintf(stop, sizeof stop, "%s", vsi_stop_reason_string(s->stop_reason));
    char angles[96];
    if (s->rays_total == 0)
        snprintf(angles, sizeof angles, "no normal constraints");
    else if (s->rays_hit == 0)
        snprintf(angles, sizeof angles, "normal error n/a (no ray hits the surface)");
    else
        snprintf(angles, sizeof angles, "normal error mean %.2f deg, max %.2f deg",
                 s->mean_angle_deg, s->max_angle_deg);
    char init[64] = "";
    if (s->init_iterations > 0)
        snprintf(init, sizeof init, " (after %d of the initial surface)", s->init_iterations);
    fprintf(
        stderr,
        "vsi: %d iterations%s, %s; max point residual %.3g voxels; %s; rays hit %d/%d; %.2f s\n",
        s->iterations, init, stop, s->max_point_residual_voxels, angles, s->rays_hit, s->rays_total,
        now_seconds() - g_start_time);
    if (cfg->verbose) {
        const char *iname = vsi_init_name(s->init_used),
                   *sname = vsi_smoothing_name(s->smoothing_used);
        fprintf(stderr, "vsi:   initial surface %s (%d iterations, %.2f s); flow %.2f s\n",
                iname ? iname : "?", s->init_iterations, s->seconds_init, s->seconds_flow);
        fprintf(stderr,
                "vsi:   smoothing %s; voxel size %.6g; domain [%g, %g, %g] - [%g, %g, %g]\n",
                sname ? sname : "?", s->voxel_size, s->domain_min[0], s->domain_min[1],
                s->domain_min[2], s->domain_max[0], s->domain_max[1], s->domain_max[2]);
        char vol[64];
        if (isnan(s->volume))
            snprintf(vol, sizeof vol, "none (an open surface)");
        else
            snprintf(vol, sizeof vol, "%.6g", s->volume);
        fprintf(stderr,
                "vsi:   %llu active voxels, %.1f MB; E %.6g (E_N %.6g, E_P %.6g, "
                "area %.6g); volume %s\n",
                (unsigned long long)s->active_voxels, (double)s->grid_bytes / 1048576.0, s->e_total,
                s->e_normal, s->e_point, s->area, vol);
    }
}
