#!/bin/sh
# selftest.sh: the scorer on meshes of the true surfaces (expect rms 0,
# coverage 1) and on the same meshes offset 0.02 along the normal, scored at
# voxel 0.05 (expect rms 0.4; coverage 1: the offset is below every shape's
# threshold).
D=$(cd "$(dirname "$0")" && pwd)
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
for s in superellipsoid peanut flatellipsoid bumpy torus; do
    python3 "$D/mkmesh.py" $s 5 "$T/a.ply"
    printf "%-15s exact  " $s
    python3 "$D/score.py" $s "$T/a.ply" 0.05
    python3 "$D/mkmesh.py" $s 5 "$T/b.ply" 0.02
    printf "%-15s +0.02  " $s
    python3 "$D/score.py" $s "$T/b.ply" 0.05
done
