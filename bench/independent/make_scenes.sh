#!/bin/sh
# make_scenes.sh DIR: writes the 20 scenes DIR/SHAPE_sSEED_pP_hH.txt (5 shapes,
# seeds 3 and 7, 25 points + 25 highlights or 12 + 40); deterministic.
set -e
[ $# -eq 1 ] || { echo "usage: $0 DIR" >&2; exit 2; }
D=$(cd "$(dirname "$0")" && pwd)
mkdir -p "$1"
for shape in superellipsoid peanut flatellipsoid bumpy torus; do
    for seed in 3 7; do
        for ph in "25 25" "12 40"; do
            set -- "$1" $ph
            python3 "$D/gen.py" $shape $seed $2 $3 "$1/${shape}_s${seed}_p$2_h$3.txt"
        done
    done
done
