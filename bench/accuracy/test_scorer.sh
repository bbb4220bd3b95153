#!/usr/bin/env bash
# test_scorer.sh — vsi_score gives ~0 on the truth and the right error on a
# deliberately wrong surface.
#
#   bash test_scorer.sh VSI_SCENE VSI_SCORE [VSI]
#
# The truth as a level set (64 voxels across) and as a mesh score ~0 with
# full completeness, every point on it, every ray hitting it at its true hit.
# A sphere shifted by s = 3 voxels along x scores what geometry says: the
# distance from its point at angle theta to the true sphere is s|cos theta|
# to first order, so max = s, RMS = s/sqrt(3) = 1.73 voxels, and the part of
# the truth within 1.5 voxels of it (|cos theta| <= 1/2) is half its area:
# completeness 0.5. The region of interest of points bounding an octant is
# an eighth of the sphere.
set -u
SCENE=${1:?usage: test_scorer.sh VSI_SCENE VSI_SCORE [VSI]}
SCORE=${2:?usage: test_scorer.sh VSI_SCENE VSI_SCORE [VSI]}
HERE=$(cd "$(dirname "$0")" && pwd)
. "$HERE/scenes.sh"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fail=0
check() { # NAME, then vsi_score arguments
    local name=$1; shift
    if "$SCORE" "$@" > "$T/out" 2> "$T/err"; then
        echo "ok   $name"
    else
        echo "FAIL $name"; cat "$T/err"; fail=1
    fi
}

# Domain [-1.5, 1.5]^3, 64 across: h = 3/64.
"$SCENE" --shape sphere:0,0,0,1 --points 20 --cameras sphere:25:3.5 --flash --seed 4 -o "$T/s.txt" \
    --truth "$T/s.truth" --truth-vdb "$T/s.vdb" --truth-obj "$T/s.obj" --resolution 64 2> /dev/null
H=0.046875
check "truth as a level set scores ~0" --truth "$T/s.truth" --constraints "$T/s.txt" "$T/s.vdb" \
    --expect 'rms_voxels<0.03' --expect 'max_voxels<0.05' --expect 'completeness>0.999' \
    --expect 'points_max_voxels<0.02' --expect 'rays_missed<1' --expect 'rays_offset_max_voxels<0.02' \
    --expect 'rays_angle_max_deg<0.05' --expect 'points_normal_max_deg<0.05' --expect 'roi_fraction>0.999'
check "truth as a mesh scores ~0" --truth "$T/s.truth" --constraints "$T/s.txt" "$T/s.obj" --voxel-size $H \
    --expect 'rms_voxels<0.01' --expect 'max_voxels<0.02' --expect 'completeness>0.999' \
    --expect 'points_max_voxels<0.02' --expect 'rays_missed<1' --expect 'rays_offset_max_voxels<0.02' \
    --expect 'rays_angle_max_deg<0.5'

# The wrong surface: the sphere moved by 3 voxels.
"$SCENE" --shape sphere:0.140625,0,0,1 -o "$T/w.txt" --truth-vdb "$T/shifted.vdb" --resolution 64 \
    --domain -1.5,-1.5,-1.5,1.5,1.5,1.5 2> /dev/null
check "a sphere shifted by 3 voxels" --truth "$T/s.truth" --constraints "$T/s.txt" "$T/shifted.vdb" \
    --expect 'max_voxels>2.9' --expect 'max_voxels<3.1' --expect 'rms_voxels>1.65' --expect 'rms_voxels<1.85' \
    --expect 'completeness>0.45' --expect 'completeness<0.55' --expect 'max_size>0.068' \
    --expect 'points_max_voxels>2'

# The region of interest of points on the three quarter circles bounding an
# octant: the cone over their hull is the octant, an eighth of the sphere.
arcs=""
for t in 0 15 30 45 60 75; do
    c=$(awk -v t=$t 'BEGIN { printf "%.12g,%.12g", cos(t * atan2(1, 1) / 45), sin(t * atan2(1, 1) / 45) }')
    a=${c%,*}; b=${c#*,}
    arcs="$arcs --point=$a,$b,0 --point=0,$a,$b --point=$b,0,$a"
done
"$SCENE" --shape sphere:0,0,0,1 $arcs -o "$T/arcs.txt" --truth "$T/arcs.truth" 2> /dev/null
check "the region of points bounding an octant is an eighth" --truth "$T/arcs.truth" \
    --constraints "$T/arcs.txt" --expect 'roi_fraction>0.1235' --expect 'roi_fraction<0.1265' \
    --expect 'roi_positions>17'
exit $fail
