#!/usr/bin/env bash
# claims.sh — the paper's qualitative claims, tested at reduced sizes.
#
#   bash claims.sh test   VSI_SCENE VSI_SCORE VSI    (ctest: exit 1 if one fails)
#   bash claims.sh report VSI_SCENE VSI_SCORE VSI    (the markdown table of
#                                                     docs/accuracy.md)
#
# Both modes run the same reconstructions with the `vsi` program and print
# one table row per check: what is compared, the measured value, the bound,
# and whether it holds. Each bound is a measured value with a stated margin
# (the value it was set from is in the comment beside it); where the paper's
# claim does not hold, the check asserts what was measured instead and says
# so. About a minute on 2 cores.
set -u
MODE=${1:?usage: claims.sh test|report VSI_SCENE VSI_SCORE VSI}
SCENE=${2:?} SCORE=${3:?} VSI=${4:?}
HERE=$(cd "$(dirname "$0")" && pwd)
. "$HERE/scenes.sh"
W=$(mktemp -d)
trap 'rm -rf "$W"' EXIT
RES=32      # the window and the object, voxels across
OCT_RES=48  # the octant's closed domain [-1.25, 1.25]^3
fail=0

# solve NAME SCENE.txt TRUTH [vsi options]: reconstruct, then score against
# the truth with the scene's full constraint file ($FULL) and its region.
solve() {
    local name=$1 file=$2 truth=$3; shift 3
    if ! "$VSI" reconstruct "$file" -o "$W/$name.vdb" -q "$@" 2> "$W/$name.err"; then
        echo "claims: vsi reconstruct $name failed: $(cat "$W/$name.err")" >&2
        fail=1
        return
    fi
    "$SCORE" --truth "$truth" --constraints "$FULL" "$W/$name.vdb" > "$W/$name.score" 2>&1
}
val() { awk -v k="$2" '$1 == k { print $2 }' "$W/$1.score"; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (b == 0) print "inf"; else printf "%.3g", a / b }'; }

# check "WHAT" VALUE OP BOUND "NOTE": one row; OP is < or >.
rows=""
check() {
    local what=$1 v=$2 op=$3 bound=$4 note=$5 ok
    ok=$(awk -v v="$v" -v b="$bound" -v op="$op" 'BEGIN {
        if (v == "" || v == "null" || v == "inf") { print "FAIL"; exit }
        print ((op == "<" ? v + 0 < b + 0 : v + 0 > b + 0) ? "ok" : "FAIL") }')
    [ "$ok" = ok ] || fail=1
    rows="$rows| $what | $(printf '%.3g' "$v" 2> /dev/null || echo "$v") | $op $bound | $ok | $note |
"
}

# ---- Fig. 1: the car window, 2 corners and 39 sun highlights ----------------
scene_window "$W" 2> /dev/null
FULL=$W/window.txt
points_only "$FULL" > "$W/window_points.txt"
solve win_n "$FULL" "$W/window.truth" --resolution $RES
solve win_p "$W/window_points.txt" "$W/window.truth" --resolution $RES
"$VSI" reconstruct "$FULL" -o "$W/win_start.vdb" --resolution $RES --iterations 0 -q
solve win_ps "$W/window_points.txt" "$W/window.truth" --resolution $RES --init "$W/win_start.vdb"
# measured 0.141 (0.81 / 5.78 voxels): the plane of two points alone stands on edge
check "window: RMS with normals / points only" "$(ratio "$(val win_n rms_voxels)" "$(val win_p rms_voxels)")" \
    "<" 0.3 "holds: normals lower the error"
# measured 0.733 (0.81 / 1.11 voxels)
check "window: RMS with normals / points only from the same start plane" \
    "$(ratio "$(val win_n rms_voxels)" "$(val win_ps rms_voxels)")" "<" 0.85 \
    "holds at this size: the normals bend the sheet a little"
# measured 0.030 voxel; the engine's bound
check "window: max point residual with normals (voxels)" "$(val win_n points_max_voxels)" "<" 0.5 "holds"
check "window: rays that miss the result" "$(val win_n rays_missed)" "<" 0.5 "holds"
# measured mean 3.95, max 8.13 degrees
check "window: mean angle to N_i at the hits (deg)" "$(val win_n rays_angle_mean_deg)" "<" 6 \
    "measured; the normals are met to a few degrees, not exactly"
check "window: max angle to N_i at the hits (deg)" "$(val win_n rays_angle_max_deg)" "<" 12 "measured"

# ---- Fig. 2: the object, 22 points and 25 flash highlights -------------------
scene_object "$W" 2> /dev/null
FULL=$W/object.txt
points_only "$FULL" > "$W/object_points.txt"
solve obj_n "$FULL" "$W/object.truth" --resolution $RES
solve obj_p "$W/object_points.txt" "$W/object.truth" --resolution $RES
# measured 0.653 (0.50 / 0.77 voxels)
check "object: RMS with normals / points only" "$(ratio "$(val obj_n rms_voxels)" "$(val obj_p rms_voxels)")" \
    "<" 0.8 "holds: normals lower the error"
# measured 0.371 (5.6 / 15.2 degrees)
check "object: mean angle at the rays, with normals / points only" \
    "$(ratio "$(val obj_n rays_angle_mean_deg)" "$(val obj_p rays_angle_mean_deg)")" "<" 0.5 "holds"
# measured 0.254 voxel; the engine's bound
check "object: max point residual with normals (voxels)" "$(val obj_n points_max_voxels)" "<" 0.5 "holds"
check "object: rays that miss the result" "$(val obj_n rays_missed)" "<" 0.5 "holds"
# measured mean 5.62, max 13.4 degrees
check "object: mean angle to N_i at the hits (deg)" "$(val obj_n rays_angle_mean_deg)" "<" 8 \
    "measured; not exact"
check "object: max angle to N_i at the hits (deg)" "$(val obj_n rays_angle_max_deg)" "<" 20 "measured"

# ---- Fig. 3: (8) against (10) on the octant, 300 iterations -------------------
# From the true sphere in a closed domain, so that without a point term the
# start is a rest state and every change is the point term's doing.
scene_octant "$W" --truth-vdb "$W/octant_truth.vdb" --resolution $OCT_RES 2> /dev/null
FULL=$W/octant.txt
for pt in zhao paper sample; do
    solve oct_$pt "$FULL" "$W/octant.truth" --resolution $OCT_RES --iterations 300 --point-term $pt \
        --init "$W/octant_truth.vdb"
done
# measured 0.182 (0.128 / 0.701 degrees)
check "octant: normal deviation at the points, sample (9) / Zhao (8)" \
    "$(ratio "$(val oct_sample points_normal_mean_deg)" "$(val oct_zhao points_normal_mean_deg)")" "<" 0.5 \
    "holds for the engine's default point term"
# measured 0.134 (0.0151 / 0.113 voxels)
check "octant: RMS, sample (9) / Zhao (8)" \
    "$(ratio "$(val oct_sample rms_voxels)" "$(val oct_zhao rms_voxels)")" "<" 0.4 "holds"
# measured 19.1 (13.4 / 0.701 degrees): (11) as written tilts the surface at
# the points far more than (8) does
check "octant: normal deviation at the points, paper (10)/(11) / Zhao (8)" \
    "$(ratio "$(val oct_paper points_normal_mean_deg)" "$(val oct_zhao points_normal_mean_deg)")" ">" 5 \
    "does NOT hold for (11) as written: asserted as measured"
# measured 2.39 (0.270 / 0.113 voxels)
check "octant: RMS, paper (10)/(11) / Zhao (8)" \
    "$(ratio "$(val oct_paper rms_voxels)" "$(val oct_zhao rms_voxels)")" ">" 1.5 \
    "does NOT hold for (11) as written: asserted as measured"

printf '| check (reduced sizes: window and object %s across, octant %s) | measured | bound | | |\n' $RES $OCT_RES
printf '| --- | --- | --- | --- | --- |\n'
printf '%s' "$rows"
[ "$MODE" = test ] && exit $fail
exit 0
