# scenes.sh — the scenes of the accuracy experiments (sourced by
# experiments.sh and claims.sh). Each function writes DIR/NAME.txt (the
# constraint file) and DIR/NAME.truth (the ground truth); further arguments
# go to vsi_scene (noise, --truth-vdb, --resolution, ...). Needs $SCENE, the
# vsi_scene program.

# Fig. 3: 15 random points on 1/8 of the unit sphere (x, y, z > 0.03), in
# a domain that holds the whole sphere (so that the sphere is a closed
# surface there, a rest state of area at fixed volume).
OCTANT_SHAPE=sphere:0,0,0,1
scene_octant() {
    local dir=$1; shift
    "$SCENE" --shape $OCTANT_SHAPE --points 15 --point-box 0.03,0.03,0.03,1,1,1 --seed 3 \
        --domain -1.25,-1.25,-1.25,1.25,1.25,1.25 \
        -o "$dir/octant.txt" --truth "$dir/octant.truth" "$@"
}

# Fig. 1: a car window, the top of a cylinder of radius 10/3 (it sags 0.15
# at its sides) cut to 2 x 1.2; its two sharp corners as points; a fixed sun;
# 42 cameras along a wavy path 3 above it, of which 39 see the sun's
# highlight on the glass.
WINDOW_SHAPE=cylpatch:0,0,-3.3333333333,3.3333333333,1,0.6
scene_window() {
    local dir=$1; shift
    "$SCENE" --shape $WINDOW_SHAPE --point=-1,-0.6,0 --point=1,0.6,0 \
        --cameras wave:42:-4.6:1.9:-0.6:0.45:2.5:3 --sun 0.3,0.2,1 \
        -o "$dir/window.txt" --truth "$dir/window.truth" "$@"
}

# Fig. 2: an object, the ellipsoid (1, 0.7, 0.5); 22 random points and the
# camera-flash highlights of 25 cameras around it (one each).
OBJECT_SHAPE=ellipsoid:0,0,0,1,0.7,0.5
scene_object() {
    local dir=$1; shift
    "$SCENE" --shape $OBJECT_SHAPE --points 22 --cameras sphere:25:3.5 --flash --seed 2 \
        -o "$dir/object.txt" --truth "$dir/object.truth" "$@"
}

# Apparent contours: the same ellipsoid, 22 random points, and 8 contour
# rays from each of 6 cameras on a ring 1 above its centre.
scene_contour() {
    local dir=$1; shift
    "$SCENE" --shape $OBJECT_SHAPE --points 22 --cameras ring:6:3.5:1 --contours 8 --seed 5 \
        -o "$dir/contour.txt" --truth "$dir/contour.truth" "$@"
}

# The points of a constraint file without its rays (domain kept).
points_only() { grep -v -E '^(specular|normal|contour)' "$1"; }

# ---- the study of issue 13 (docs/accuracy.md, "Smoothing models and the
# oracle RBF"): six scenes, each a function of its seed.

# 40 random points on the octant x, y, z > 0.03 of the unit sphere (the data
# of Fig. 3, denser), points only; the domain holds the whole sphere.
scene_octant40() {
    local dir=$1; shift
    "$SCENE" --shape $OCTANT_SHAPE --points 40 --point-box 0.03,0.03,0.03,1,1,1 --seed 11 \
        --domain -1.25,-1.25,-1.25,1.25,1.25,1.25 \
        -o "$dir/octant40.txt" --truth "$dir/octant40.truth" "$@"
}

# The unit sphere from 12 random points and the sun's highlights seen by 28
# cameras on a sphere of radius 3.5 around it: 24 of them see one.
scene_sunsphere() {
    local dir=$1; shift
    "$SCENE" --shape sphere:0,0,0,1 --points 12 --cameras sphere:28:3.5 --sun 0.2,0.3,1 --seed 4 \
        -o "$dir/sunsphere.txt" --truth "$dir/sunsphere.truth" "$@"
}

# A closed surface of genus one: the torus of radii 1 and 0.4 about z from 30
# random points and the sun's highlights seen by 30 cameras on a sphere of
# radius 3.5 (48 of them: a camera sees the highlights of both of the
# torus's sides, some of them at grazing incidence).
scene_torus() {
    local dir=$1; shift
    "$SCENE" --shape torus:0,0,0,1,0.4 --points 30 --cameras sphere:30:3.5 --sun 0.3,0.2,1 --seed 1 \
        -o "$dir/torus.txt" --truth "$dir/torus.truth" "$@"
}

# A closed surface from points only: 30 random points on the object's ellipsoid.
scene_closedpoints() {
    local dir=$1; shift
    "$SCENE" --shape $OBJECT_SHAPE --points 30 --seed 7 \
        -o "$dir/closedpoints.txt" --truth "$dir/closedpoints.truth" "$@"
}
