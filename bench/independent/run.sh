#!/bin/bash
# run.sh BUILD TAG RES [WORK]: reconstructs every scene of make_scenes.sh (made
# in WORK/scenes if missing; WORK defaults to /tmp/vsi_independent) with
# BUILD/vsi at RES across, one at a time, with --mesh, scores each mesh with
# score.py and prints one line a scene (name, RMS in voxels, coverage, wall
# seconds) and their means. Outputs go to WORK/TAG_rRES/. The environment
# reaches vsi; VSI_ARGS="..." adds options to every run.
set -u
[ $# -ge 3 ] || { echo "usage: $0 BUILD TAG RES [WORK]" >&2; exit 2; }
BIN=$1 TAG=$2 RES=$3 WORK=${4:-/tmp/vsi_independent}
D=$(cd "$(dirname "$0")" && pwd)
[ -d "$WORK/scenes" ] || sh "$D/make_scenes.sh" "$WORK/scenes" || exit 1
OUT=$WORK/${TAG}_r$RES
mkdir -p "$OUT"
printf "%-28s %10s %9s %8s\n" scene rms_voxels coverage wall_s
n=0 fails=0 srms=0 scov=0 stime=0
for f in "$WORK"/scenes/*.txt; do
    name=$(basename "$f" .txt)
    t0=$(date +%s.%N)
    # shellcheck disable=SC2086
    "$BIN/vsi" reconstruct "$f" -o "$OUT/$name.vdb" --resolution "$RES" -q \
        --mesh "$OUT/$name.ply" ${VSI_ARGS:-} 2> "$OUT/$name.err"
    rc=$?
    t1=$(date +%s.%N)
    wall=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.2f", b - a }')
    if [ $rc -ne 0 ]; then
        printf "%-28s %10s %9s %8s  (vsi exit %d: %s)\n" "$name" FAIL FAIL "$wall" $rc "$OUT/$name.err"
        fails=$((fails + 1))
        continue
    fi
    vox=$("$BIN/vsi" info "$OUT/$name.vdb" | awk '/voxel size:/ { print $3; exit }')
    read -r rms cov <<< "$(python3 "$D/score.py" "${name%%_*}" "$OUT/$name.ply" "$vox" |
        python3 -c 'import json, sys; d = json.load(sys.stdin); print(d["rms_voxels"], d["coverage"])')"
    printf "%-28s %10.4f %9.4f %8s\n" "$name" "$rms" "$cov" "$wall"
    n=$((n + 1))
    read -r srms scov stime <<< "$(awk -v a="$srms" -v b="$rms" -v c="$scov" -v d="$cov" -v e="$stime" -v f="$wall" \
        'BEGIN { print a + b, c + d, e + f }')"
done
[ $n -gt 0 ] && awk -v a="$srms" -v c="$scov" -v e="$stime" -v n=$n -v k=$fails \
    'BEGIN { printf "%-28s %10.4f %9.4f %8.2f  (%d scenes, %d failed)\n", "MEAN", a / n, c / n, e / n, n, k }'
[ $fails -eq 0 ]
