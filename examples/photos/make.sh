#!/bin/sh
# make.sh — makes this photo set with the accuracy generator (README.md):
#
#   sh examples/photos/make.sh build/bench/accuracy/vsi_scene [DIR]
#
# writes into DIR (default: this directory) the COLMAP model of 12 cameras
# around a glossy ellipsoid with 40 surface points (model/), their images
# lit by a flash at each camera (images/) and silhouette masks (masks/), the
# true highlight pixels (highlights.txt), the generator's own constraint file
# (scene.txt) and the ground truth (truth.txt). ctest photos_example checks
# that the shipped files are what this makes.
set -e
scene=${1:?usage: make.sh VSI_SCENE [DIR]}
case $scene in /*) ;; *) scene=$PWD/$scene ;; esac
dir=${2:-$(dirname "$0")}
mkdir -p "$dir"
cd "$dir"
"$scene" --shape ellipsoid:0,0,0,1,0.7,0.5 --points 40 --cameras sphere:12:3.5 --flash --seed 2 \
    --colmap model --highlights highlights.txt --images images --masks masks \
    -o scene.txt --truth truth.txt
