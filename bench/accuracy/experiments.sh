#!/usr/bin/env bash
# experiments.sh — regenerates docs/accuracy.md and its pictures (docs/img/acc_*.png).
#
#   bash bench/accuracy/experiments.sh BUILD_DIR [SOURCE_DIR]      (`make accuracy`)
#
# Every number in docs/accuracy.md comes from this script: it writes the
# scenes with vsi_scene, reconstructs them with the `vsi` program as a user
# would, scores them with vsi_score, renders them with `vsi render`, and
# writes the page. Work files stay in BUILD_DIR/accuracy/ for inspection.
# ACC_RES (default 64) sets the resolution of the main experiments;
# ACC_QUICK=1 is a fast smoke run of the script at small sizes.
# ACC_ONLY=study runs only study.sh (the smoothing models against the oracle
# RBF) and replaces its section in the existing page (ACC_ONLY=study-page:
# rewrites the section from the last run's work files, no runs);
# ACC_ONLY=page rewrites the whole page from the last run's work files (the
# claims at reduced sizes are run again).
set -u
BUILD=$(cd "${1:?usage: experiments.sh BUILD_DIR [SOURCE_DIR]}" && pwd)
HERE=$(cd "$(dirname "$0")" && pwd)
SRC=$(cd "${2:-$HERE/../..}" && pwd)
SCENE=$BUILD/bench/accuracy/vsi_scene
SCORE=$BUILD/bench/accuracy/vsi_score
RBF=$BUILD/bench/accuracy/vsi_rbf
VSI=$BUILD/vsi
for p in "$SCENE" "$SCORE" "$RBF" "$VSI"; do [ -x "$p" ] || { echo "experiments: $p is missing; build first" >&2; exit 1; }; done
. "$HERE/scenes.sh"
WORK=$BUILD/accuracy
IMG=$SRC/docs/img
DOC=$SRC/docs/accuracy.md
RES=${ACC_RES:-64}
OCT_RES=100 # the octant's domain [-1.25, 1.25]^3: h = 0.025, the sphere 40 voxels in radius
PIC=480x360
RESS="32 48 64 96 128"
PNOISE="0.005 0.01 0.02 0.04"
DNOISE="0.5 1 2 4"
if [ "${ACC_QUICK:-0}" = 1 ]; then # a smoke run of this script, not for the page
    RES=32 OCT_RES=40 RESS="24 32" PNOISE=0.02 DNOISE=2
fi
log() { printf 'experiments: %s\n' "$*" >&2; }
STUDY_HEAD='## Smoothing models against the oracle RBF'
# splice SECTION.md: the page's study section (from its heading to the next
# "## " heading) replaced by SECTION.md, or inserted before the claims.
splice() {
    awk -v head="$STUDY_HEAD" -v file="$1" '
        function put() { while ((getline l < file) > 0) print l; done = 1 }
        $0 == head { put(); skip = 1; next }
        skip && /^## / { skip = 0 }
        !done && /^## The claims as tests/ { put() }
        !skip { print }
        END { if (!done) put() }' "$DOC" > "$DOC.tmp" && mv "$DOC.tmp" "$DOC"
}
PAGE_ONLY=0
case "${ACC_ONLY:-}" in
"") ;;
page) PAGE_ONLY=1 ;;
study | study-page)
    mkdir -p "$WORK"
    [ "$ACC_ONLY" = study-page ] && export STUDY_PAGE_ONLY=1
    STUDY_IMG=$IMG bash "$HERE/study.sh" "$BUILD" "$WORK/study.md" && splice "$WORK/study.md" && log "done: $DOC (study section)"
    exit ;;
*) echo "experiments: ACC_ONLY='$ACC_ONLY': expected study, study-page or page" >&2; exit 2 ;;
esac
if [ $PAGE_ONLY = 1 ]; then
    [ -d "$WORK" ] || { echo "experiments: ACC_ONLY=page: no work files in $WORK; run make accuracy first" >&2; exit 1; }
else
    rm -rf "$WORK"
fi
mkdir -p "$WORK" "$IMG"

now() { date +%s.%N; }
# The paper's claims are tested on the paper's model: area smoothing, at
# fixed volume for a closed start (the engine's default until 2026-12-18;
# the default is now bending, the study's pick: study.sh). MODEL is set per
# scene below.
MODEL=volume
# run NAME FILE FULL TRUTH ROI [vsi reconstruct options]: reconstruct FILE
# with --smoothing $MODEL, score it against TRUTH with every constraint of
# FULL, in the region of ROI; the wall time, iterations and stop reason are
# added to NAME.score.
run() {
    [ $PAGE_ONLY = 1 ] && return
    local name=$1 file=$2 full=$3 truth=$4 roi=$5; shift 5
    set -- --smoothing "$MODEL" "$@"
    log "$name: vsi reconstruct $(basename "$file") $*"
    local t0 t1
    t0=$(now)
    if ! "$VSI" reconstruct "$file" -o "$WORK/$name.vdb" --report "$WORK/$name.json" -q "$@" \
        2> "$WORK/$name.err"; then
        log "$name failed: $(cat "$WORK/$name.err")"
        echo "failed 1" > "$WORK/$name.score"
        return
    fi
    t1=$(now)
    "$SCORE" --truth "$truth" --constraints "$full" --roi "$roi" "$WORK/$name.vdb" \
        --json "$WORK/$name.score.json" > "$WORK/$name.score"
    awk -v a="$t0" -v b="$t1" 'BEGIN { printf "wall_seconds %.1f\n", b - a }' >> "$WORK/$name.score"
    "$VSI" info "$WORK/$name.vdb" | awk '
        $1 == "vsi_iterations" { print "iterations", $4 }
        $1 == "vsi_init_iterations" { print "init_iterations", $4 }
        $1 == "vsi_stop_reason" { print "stop_reason", $4 }
        $1 == "vsi_init_used" { print "init_used", $4 }' >> "$WORK/$name.score"
}
# v NAME KEY [FORMAT]: a value of NAME.score, formatted (default %.3g).
v() {
    awk -v k="$2" -v f="${3:-%.3g}" '$1 == k {
        if ($2 == "null" || $2 == "") print "–"; else if ($2 ~ /^[a-z_]+$/) print $2; else printf f "\n", $2 }' \
        "$WORK/$1.score"
}
raw() { awk -v k="$2" '$1 == k { print $2 }' "$WORK/$1.score"; }
# failed NAME: the run failed (its score file says so); why NAME: how, briefly.
failed() { grep -q '^failed 1' "$WORK/$1.score"; }
why() { grep -o 'the surface vanished\|unstable[^;(]*' "$WORK/$1.err" | head -1 | sed 's/ *$//'; }
# lt A B: "yes" if A < B (numbers)
lt() { awk -v a="$1" -v b="$2" 'BEGIN { print (a + 0 < b + 0) ? "yes" : "no" }'; }
pct() { awk -v a="$1" -v b="$2" 'BEGIN { printf "%.0f%%", 100 * (1 - a / b) }'; }
# picture NAME VDB CONSTRAINTS EYE TARGET: docs/img/acc_NAME.png
picture() {
    [ $PAGE_ONLY = 1 ] && return
    "$VSI" render "$2" -o "$IMG/acc_$1.png" --constraints "$3" --size $PIC --eye "$4" --target "$5" --up 0,0,1 \
        -q 2> "$WORK/render_$1.err" || log "render $1 failed: $(cat "$WORK/render_$1.err")"
}
row() { # NAME LABEL: the common columns
    if failed $1; then
        printf '| %s | **failed** (%s) | – | – | – | – | – | – | – | – | – | – |\n' "$2" "$(why $1)"
        return
    fi
    printf '| %s | %s | %s | %s | %s | %s | %s | %s | %s/%s | %s / %s | %s | %s |\n' "$2" \
        "$(v $1 rms_voxels)" "$(v $1 p95_voxels)" "$(v $1 max_voxels)" "$(v $1 rms_size)" \
        "$(v $1 mean_signed_voxels)" "$(v $1 completeness %.2f)" "$(v $1 points_max_voxels)" \
        "$(v $1 rays_hit %d)" "$(v $1 rays %d)" "$(v $1 rays_angle_mean_deg %.1f)" "$(v $1 rays_angle_max_deg %.1f)" \
        "$(v $1 iterations %d) $(v $1 stop_reason | sed 's/max_iterations/(cap)/; s/converged/(conv.)/')" \
        "$(v $1 wall_seconds %.1f)"
}
HEAD_ROW='| run | RMS (vox) | p95 (vox) | max (vox) | RMS (size) | mean signed (vox) | complete | points max (vox) | rays hit | angle to N_i mean / max (°) | iterations | wall (s) |
| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |'

# ---- the engine's defaults, as a user gets them ---------------------------------
D=$WORK/defaults; mkdir -p "$D"
scene_object "$D" 2> /dev/null
"$VSI" reconstruct "$D/object.txt" -o "$D/zero.vdb" --iterations 0 -q
"$VSI" info "$D/zero.vdb" | awk '$1 ~ /^vsi_param_/ { sub(/^vsi_param_/, "", $1); print $1, $4 }' > "$WORK/defaults.txt"
def() { awk -v k="$1" '$1 == k { print $2 }' "$WORK/defaults.txt"; }
ALPHA=$(def alpha) BALL=$(def ball_radius) PWIDTH=$(def point_width)
TOL=$(def tolerance) COARSE=$(def coarse_resolution)
# (the probe ran 0 iterations: the cap's default is read from --help)
CAP=$("$VSI" reconstruct --help | awk '/--iterations N/ { f = 1 } f && /default/ {
    sub(/.*default /, ""); sub(/[^0-9].*/, ""); print; exit }')
ALPHA5=$(awk -v a="$ALPHA" 'BEGIN { printf "%g", a / 5 }')
BALL2=$(awk -v b="$BALL" 'BEGIN { printf "%g", b + 2 }')

# ---- Fig. 3: the octant ---------------------------------------------------------
D=$WORK/octant; mkdir -p "$D"
scene_octant "$D" --truth-vdb "$D/truth.vdb" --resolution $OCT_RES
OCT=$D/octant.txt
for pt in zhao paper kernel sample; do
    run oct_true_$pt "$OCT" "$OCT" "$D/octant.truth" "$OCT" --resolution $OCT_RES --iterations 300 \
        --point-term $pt --init "$D/truth.vdb"
done
for pt in zhao paper sample; do
    run oct_auto_$pt "$OCT" "$OCT" "$D/octant.truth" "$OCT" --resolution $OCT_RES --iterations 300 --point-term $pt
done
run oct_true_zhao3000 "$OCT" "$OCT" "$D/octant.truth" "$OCT" --resolution $OCT_RES --iterations 3000 \
    --point-term zhao --init "$D/truth.vdb"
OE=2.4,1.9,2.1 OT=0.35,0.35,0.35
picture octant_truth "$D/truth.vdb" "$OCT" $OE $OT
picture octant_auto_zhao "$WORK/oct_auto_zhao.vdb" "$OCT" $OE $OT
picture octant_auto_sample "$WORK/oct_auto_sample.vdb" "$OCT" $OE $OT
picture octant_true_paper "$WORK/oct_true_paper.vdb" "$OCT" $OE $OT

# ---- Fig. 1: the car window -----------------------------------------------------
D=$WORK/window; mkdir -p "$D"
MODEL=area # the plane start reaches the domain's faces: an open surface
scene_window "$D" --truth-vdb "$D/truth.vdb" --resolution $RES
WIN=$D/window.txt
points_only "$WIN" > "$D/points.txt"
run win_normals "$WIN" "$WIN" "$D/window.truth" "$WIN" --resolution $RES
run win_points "$D/points.txt" "$WIN" "$D/window.truth" "$WIN" --resolution $RES
"$VSI" reconstruct "$WIN" -o "$D/start.vdb" --resolution $RES --iterations 0 -q
run win_points_start "$D/points.txt" "$WIN" "$D/window.truth" "$WIN" --resolution $RES --init "$D/start.vdb"
run win_start "$WIN" "$WIN" "$D/window.truth" "$WIN" --resolution $RES --iterations 0
run win_normals_8000 "$WIN" "$WIN" "$D/window.truth" "$WIN" --resolution $RES --iterations 8000
run win_normals_alpha "$WIN" "$WIN" "$D/window.truth" "$WIN" --resolution $RES --alpha $ALPHA5
run win_normals_ball "$WIN" "$WIN" "$D/window.truth" "$WIN" --resolution $RES --ball-radius $BALL2
WE=0.9,-3.4,2.2 WT=0,0,-0.1
picture window_truth "$D/truth.vdb" "$WIN" $WE $WT
picture window_normals "$WORK/win_normals.vdb" "$WIN" $WE $WT
picture window_points "$WORK/win_points.vdb" "$WIN" $WE $WT
picture window_points_start "$WORK/win_points_start.vdb" "$WIN" $WE $WT

# ---- Fig. 2: the object ---------------------------------------------------------
D=$WORK/object; mkdir -p "$D"
MODEL=volume
scene_object "$D" --truth-vdb "$D/truth.vdb" --resolution $RES
OBJ=$D/object.txt
points_only "$OBJ" > "$D/points.txt"
run obj_normals "$OBJ" "$OBJ" "$D/object.truth" "$OBJ" --resolution $RES
run obj_points "$D/points.txt" "$OBJ" "$D/object.truth" "$OBJ" --resolution $RES
EE=2.3,-2.9,2.0 ET=0,0,0
picture object_truth "$D/truth.vdb" "$OBJ" $EE $ET
picture object_normals "$WORK/obj_normals.vdb" "$OBJ" $EE $ET
picture object_points "$WORK/obj_points.vdb" "$OBJ" $EE $ET

# ---- Noise on the object --------------------------------------------------------
for s in $PNOISE; do
    D=$WORK/pnoise_$s; mkdir -p "$D"
    scene_object "$D" --point-noise $s
    run pn_$s "$D/object.txt" "$D/object.txt" "$D/object.truth" "$OBJ" --resolution $RES
done
for s in $DNOISE; do
    D=$WORK/dnoise_$s; mkdir -p "$D"
    scene_object "$D" --ray-noise $s
    run dn_$s "$D/object.txt" "$D/object.txt" "$D/object.truth" "$OBJ" --resolution $RES
done
PMAX=${PNOISE##* } DMAX=${DNOISE##* }
picture object_pnoise "$WORK/pn_$PMAX.vdb" "$WORK/pnoise_$PMAX/object.txt" $EE $ET
picture object_dnoise "$WORK/dn_$DMAX.vdb" "$WORK/dnoise_$DMAX/object.txt" $EE $ET

# ---- Resolution -----------------------------------------------------------------
for r in $RESS; do
    if [ "$r" = "$RES" ]; then cp "$WORK/obj_normals.score" "$WORK/res_$r.score"; continue; fi
    run res_$r "$OBJ" "$OBJ" "$WORK/object/object.truth" "$OBJ" --resolution $r
done
for r in $RESS; do
    if [ "$r" = "$RES" ]; then cp "$WORK/obj_points.score" "$WORK/resp_$r.score"; continue; fi
    run resp_$r "$WORK/object/points.txt" "$OBJ" "$WORK/object/object.truth" "$OBJ" --resolution $r
done
run res_long "$OBJ" "$OBJ" "$WORK/object/object.truth" "$OBJ" --resolution ${RESS##* } --tolerance 0 \
    --iterations $((2 * CAP))

# ---- Apparent contours ----------------------------------------------------------
D=$WORK/contour; mkdir -p "$D"
scene_contour "$D" --truth-vdb "$D/truth.vdb" --resolution $RES
CON=$D/contour.txt
points_only "$CON" > "$D/points.txt"
run con_contours "$CON" "$CON" "$D/contour.truth" "$CON" --resolution $RES
run con_points "$D/points.txt" "$CON" "$D/contour.truth" "$CON" --resolution $RES
picture contour_truth "$D/truth.vdb" "$CON" $EE $ET
picture contour_contours "$WORK/con_contours.vdb" "$CON" $EE $ET
picture contour_points "$WORK/con_points.vdb" "$CON" $EE $ET

# ---- the smoothing models against the oracle RBF (issue 13) -----------------------
log "study.sh"
[ $PAGE_ONLY = 1 ] && export STUDY_PAGE_ONLY=1
if [ "${ACC_QUICK:-0}" = 1 ]; then STUDY_IMG=$IMG STUDY_RES=32 STUDY_SWEEP="24 32" bash "$HERE/study.sh" "$BUILD" "$WORK/study.md"
else STUDY_IMG=$IMG bash "$HERE/study.sh" "$BUILD" "$WORK/study.md"; fi

# ---- the claims at reduced sizes (the ctest accuracy_claims) ---------------------
log "claims.sh report"
CLAIMS=$(bash "$HERE/claims.sh" report "$SCENE" "$SCORE" "$VSI")

# ---- the page -------------------------------------------------------------------
log "writing $DOC"
REV=$(git -C "$SRC" rev-parse --short HEAD 2> /dev/null || echo unknown)
DIRTY=$(git -C "$SRC" status --porcelain -- core narrowband io 2> /dev/null | head -1)
[ -n "$DIRTY" ] && REV="$REV with uncommitted engine changes"
CPU=$(awk -F: '/model name/ { sub(/^ /, "", $2); print $2; exit }' /proc/cpuinfo 2> /dev/null)
NCPU=$(nproc 2> /dev/null || echo "?")
LOAD=$(cut -d' ' -f1-3 /proc/loadavg 2> /dev/null)

g() { printf '%.3g' "${1:-0}"; }          # a number for the text
f2() { printf '%.2f' "${1:-0}"; }
gt() { lt "$2" "$1"; }
# max / min of the numbers given, empty ones (failed runs) left out
max() { printf '%s\n' "$@" | awk 'NF { if (!n++ || $1 + 0 > m) m = $1 + 0 } END { print m }'; }
min() { printf '%s\n' "$@" | awk 'NF { if (!n++ || $1 + 0 < m) m = $1 + 0 } END { print m }'; }
holds() { [ "$1" = yes ] && echo "holds" || echo "**does not hold**"; }

wn=$(raw win_normals rms_voxels) wp=$(raw win_points rms_voxels) wps=$(raw win_points_start rms_voxels)
ws=$(raw win_start rms_voxels) w8=$(raw win_normals_8000 rms_voxels)
wa=$(raw win_normals_alpha rms_voxels) wb=$(raw win_normals_ball rms_voxels)
wmsn=$(raw win_normals mean_signed_voxels) wmss=$(raw win_start mean_signed_voxels)
wrec=$(awk -v a="$wmsn" -v b="$wmss" 'BEGIN { printf "%.0f", 100 * (1 - a / b) }')
on=$(raw obj_normals rms_voxels) op=$(raw obj_points rms_voxels)
cn=$(raw con_contours rms_voxels) cp=$(raw con_points rms_voxels)
ozn=$(raw oct_true_zhao points_normal_mean_deg) opn=$(raw oct_true_paper points_normal_mean_deg)
osn=$(raw oct_true_sample points_normal_mean_deg)
ozr=$(raw oct_true_zhao rms_voxels) opr=$(raw oct_true_paper rms_voxels) osr=$(raw oct_true_sample rms_voxels)
oz3=$(raw oct_true_zhao3000 rms_voxels) oz3n=$(raw oct_true_zhao3000 points_normal_mean_deg)
oauto=$(min "$(raw oct_auto_zhao rms_voxels)" "$(raw oct_auto_paper rms_voxels)" "$(raw oct_auto_sample rms_voxels)")
ptmax=$(max "$(raw win_normals points_max_voxels)" "$(raw obj_normals points_max_voxels)" "$(raw con_contours points_max_voxels)")
# noise: the worst RMS and completeness over the noisy runs
pn_list="" dn_list="" pc_list="" dc_list=""
for s in $PNOISE; do pn_list="$pn_list $(raw pn_$s rms_voxels)"; pc_list="$pc_list $(raw pn_$s completeness)"; done
for s in $DNOISE; do dn_list="$dn_list $(raw dn_$s rms_voxels)"; dc_list="$dc_list $(raw dn_$s completeness)"; done
pnw=$(max $pn_list) dnw=$(max $dn_list) ncw=$(min $pc_list $dc_list)
graceful=$(awk -v a="$pnw" -v b="$dnw" -v c="$ncw" -v z="$on" 'BEGIN { print (a < 3 * z && b < 3 * z && c >= 0.5) ? "yes" : "no" }')
# resolution: does the error in units of size fall?
res_sizes="" prev="" falls=yes
for r in $RESS; do
    x=$(raw res_$r rms_size)
    res_sizes="$res_sizes $r: $(g "$x"),"
    [ -n "$prev" ] && [ "$(lt "$x" "$prev")" = no ] && falls=no
    prev=$x
done
r0=${RESS%% *} r1=${RESS##* }
rfirst=$(raw res_$r0 rms_size) rlast=$(raw res_$r1 rms_size)
conhit=$(raw con_contours rays_hit) contot=$(raw con_contours rays)

{
cat << EOF
# Accuracy against analytic ground truth

The paper validates on photographs we do not have (a car window, a vacuum
cleaner) and on synthetic data. This page measures, on synthetic scenes of
the same kind, what vsi reconstructs and where it fails. Every number and
picture here is regenerated by one command:

\`\`\`sh
make accuracy        # builds, then runs bench/accuracy/experiments.sh (about 20 minutes on 2 cores, the smoothing-model study below 11 of them, 2026-12-18; ACC_ONLY=study make accuracy runs the study alone, ACC_ONLY=page rewrites the page from the last run's files)
\`\`\`

Last run: engine \`$REV\`, $NCPU cores ($CPU), load average $LOAD at the end.
Wall times are of the whole \`vsi reconstruct\` command on that machine,
shared with other work, so they are indicative only (the paper: 1 s and 18 s
for its two real examples on a 2.8 GHz Pentium).

## Summary: what the paper claims, what we measure

The sentences below are written by the script from this run's numbers.

- **Fig. 1, the normals carry the shape of a car window**: that they lower
  the error $(holds "$(lt "$wn" "$wps")") — RMS $(g "$wn") voxels with the $(v win_normals rays %d) sun normals and the
  2 corners, $(g "$wps") with the corners only from the same start plane ($(pct "$wn" "$wps")
  lower; $(g "$wp") from the engine's own start for two points). That they carry
  the shape $( [ "$wrec" -ge 80 ] && echo "holds" || echo "holds only in part"): the normals close $wrec% of the offset between
  the start plane and the true window (mean signed distance $(g "$wmss") → $(g "$wmsn") voxels).
- **Fig. 2, the normals improve an object over points only**: $(holds "$(lt "$on" "$op")") —
  RMS $(g "$on") voxels with the 25 flash normals, $(g "$op") without ($(pct "$on" "$op") lower).
- **The constraints are satisfied**: for the points this $(holds "$(lt "$ptmax" 0.5)") (worst $(g "$ptmax") voxel
  over the window, object and contour runs; the engine's tests ask 0.5).
  Normals are met to $(f2 "$(raw obj_normals rays_angle_mean_deg)")° on average, $(f2 "$(raw obj_normals rays_angle_max_deg)")° at worst on
  the object, and $(f2 "$(raw win_normals rays_angle_mean_deg)")° / $(f2 "$(raw win_normals rays_angle_max_deg)")° on the window: close, not exact.
- **Fig. 3, (8) tilts the normals at the points, (10) does not**: from the
  true sphere after 300 iterations this $(holds "$(lt "$osn" "$ozn")") for the engine's default point
  term ($(f2 "$osn")° against $(f2 "$ozn")° for (8)); for (10)/(11) as written it
  $(holds "$(lt "$opn" "$ozn")" | sed 's/holds/holds too/') ($(f2 "$opn")°). From the engine's automatic start no
  variant comes near the sphere (best RMS $(g "$oauto") voxels$(failed oct_auto_zhao && echo "; with (8) the surface is lost: $(why oct_auto_zhao)")): Zhao's closed start loses
  the patch's rim points.
- **Noise degrades the result gracefully**: this $(holds "$graceful") — the worst RMS is
  $(g "$pnw") voxels under point noise up to ${PNOISE##* } (the object is 2 across) and $(g "$dnw")
  under direction noise up to ${DNOISE##* }° (noiseless: $(g "$on")); no run loses the
  region (completeness ≥ $(f2 "$ncw")).
- **The error falls as voxels shrink**: this $(holds "$falls") — RMS in units of
  the object's size, by voxels across:$res_sizes with the engine's stop; $(g "$(raw res_long rms_size)")
  at $r1 across without it.
- **Apparent contours**: the 48 contour rays $( [ "$(lt "$cn" "$cp")" = yes ] && echo "lower the RMS from $(g "$cp") to $(g "$cn") voxels ($(pct "$cn" "$cp"))" || echo "do **not** lower the RMS ($(g "$cn") against $(g "$cp") voxels)"); only
  $conhit of $contot meet the result, and a ray that misses does nothing.
- **Time**: the object at $RES across takes $(v obj_normals wall_seconds %.1f) s, the window $(v win_normals wall_seconds %.1f) s
  (the paper: 18 s and 1 s).

## How the numbers are made

- **Scenes** (\`vsi_scene\`, [bench/accuracy/scene.cpp](../bench/accuracy/scene.cpp)):
  an analytic shape (sphere, axis-aligned ellipsoid, the top of a cylinder
  cut to a car-window patch, a torus), points drawn uniformly by area,
  virtual cameras and a light. A **specular** record is emitted for every
  surface point a camera sees where the normal bisects the directions to the
  camera and to the light (eq. 1): for the sun, the stationary points of
  \|x − C\| − l·x on the surface; for a flash at the camera (N = −r), those
  of \|x − C\|. They are found by Newton's method in tangent charts from a
  parameter-grid search, kept if they face camera and light, are not hidden
  (the ray's first crossing is the point), are not in the sun's shadow and
  lie on the patch. A **contour** record is the outermost ray that still
  meets the surface in a half-plane through the camera (bisection to 1e-15
  rad), with the image tangent t = r × n so that eq. 2 gives the outward
  normal. Noise: Gaussian on the points (world units, per coordinate); a
  direction is turned by a Gaussian of σ degrees along each of two
  perpendicular axes (mean turn 1.25σ). The ground truth is the shape's
  one-line record. The scenes: [bench/accuracy/scenes.sh](../bench/accuracy/scenes.sh).
- **Scores** (\`vsi_score\`, [bench/accuracy/score.cpp](../bench/accuracy/score.cpp)).
  *Region of interest*: the part of the true surface inside the convex hull
  of the constraint positions (the points and the rays' true hits), as in
  the paper's figures. A convex surface bulges out of the hull of points on
  it, so "inside" is taken along the inward direction: a true point belongs
  to the region when the segment from it to the shape's core (centre, axis,
  tube circle) meets the hull. *Accuracy*: the distance to the true surface
  of the result's zero set (the .vdb meshed at φ = 0, triangles weighted by
  area) wherever its closest true point lies in the region: RMS, 95th
  percentile, max, and the mean signed distance (negative: inside the
  truth). *Completeness*: the fraction of the region's area within 1.5
  voxels of the result. Per constraint: φ at each point; the normal of the
  result at each point against the true normal; each ray's first crossing
  of the result and the angle of the result's normal there to the record's
  N_i (the engine's own residual, which this reproduces independently).
  Units: voxels of the result's grid, and "size", the largest extent of the
  true surface (2 for every shape here). Scenes with noise are scored in the
  region of their noiseless scene. Every run is scored against every
  constraint of its full scene: for a "points only" run the angle columns
  are the angles its surface happens to make with the normals it was not
  given.
- **Checks of the tools themselves** (ctest \`accuracy_generator\`,
  \`accuracy_scorer\`): on noiseless scenes every record's normal, recomputed
  by the library from the record (eq. 1, eq. 2), matches the true normal
  (the gradient of the exact distance) at the ray's true hit within 0.05°
  (measured: below 1e-5° for specular records, 0.01° for contours); the
  truth scored as itself gives 0.02 voxel RMS (the meshing), as a mesh
  0.001; a sphere shifted by 3 voxels gives max 3.0, RMS 1.73 = 3/√3 and
  completeness 0.50, as geometry says; flash rays turned by 1° give the
  4.4° mean normal error the geometry predicts.

Every run uses the paper's model, area smoothing (\`--smoothing area\` on the
window, whose plane start is open; \`--smoothing volume\`, at fixed volume, on
the closed starts: the engine's automatic choice until 2026-12-18, whose
default is now the bending model, the smoothing-model study's pick below),
and otherwise the engine's defaults as \`vsi reconstruct FILE --resolution N\`
gives them (this run: α = $ALPHA, balls of $BALL voxels, point width $PWIDTH voxel,
the \`sample\` point term, the automatic start, at most $CAP
iterations, stop below $TOL voxels per iteration$( [ -n "$COARSE" ] && echo ", coarse start at $COARSE across")) unless the
row says otherwise. Main experiments: $RES voxels across the domain (the
shape's box grown by a quarter of its size on each side).

## Fig. 3: Zhao's term (8) against the point term (10), on 1/8 of a sphere

15 random points on the octant x, y, z > 0.03 of the unit sphere, 300
iterations, domain [−1.25, 1.25]³ at $OCT_RES across (h = $(v oct_true_sample voxel_size %.4g)). Two starts:
the true sphere (then a point term that leaves a sphere through the points
alone does nothing, and every change is its own doing), and the engine's
automatic start (Zhao's flow (15) from the points' hull). \`paper\` is
(10)/(11) as written (φ ← φ·exp(−dt δ_ε)); \`sample\` (the default) and
\`kernel\` are the engine's two regularisations of (9), see
[method.md](method.md).

| start, point term | RMS (vox) | max (vox) | normal deviation at the points, mean / max (°) | points max \|φ\| (vox) | wall (s) |
| --- | --- | --- | --- | --- | --- |
EOF
for n in oct_true_zhao:"true sphere, (8) Zhao" oct_true_paper:"true sphere, (10)/(11) paper" \
         oct_true_kernel:"true sphere, kernel" oct_true_sample:"true sphere, sample (default)" \
         oct_true_zhao3000:"true sphere, (8) Zhao, 3000 iterations" \
         oct_auto_zhao:"automatic, (8) Zhao" oct_auto_paper:"automatic, (10)/(11) paper" \
         oct_auto_sample:"automatic, sample (default)"; do
    k=${n%%:*} l=${n#*:}
    if failed $k; then
        printf '| %s | **failed** (%s) | – | – / – | – | – |\n' "$l" "$(why $k)"
        continue
    fi
    printf '| %s | %s | %s | %s / %s | %s | %s |\n' "$l" "$(v $k rms_voxels)" "$(v $k max_voxels)" \
        "$(v $k points_normal_mean_deg %.2f)" "$(v $k points_normal_max_deg %.2f)" "$(v $k points_max_voxels)" \
        "$(v $k wall_seconds %.1f)"
done
cat << EOF

| truth | automatic start, (8) Zhao | automatic start, sample | true sphere, (10)/(11) paper |
| --- | --- | --- | --- |
| ![](img/acc_octant_truth.png) | ![](img/acc_octant_auto_zhao.png) | ![](img/acc_octant_auto_sample.png) | ![](img/acc_octant_true_paper.png) |

From the true sphere, (8) moves the surface $( [ "$(lt "$ozr" 0.5)" = yes ] && echo "little" || echo "visibly") in 300
iterations (RMS $(g "$ozr") voxels, normals at the points off by $(f2 "$ozn")°; after 3000
iterations $(g "$oz3") voxels and $(f2 "$oz3n")°): its pull towards the points
acts as the paper says, but at the engine's time step 300 iterations are a
short flow time. The default \`sample\` term leaves the sphere where it is
(RMS $(g "$osr") voxels). (10)/(11) as written $( [ "$(lt "$opr" "$ozr")" = yes ] && echo "also keeps it" || echo "does worse than (8)") (RMS
$(g "$opr"), normals $(f2 "$opn")°): multiplying φ by exp(−dt δ_ε) drives φ towards 0 on
the whole support of δ_ε, not only at the point, so the zero set there is
decided by tiny values and the surface creases around each point. From the
automatic start every variant ends far from the sphere (a point that
stays outside the band reads as the band width, 4 voxels, in the last
column).

## Fig. 1: a car window, 2 corners and specular normals of the sun

The top of a cylinder of radius 10/3, cut to 2 × 1.2 (it sags 0.15 at its
sides); the two sharp corners as points; the sun at (0.3, 0.2, 1); 42
cameras along a wavy path 3 above, of which $(v win_normals rays %d) see a highlight on the
glass. $RES voxels across (h = $(v win_normals voxel_size %.4g)).

$HEAD_ROW
EOF
row win_normals "points + normals"
row win_points "points only"
row win_points_start "points only, from the normals run's start plane"
row win_start "that start plane itself (0 iterations)"
row win_normals_8000 "points + normals, 8000 iterations"
row win_normals_alpha "points + normals, α = $ALPHA5"
row win_normals_ball "points + normals, balls of $BALL2 voxels"
cat << EOF

| truth | points + normals | points only | points only, same start |
| --- | --- | --- | --- |
| ![](img/acc_window_truth.png) | ![](img/acc_window_normals.png) | ![](img/acc_window_points.png) | ![](img/acc_window_points_start.png) |

Two points alone give the engine no orientation: its plane through them
stands on edge, hence the large error of "points only". The fair comparison
is the third row, the same start plane as the normals run without its
normals: there the normals gain $(pct "$wn" "$wps"). They are met at their hits to
a few degrees, but the sheet stays below the true window: the mean signed
distance goes from $(g "$wmss") (the start plane) to $(g "$wmsn") voxels, $wrec% of the way.
More iterations $( [ "$(lt "$w8" "$wn")" = yes ] && echo "help a little" || echo "do not help") ($(g "$w8") voxels after 8000); a smaller α
$( [ "$(lt "$wa" "$wn")" = yes ] && echo "helps" || echo "does not help") ($(g "$wa")), wider balls $( [ "$(lt "$wb" "$wn")" = yes ] && echo "help" || echo "do not help") ($(g "$wb")).

## Fig. 2: an object, 22 points and 25 flash normals

The ellipsoid (1, 0.7, 0.5), 22 random points, a camera flash at each of 25
cameras on a sphere of radius 3.5 (one highlight each). $RES across.

$HEAD_ROW
EOF
row obj_normals "points + normals"
row obj_points "points only"
cat << EOF

| truth | points + normals | points only |
| --- | --- | --- |
| ![](img/acc_object_truth.png) | ![](img/acc_object_normals.png) | ![](img/acc_object_points.png) |

## Noise

The object scene with noise on the points (σ in world units; the object is
2 across, a voxel $(v obj_normals voxel_size %.3g)) and, separately, on the ray directions
(σ in degrees per axis; with a flash N = −r turns with the ray, and its hit
moves: on this ellipsoid 1° of ray noise turns the target normals by
several degrees). Each noisy scene is scored against the truth in the
region of the noiseless scene. "points max" is the distance of the result
to the (noisy) points it was given.

| point noise σ | RMS (vox) | p95 (vox) | max (vox) | RMS (size) | complete | points max (vox) | angle to N_i mean (°) | wall (s) |
| --- | --- | --- | --- | --- | --- | --- | --- | --- |
EOF
nrow() { printf '| %s | %s | %s | %s | %s | %s | %s | %s | %s |\n' "$2" "$(v $1 rms_voxels)" "$(v $1 p95_voxels)" \
    "$(v $1 max_voxels)" "$(v $1 rms_size)" "$(v $1 completeness %.2f)" "$(v $1 points_max_voxels)" \
    "$(v $1 rays_angle_mean_deg %.1f)" "$(v $1 wall_seconds %.1f)"; }
nrow obj_normals 0
for s in $PNOISE; do nrow pn_$s "$s"; done
cat << EOF

| direction noise σ (°) | RMS (vox) | p95 (vox) | max (vox) | RMS (size) | complete | points max (vox) | angle to N_i mean (°) | wall (s) |
| --- | --- | --- | --- | --- | --- | --- | --- | --- |
EOF
nrow obj_normals 0
for s in $DNOISE; do nrow dn_$s "$s"; done
cat << EOF

| point noise $PMAX | direction noise $DMAX° |
| --- | --- |
| ![](img/acc_object_pnoise.png) | ![](img/acc_object_dnoise.png) |

## Resolution

The object scene at several resolutions (points + normals, and points only).
An error that is a fixed fraction of the object grows in voxels as they
shrink; what should fall is the error in units of size.

| across | h | with normals: RMS (vox) | RMS (size) | max (size) | complete | angle mean (°) | points max (vox) | iterations | wall (s) | points only: RMS (size) | wall (s) |
| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |
EOF
for r in $RESS; do
    printf '| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n' "$r" "$(v res_$r voxel_size %.4g)" \
        "$(v res_$r rms_voxels)" "$(v res_$r rms_size)" "$(v res_$r max_size)" "$(v res_$r completeness %.2f)" \
        "$(v res_$r rays_angle_mean_deg %.1f)" "$(v res_$r points_max_voxels)" \
        "$(v res_$r iterations %d) $(v res_$r stop_reason | sed 's/max_iterations/(cap)/; s/converged/(conv.)/')" \
        "$(v res_$r wall_seconds %.1f)" "$(v resp_$r rms_size)" "$(v resp_$r wall_seconds %.1f)"
done
cat << EOF

"(conv.)" is the engine's own stop: the largest interface speed fell below
$TOL voxels per iteration (with the time step ∝ h², a given speed in world
units is fewer voxels per iteration the finer the grid). The row below runs
the finest grid without that stop (\`--tolerance 0\`) for twice the default
iteration cap:

EOF
printf '| across | RMS (vox) | RMS (size) | complete | iterations | wall (s) |\n| --- | --- | --- | --- | --- | --- |\n'
printf '| %s, --tolerance 0 | %s | %s | %s | %s | %s |\n' "$r1" "$(v res_long rms_voxels)" "$(v res_long rms_size)" \
    "$(v res_long completeness %.2f)" "$(v res_long iterations %d)" "$(v res_long wall_seconds %.1f)"
cat << EOF

## Apparent contours

The same ellipsoid, 22 random points, and 8 contour rays from each of 6
cameras on a ring (48 rays grazing the true silhouette, eq. 2). $RES across.

$HEAD_ROW
EOF
row con_contours "points + contours"
row con_points "points only"
cat << EOF

| truth | points + contours | points only |
| --- | --- | --- |
| ![](img/acc_contour_truth.png) | ![](img/acc_contour_contours.png) | ![](img/acc_contour_points.png) |

A contour ray grazes the true surface, so on a result that lies slightly
inside the truth (mean signed distance $(g "$(raw con_contours mean_signed_voxels)") voxels) it misses, and a ray
that misses leaves its constraint inactive: $conhit of $contot meet this result.

$(cat "$WORK/study.md")
## The claims as tests

\`ctest -L accuracy\` runs [claims.sh](../bench/accuracy/claims.sh) on reduced
sizes; its bounds are measured values with the margin stated beside each in
the script, and where the paper's claim does not hold the test asserts what
was measured. The same checks, measured in this run:

$CLAIMS
EOF
} > "$DOC.tmp" && mv "$DOC.tmp" "$DOC"
log "done: $DOC"
