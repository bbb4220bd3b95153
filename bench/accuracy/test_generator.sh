#!/usr/bin/env bash
# test_generator.sh — vsi_scene's records are exact on noiseless scenes.
#
#   bash test_generator.sh VSI_SCENE VSI_SCORE [VSI]
#
# For a sphere, the ellipsoid, a torus (highlights at saddles, shadows, self
# occlusion) and the car window, under the sun and a flash, with apparent
# contours: the normal the library computes from every record (eq. 1 for a
# specular record, eq. 2 for a contour) matches the true normal at the ray's
# true first crossing (its graze point for a contour) within 0.05 degrees;
# every ray meets the truth; every point lies on it; the expected numbers of
# records come out. vsi_score's true normal is the gradient of the exact
# signed distance, not the generator's analytic normal. Then: the same seed
# gives the same file, and point noise is in world units.
set -u
SCENE=${1:?usage: test_generator.sh VSI_SCENE VSI_SCORE [VSI]}
SCORE=${2:?usage: test_generator.sh VSI_SCENE VSI_SCORE [VSI]}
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
exact='--expect records_angle_max_deg<0.05 --expect records_rays_true_missed<1 --expect records_point_truth_max_voxels<1e-6'

"$SCENE" --shape sphere:0.1,-0.2,0.3,1 --points 12 --cameras sphere:20:3.5 --flash --sun 0.3,0.2,1 --contours 6 \
    -o "$T/s.txt" --truth "$T/s.truth" 2> /dev/null
check "sphere: flash, sun, contours" --truth "$T/s.truth" --constraints "$T/s.txt" $exact \
    --expect 'specular>30' --expect 'contour>119' --expect 'records_contour_angle_max_deg<0.05'

"$SCENE" --shape torus:0,0,0,1,0.35 --points 10 --cameras sphere:30:3.5 --flash --sun 0.3,0.2,1 --contours 8 \
    -o "$T/t.txt" --truth "$T/t.truth" 2> /dev/null
check "torus: flash, sun (saddles, shadows), contours" --truth "$T/t.truth" --constraints "$T/t.txt" $exact \
    --expect 'specular>60' --expect 'contour>200'

scene_object "$T" 2> /dev/null
check "object (Fig. 2): 22 points, 25 flash highlights" --truth "$T/object.truth" --constraints "$T/object.txt" \
    $exact --expect 'points>21' --expect 'points<23' --expect 'specular>24' --expect 'specular<26'

scene_window "$T" 2> /dev/null
check "window (Fig. 1): 2 corners, sun highlights along a path" --truth "$T/window.truth" \
    --constraints "$T/window.txt" $exact --expect 'points>1' --expect 'specular>35' --expect 'specular<42'

scene_contour "$T" 2> /dev/null
check "contours: 48 rays grazing the ellipsoid" --truth "$T/contour.truth" --constraints "$T/contour.txt" \
    $exact --expect 'contour>47' --expect 'records_contour_graze_max_voxels<0.001'

# Determinism: the same command gives the same bytes.
scene_object "$T" --point-noise 0.01 --ray-noise 1 2> /dev/null && cp "$T/object.txt" "$T/a.txt"
scene_object "$T" --point-noise 0.01 --ray-noise 1 2> /dev/null
if cmp -s "$T/a.txt" "$T/object.txt"; then echo "ok   same seed, same file"; else echo "FAIL same seed, same file"; fail=1; fi

# Noise: sigma = 0.01 world units moves points off the unit sphere by
# |N(0, sigma^2)| radially: the largest of 200 lies near 2.6 sigma.
"$SCENE" --shape sphere:0,0,0,1 --points 200 --point-noise 0.01 -o "$T/n.txt" --truth "$T/n.truth" 2> /dev/null
check "point noise in world units" --truth "$T/n.truth" --constraints "$T/n.txt" --voxel-size 0.01 \
    --expect 'records_point_truth_max_voxels>1.5' --expect 'records_point_truth_max_voxels<4.5'

# Direction noise: a flash ray from distance D = 3.5 turned by a small angle
# a meets the unit sphere at incidence asin(D sin a) ~ 3.5 a, and that is the
# angle between its N = -r and the true normal; the turn's mean is 1.2533
# sigma, so sigma = 1 degree gives a mean error near 4.4 degrees. A sun
# turned by a turns the bisector N by a/2: mean 0.63 degrees.
"$SCENE" --shape sphere:0,0,0,1 --points 1 --cameras sphere:100:3.5 --flash --ray-noise 1 \
    -o "$T/r.txt" --truth "$T/r.truth" 2> /dev/null
check "ray noise in degrees (flash on a sphere)" --truth "$T/r.truth" --constraints "$T/r.txt" \
    --expect 'records_angle_mean_deg>3.8' --expect 'records_angle_mean_deg<5.0'
scene_window "$T" --light-noise 1 2> /dev/null
check "light noise in degrees (the window's sun)" --truth "$T/window.truth" --constraints "$T/window.txt" \
    --expect 'records_angle_mean_deg>0.45' --expect 'records_angle_mean_deg<0.8'
exit $fail
