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
# (the value it was set from is in the comment beside it), by one rule:
#   - a ratio the claim wants below 1: halfway between the measured ratio
#     and 1 (the check fails if the measured effect halves);
#   - an angle residual: 1.5 times the measured value;
#   - a point residual: the engine tests' bound, 0.5 voxel; a ray that
#     misses: none;
#   - where the paper's claim does not hold, a ratio above 1: halfway between
#     1 and the measured ratio, so the check asserts what was measured and
#     fails when the engine changes it (then update the bound and the docs).
# Measured on the engine of commit c63e986 (2 cores). About 40 s.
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

# The paper's claims, on the paper's model: area smoothing (MODEL=area on
# the window's open plane start, volume, at fixed volume, on the closed
# starts: the engine's automatic choice until 2026-12-18; its default is
# now the bending model, the study's pick: study.sh).
MODEL=volume
# solve NAME SCENE.txt TRUTH [vsi options]: reconstruct with --smoothing
# $MODEL, then score against the truth with the scene's full constraint
# file ($FULL) and its region.
solve() {
    local name=$1 file=$2 truth=$3; shift 3
    if ! "$VSI" reconstruct "$file" -o "$W/$name.vdb" -q --smoothing "$MODEL" "$@" 2> "$W/$name.err"; then
        echo "claims: vsi reconstruct $name failed: $(cat "$W/$name.err")" >&2
        fail=1
        return
    fi
    "$SCORE" --truth "$truth" --constraints "$FULL" "$W/$name.vdb" > "$W/$name.score" 2>&1
}
val() { awk -v k="$2" '$1 == k { print $2 }' "$W/$1.score"; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (b == 0) print "inf"; else printf "%.3g", a / b }'; }


# check "WHAT" VALUE OP BOUND "NOTE" ["DETAIL"]: one row; OP is < or >.
rows=""
check() {
    local what=$1 v=$2 op=$3 bound=$4 note=$5 detail=${6:-} ok
    ok=$(awk -v v="$v" -v b="$bound" -v op="$op" 'BEGIN {
        if (v == "" || v == "null" || v == "inf") { print "FAIL"; exit }
        print ((op == "<" ? v + 0 < b + 0 : v + 0 > b + 0) ? "ok" : "FAIL") }')
    [ "$ok" = ok ] || fail=1
    rows="$rows| $what | $(printf '%.3g' "$v" 2> /dev/null || echo "$v")${detail:+ ($detail)} | $op $bound | $ok | $note |
"
}

# rcheck "WHAT" RUN_A RUN_B KEY OP BOUND "NOTE": the ratio of KEY in A to KEY in B.
rcheck() {
    local a b
    a=$(val "$2" "$4") b=$(val "$3" "$4")
    check "$1" "$(ratio "$a" "$b")" "$5" "$6" "$7" "$(printf '%.3g / %.3g' "$a" "$b" 2> /dev/null)"
}

# ---- Fig. 1: the car window, 2 corners and 39 sun highlights ----------------
MODEL=area
scene_window "$W" 2> /dev/null
FULL=$W/window.txt
points_only "$FULL" > "$W/window_points.txt"
solve win_n "$FULL" "$W/window.truth" --resolution $RES
solve win_p "$W/window_points.txt" "$W/window.truth" --resolution $RES
"$VSI" reconstruct "$FULL" -o "$W/win_start.vdb" --resolution $RES --iterations 0 -q
solve win_ps "$W/window_points.txt" "$W/window.truth" --resolution $RES --init "$W/win_start.vdb"
# measured 0.079 (0.448 / 5.67 voxels): the plane of two points alone stands on edge
rcheck "window: RMS with normals / points only" win_n win_p rms_voxels "<" 0.54 \
    "holds: normals lower the error"
# measured 0.401 (0.448 / 1.12 voxels)
rcheck "window: RMS with normals / points only from the same start plane" win_n win_ps rms_voxels "<" 0.70 \
    "holds: the normals bend the sheet"
# measured 0.018 voxel; the engine's bound
check "window: max point residual with normals (voxels)" "$(val win_n points_max_voxels)" "<" 0.5 "holds"
check "window: rays that miss the result" "$(val win_n rays_missed)" "<" 0.5 "holds"
# measured mean 1.60, max 3.59 degrees
check "window: mean angle to N_i at the hits (deg)" "$(val win_n rays_angle_mean_deg)" "<" 2.4 \
    "measured: the normals are met to a few degrees, not exactly"
check "window: max angle to N_i at the hits (deg)" "$(val win_n rays_angle_max_deg)" "<" 5.4 "measured"

# ---- Fig. 2: the object, 22 points and 25 flash highlights -------------------
MODEL=volume
scene_object "$W" 2> /dev/null
FULL=$W/object.txt
points_only "$FULL" > "$W/object_points.txt"
solve obj_n "$FULL" "$W/object.truth" --resolution $RES
solve obj_p "$W/object_points.txt" "$W/object.truth" --resolution $RES
# measured 0.521 (0.330 / 0.634 voxels)
rcheck "object: RMS with normals / points only" obj_n obj_p rms_voxels "<" 0.76 \
    "holds: normals lower the error"
# measured 0.325 (4.64 / 14.2 degrees)
rcheck "object: mean angle at the rays, with normals / points only" obj_n obj_p rays_angle_mean_deg "<" 0.66 \
    "holds"
# measured 0.114 voxel; the engine's bound
check "object: max point residual with normals (voxels)" "$(val obj_n points_max_voxels)" "<" 0.5 "holds"
check "object: rays that miss the result" "$(val obj_n rays_missed)" "<" 0.5 "holds"
# measured mean 4.64, max 13.7 degrees
check "object: mean angle to N_i at the hits (deg)" "$(val obj_n rays_angle_mean_deg)" "<" 7.0 \
    "measured: close, not exact"
check "object: max angle to N_i at the hits (deg)" "$(val obj_n rays_angle_max_deg)" "<" 21 "measured"

# ---- Fig. 3: (8) against (10) on the octant, 300 iterations -------------------
# From the true sphere in a closed domain, so that without a point term the
# start is a rest state and every change is the point term's doing.
scene_octant "$W" --truth-vdb "$W/octant_truth.vdb" --resolution $OCT_RES 2> /dev/null
FULL=$W/octant.txt
for pt in zhao paper sample; do
    solve oct_$pt "$FULL" "$W/octant.truth" --resolution $OCT_RES --iterations 300 --point-term $pt \
        --init "$W/octant_truth.vdb"
done
# measured 0.058 (0.124 / 2.15 degrees; 0.170 before the normal term was
# split from the bulk step, which now takes 11x longer steps)
rcheck "octant: normal deviation at the points (deg), sample (9) / Zhao (8)" oct_sample oct_zhao \
    points_normal_mean_deg "<" 0.59 "holds for the engine's default point term"
# measured 0.042 (0.0115 / 0.275 voxels; before: 0.118)
rcheck "octant: RMS (voxels), sample (9) / Zhao (8)" oct_sample oct_zhao rms_voxels "<" 0.56 "holds"
# measured 19.2 (41.3 / 2.15 degrees; before: 51.7): (11) as written tilts
# the surface at the points far more than (8) does
rcheck "octant: normal deviation at the points (deg), paper (10)/(11) / Zhao (8)" oct_paper oct_zhao \
    points_normal_mean_deg ">" 9.6 "does NOT hold for (11) as written: asserted as measured"
# measured 2.45 (0.672 / 0.275 voxels; before: 4.03)
rcheck "octant: RMS (voxels), paper (10)/(11) / Zhao (8)" oct_paper oct_zhao rms_voxels ">" 1.2 \
    "does NOT hold for (11) as written: asserted as measured"

printf '| check (reduced sizes: window and object %s across, octant %s) | measured | bound | | |\n' $RES $OCT_RES
printf '| --- | --- | --- | --- | --- |\n'
printf '%s' "$rows"
[ "$MODE" = test ] && exit $fail
exit 0
