/* Prints the size and field offsets of vsi.h's structs, for test_vsi.py to
 * compare with the ctypes declarations of io/python/vsi/_lib.py. */
#include <stddef.h>
#include <stdio.h>

#include "vsi.h"

#define S(T) printf(#T " %zu\n", sizeof(T))
#define F(T, f) printf(#T "." #f " %zu\n", offsetof(T, f))

int main(void)
{
    S(vsi_constraint_info); F(vsi_constraint_info, normal);
    S(vsi_progress); F(vsi_progress, max_speed); F(vsi_progress, elapsed_seconds);
    S(vsi_summary); F(vsi_summary, voxel_size); F(vsi_summary, active_voxels);
    F(vsi_summary, volume); F(vsi_summary, rays_hit); F(vsi_summary, fault); F(vsi_summary, fault_code);
    S(vsi_energy_record); F(vsi_energy_record, rays_hit);
    S(vsi_residual); F(vsi_residual, depth); F(vsi_residual, surface_normal);
    S(vsi_render_options); F(vsi_render_options, fov_deg);
    return 0;
}
