#!/usr/bin/env bash
# test_oracle.sh — the study's scenes at reduced size (48 across): vsi_score
# scores the truth at ~0 on each, and the oracle's Hermite RBF (vsi_rbf, the
# reference row of docs/accuracy.md) is as accurate as measured. Bounds:
# the measured value times 1.5 (the value beside each, engine-independent:
# this tests the generator, the scorer and vsi_rbf, not vsi).
#
#   bash test_oracle.sh VSI_SCENE VSI_SCORE VSI_RBF [REPORT]
#
# With REPORT given, prints the measured values instead of checking them.
set -u
SCENE=${1:?usage: test_oracle.sh VSI_SCENE VSI_SCORE VSI_RBF}
SCORE=${2:?} RBF=${3:?} REPORT=${4:-}
HERE=$(cd "$(dirname "$0")" && pwd)
. "$HERE/scenes.sh"
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
R=48
fail=0
# check NAME RESULT.vdb SCENE [--expect ...]
check() {
    local name=$1 res=$2 s=$3; shift 3
    if [ -n "$REPORT" ]; then
        "$SCORE" --truth "$T/$s.truth" --constraints "$T/$s.txt" "$res" |
            awk -v n="$name" '$1 ~ /^(rms_voxels|max_voxels|coverage_size|points_max_voxels|points_normal_mean_deg|rays_angle_mean_deg|rays_missed)$/ { printf "%s %s %s\n", n, $1, $2 }'
        return
    fi
    if "$SCORE" --truth "$T/$s.truth" --constraints "$T/$s.txt" "$res" "$@" > "$T/out" 2> "$T/err"; then
        echo "ok   $name"
    else
        echo "FAIL $name"; cat "$T/err"; fail=1
    fi
}
rbf() { # SCENE: the oracle's RBF at R across
    "$SCORE" --truth "$T/$1.truth" --constraints "$T/$1.txt" --oracle "$T/$1.oracle" > /dev/null &&
        "$RBF" -q --oracle "$T/$1.oracle" -o "$T/$1_rbf.vdb" --resolution $R \
            --domain "$(awk '$1 == "domain" { print $2 "," $3 "," $4 "," $5 "," $6 "," $7 }' "$T/$1.txt")" ||
        { echo "FAIL vsi_rbf on $1"; fail=1; }
}
# measured 0.004-0.041 voxel RMS (the meshing of the truth), points 0.002-0.030
TRUTH='--expect rms_voxels<0.06 --expect coverage_size>0.999 --expect points_max_voxels<0.05 --expect rays_missed<1'
for s in octant40 sunsphere object window closedpoints; do
    "scene_$s" "$T" --truth-vdb "$T/${s}_truth.vdb" --resolution $R 2> /dev/null || { echo "FAIL scene $s"; fail=1; }
    # shellcheck disable=SC2086
    check "$s: the truth scores ~0" "$T/${s}_truth.vdb" "$s" $TRUTH
    rbf "$s"
done
# The oracle RBF at 48 across, measured (vsi_rbf of this commit) in the comments.
# measured rms 0.0273, coverage 1, points 0.0404, normals 0.93 deg
check "octant40: oracle RBF" "$T/octant40_rbf.vdb" octant40 \
    --expect 'rms_voxels<0.041' --expect 'coverage_size>0.99' --expect 'points_max_voxels<0.061' \
    --expect 'points_normal_mean_deg<1.4'
# measured rms 0.0308, coverage 1, points 0.0351, normals 0.49 deg, rays 0.74 deg
check "sunsphere: oracle RBF" "$T/sunsphere_rbf.vdb" sunsphere \
    --expect 'rms_voxels<0.046' --expect 'coverage_size>0.99' --expect 'points_max_voxels<0.053' \
    --expect 'points_normal_mean_deg<0.74' --expect 'rays_angle_mean_deg<1.1' --expect 'rays_missed<1'
# measured rms 0.0418, coverage 1, points 0.0507, normals 1.06 deg, rays 1.00 deg
check "object: oracle RBF" "$T/object_rbf.vdb" object \
    --expect 'rms_voxels<0.063' --expect 'coverage_size>0.99' --expect 'points_max_voxels<0.076' \
    --expect 'points_normal_mean_deg<1.6' --expect 'rays_angle_mean_deg<1.5' --expect 'rays_missed<1'
# measured rms 0.00508, coverage 1, points 0.0018, rays 0.062 deg
check "window: oracle RBF" "$T/window_rbf.vdb" window \
    --expect 'rms_voxels<0.0076' --expect 'coverage_size>0.99' --expect 'points_max_voxels<0.0027' \
    --expect 'rays_angle_mean_deg<0.093' --expect 'rays_missed<1'
# measured rms 0.164, coverage 0.929, points 0.0357, normals 0.75 deg
check "closedpoints: oracle RBF" "$T/closedpoints_rbf.vdb" closedpoints \
    --expect 'rms_voxels<0.25' --expect 'coverage_size>0.89' --expect 'points_max_voxels<0.054' \
    --expect 'points_normal_mean_deg<1.13'
exit $fail
