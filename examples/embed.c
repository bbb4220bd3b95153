/* embed.c: the smallest useful program embedding vsi, in C against vsi.h.
 *
 * Twelve points on the unit sphere (an icosahedron's vertices) and six
 * normals seen along rays from outside; reconstruct, print the residuals,
 * write the level set. Usage: embed [OUT.vdb]
 */
#include "vsi.h"

#include <math.h>
#include <stdio.h>

static int progress(const vsi_progress *p, void *user) {
    (void)user;
    if (p->iteration % 100 == 0)
        fprintf(stderr, "%s %d/%d  E = %.5g\n", p->stage == VSI_STAGE_INIT ? "init" : "flow",
                p->iteration, p->max_iterations, p->e_total);
    return 0; /* non-zero would stop the solve at this iteration */
}

int main(int argc, char **argv) {
    const char *out = argc > 1 ? argv[1] : "embed.vdb";
    const double g = (1 + sqrt(5.0)) / 2, s = 1 / sqrt(1 + g * g);
    const double ico[12][3] = {{-1, g, 0}, {1, g, 0}, {-1, -g, 0}, {1, -g, 0},
                               {0, -1, g}, {0, 1, g}, {0, -1, -g}, {0, 1, -g},
                               {g, 0, -1}, {g, 0, 1}, {-g, 0, -1}, {-g, 0, 1}};
    vsi_problem *p = vsi_problem_new();
    if (!p) return 1;
    for (int i = 0; i < 12; ++i) {
        const double x[3] = {ico[i][0] * s, ico[i][1] * s, ico[i][2] * s};
        if (vsi_add_point(p, x, NULL) != VSI_OK) goto fail;
    }
    /* Normals along the six axis rays: on the unit sphere N = -r. */
    for (int a = 0; a < 6; ++a) {
        double o[3] = {0, 0, 0}, d[3] = {0, 0, 0}, n[3] = {0, 0, 0};
        const double sign = a % 2 ? -1 : 1;
        o[a / 2] = 4 * sign;
        d[a / 2] = -sign;
        n[a / 2] = sign;
        if (vsi_add_normal(p, o, d, n, NULL) != VSI_OK) goto fail;
    }
    vsi_set_param(p, VSI_PARAM_RESOLUTION, 48);
    vsi_set_param(p, VSI_PARAM_MAX_ITERATIONS, 300);

    vsi_result *r = NULL;
    if (vsi_solve(p, progress, NULL, &r) != VSI_OK) goto fail;
    vsi_summary sm;
    vsi_result_summary(r, &sm);
    printf("%s after %d iterations; max |phi| at the points %.3f voxels; "
           "normals: %d/%d rays hit, mean angle %.2f deg\n",
           vsi_stop_reason_string(sm.stop_reason), sm.iterations, sm.max_point_residual_voxels,
           sm.rays_hit, sm.rays_total, sm.mean_angle_deg);
    for (size_t i = 0; i < vsi_result_residual_count(r); ++i) {
        vsi_residual res;
        vsi_result_residual(r, i, &res);
        if (res.kind == VSI_POINT) printf("  point %zu: phi = %+.3f voxels\n", i, res.phi_voxels);
        else if (res.hit) printf("  ray %zu: hit at depth %.3f, angle %.2f deg\n", i, res.depth, res.angle_deg);
        else printf("  ray %zu: misses the surface\n", i);
    }
    if (vsi_result_write_vdb(r, out) != VSI_OK) {
        vsi_result_free(r);
        goto fail;
    }
    printf("wrote %s\n", out);
    vsi_result_free(r);
    vsi_problem_free(p);
    return 0;
fail:
    fprintf(stderr, "embed: %s\n", vsi_last_error());
    vsi_problem_free(p);
    return 1;
}
