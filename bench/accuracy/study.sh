#!/usr/bin/env bash
# study.sh — the smoothing models side by side with the oracle's Hermite RBF
# (issue 13): six scenes at 96 across, and a resolution sweep. Writes the
# section "Smoothing models against the oracle RBF" of docs/accuracy.md.
#
#   bash study.sh BUILD_DIR OUT.md        (experiments.sh runs it; alone:
#                                          experiments.sh BUILD study)
#
# Every vsi row is `vsi reconstruct FILE --resolution N --smoothing M` with
# the engine's other defaults; the RBF row is vsi_rbf on the oracle's
# constraints (vsi_score --oracle) on the same grid. Everything is scored by
# vsi_score against the scene's truth. Work files: BUILD_DIR/accuracy/study/.
# STUDY_RES (96) and STUDY_SWEEP ("48 96 192") set the sizes; STUDY_PAGE_ONLY=1
# rewrites the section from the work files of the last run.
set -u
BUILD=$(cd "${1:?usage: study.sh BUILD_DIR OUT.md}" && pwd)
OUT=${2:?usage: study.sh BUILD_DIR OUT.md}
HERE=$(cd "$(dirname "$0")" && pwd)
SCENE=$BUILD/bench/accuracy/vsi_scene
SCORE=$BUILD/bench/accuracy/vsi_score
RBF=$BUILD/bench/accuracy/vsi_rbf
VSI=$BUILD/vsi
for p in "$SCENE" "$SCORE" "$RBF" "$VSI"; do [ -x "$p" ] || { echo "study: $p is missing; build first" >&2; exit 1; }; done
. "$HERE/scenes.sh"
W=$BUILD/accuracy/study
RES=${STUDY_RES:-96}
SWEEP=${STUDY_SWEEP:-48 96 192}
SCENES="octant40 sunsphere object window torus closedpoints"
SWEEP_SCENES="sunsphere object"
PAGE_ONLY=${STUDY_PAGE_ONLY:-0}
[ "$PAGE_ONLY" = 1 ] || rm -rf "$W"
mkdir -p "$W"
log() { printf 'study: %s\n' "$*" >&2; }
now() { date +%s.%N; }

T0=$(now)
MODELS="area volume"
BENDING_NOTE=""
if "$VSI" reconstruct --help 2>&1 | grep -q bending; then
    # The bending model's thin plate alone (no curvature variation) beside
    # its default, where the binary has the option.
    "$VSI" reconstruct --help 2>&1 | grep -q -- --curvature-variation && MODELS="$MODELS thinplate"
    # ... and its normals at full weight (the paper's quadratic), at the
    # study's size only.
    "$VSI" reconstruct --help 2>&1 | grep -q -- --normal-scale && MODELS="$MODELS quadratic"
    MODELS="$MODELS bending"
else
    BENDING_NOTE="This binary has no \`--smoothing bending\` (\`vsi reconstruct --help\` does not name it): its rows are left out."
fi

# The scenes, their oracles (every point at its true position with the true
# normal, every ray at its true hit with its N_i) and domains.
[ "$PAGE_ONLY" = 1 ] || for s in $SCENES; do
    mkdir -p "$W/$s"
    "scene_$s" "$W/$s" 2> /dev/null
    "$SCORE" --truth "$W/$s/$s.truth" --constraints "$W/$s/$s.txt" --oracle "$W/$s/$s.oracle" > /dev/null
done
domain() { awk '$1 == "domain" { print $2 "," $3 "," $4 "," $5 "," $6 "," $7 }' "$W/$1/$1.txt"; }

# score NAME SCENE: NAME.vdb against the truth, appended to NAME.score.
score() {
    "$SCORE" --truth "$W/$2/$2.truth" --constraints "$W/$2/$2.txt" "$W/$1.vdb" >> "$W/$1.score" 2> "$W/$1.score.err" ||
        log "$1: vsi_score failed: $(cat "$W/$1.score.err")"
}
# The options of a model (thinplate: bending with --curvature-variation 0;
# quadratic: bending with --normal-scale 0).
model_args() { case $1 in thinplate) echo "--smoothing bending --curvature-variation 0" ;;
    quadratic) echo "--smoothing bending --normal-scale 0" ;; *) echo "--smoothing $1" ;; esac; }
# The sweep's models: all but the quadratic normals'.
SWEEP_MODELS=$(echo "$MODELS" | sed 's/ quadratic//')
# vsi_run SCENE MODEL RES: one reconstruction, scored; a run that fails
# (an unstable step) is scored on the last good state it wrote.
vsi_run() {
    local s=$1 m=$2 r=$3 name=$1_$2_$3 t0 t1 rc
    log "$name: vsi reconstruct $s.txt --resolution $r $(model_args "$m")"
    t0=$(now)
    # shellcheck disable=SC2046
    nice "$VSI" reconstruct "$W/$s/$s.txt" -o "$W/$name.vdb" --resolution "$r" $(model_args "$m") -q 2> "$W/$name.err"
    rc=$?
    t1=$(now)
    awk -v a="$t0" -v b="$t1" 'BEGIN { printf "wall_seconds %.1f\n", b - a }' > "$W/$name.score"
    echo "exit_status $rc" >> "$W/$name.score"
    [ -f "$W/$name.vdb" ] || { log "$name: no output: $(cat "$W/$name.err")"; return; }
    "$VSI" info "$W/$name.vdb" | awk '
        $1 == "vsi_iterations" { print "iterations", $4 }
        $1 == "vsi_stop_reason" { print "stop_reason", $4 }' >> "$W/$name.score"
    score "$name" "$s"
}
# rbf_run SCENE RES: the oracle's RBF on the grid vsi makes at RES across
# (h = the domain's longest side / RES, index = world / h; --like on a vsi
# run's file would take a coarse level's grid from a run that failed there).
rbf_run() {
    local s=$1 r=$2 name=$1_rbf_$2 t0 t1 grid
    grid="--resolution $r"
    log "$name: vsi_rbf $grid"
    t0=$(now)
    # shellcheck disable=SC2086
    "$RBF" --oracle "$W/$s/$s.oracle" --domain "$(domain "$s")" $grid -o "$W/$name.vdb" 2> "$W/$name.err"
    local rc=$?
    t1=$(now)
    awk -v a="$t0" -v b="$t1" 'BEGIN { printf "wall_seconds %.1f\n", b - a }' > "$W/$name.score"
    echo "exit_status $rc" >> "$W/$name.score"
    [ $rc = 0 ] || { log "$name failed: $(cat "$W/$name.err")"; return; }
    score "$name" "$s"
}

[ "$PAGE_ONLY" = 1 ] || for s in $SCENES; do
    for m in $MODELS; do vsi_run "$s" "$m" "$RES"; done
    rbf_run "$s" "$RES"
done
[ "$PAGE_ONLY" = 1 ] || for r in $SWEEP; do
    [ "$r" = "$RES" ] && continue
    for s in $SWEEP_SCENES; do
        for m in $SWEEP_MODELS; do vsi_run "$s" "$m" "$r"; done
        rbf_run "$s" "$r"
    done
done

# Pictures of two scenes (docs/img/acc_study_*.png), as experiments.sh's.
IMG=${STUDY_IMG:-$HERE/../../docs/img}
mkdir -p "$IMG"
picture() { # NAME SCENE EYE TARGET
    [ -f "$W/$1.vdb" ] || return 0
    "$VSI" render "$W/$1.vdb" -o "$IMG/acc_study_$1.png" --constraints "$W/$2/$2.txt" --size 400x300 \
        --eye "$3" --target "$4" --up 0,0,1 -q 2> "$W/render_$1.err" || log "render $1 failed: $(cat "$W/render_$1.err")"
}
PICS="octant40 object torus"
for s in $PICS; do
    case $s in octant40) e=2.4,1.9,2.1 t=0.35,0.35,0.35 ;; torus) e=3.2,-4.0,3.0 t=0,0,-0.4 ;; *) e=2.3,-2.9,2.0 t=0,0,0 ;; esac
    for m in $MODELS rbf; do picture ${s}_${m}_$RES "$s" $e $t; done
done

# ---- the section ----------------------------------------------------------------
v() { # NAME KEY [FORMAT]
    [ -f "$W/$1.score" ] || { echo "–"; return; }
    awk -v k="$2" -v f="${3:-%.3g}" '$1 == k { found = 1
        if ($2 == "null" || $2 == "") print "–"; else if ($2 ~ /^[a-z_]+$/) print $2; else printf f "\n", $2 }
        END { if (!found) print "–" }' "$W/$1.score"
}
world() { # NAME: RMS in world units
    [ -f "$W/$1.score" ] || { echo "–"; return; }
    awk '$1 == "rms_voxels" { r = $2 } $1 == "voxel_size" { h = $2 }
         END { if (r == "" || r == "null") print "–"; else printf "%.3g\n", r * h }' "$W/$1.score"
}
stop() { # NAME: how the run ended; a failed run's last good state may be a coarse level's
    local st it h
    st=$(v "$1" exit_status %d) it=$(v "$1" iterations %d) h=$(raw "$1" voxel_size)
    case "$(v "$1" stop_reason)" in
    converged) echo "$it, converged" ;;
    settled) echo "$it, settled" ;;
    max_iterations) echo "$it, at the cap" ;;
    *) [ "$st" = 0 ] && echo "$it" && return
       echo "**failed** ($(grep -o 'unstable[^;(]*' "$W/$1.err" | head -1 | sed 's/the front //; s/ *$//')$(
           [ -n "$h" ] && [ "$(ratio "$h" "${2:-$h}")" != 1.00 ] && echo "; scored: the state at h = $(printf '%.3g' "$h")"))" ;;
    esac
}
vox() { # NAME H: RMS in voxels of h = H (the grid asked for, whatever level a failed run left)
    awk -v h="$2" '$1 == "rms_voxels" { r = $2 } $1 == "voxel_size" { g = $2 }
         END { if (r == "" || r == "null" || h == "") print "–"; else printf "%.3g\n", r * g / h }' "$W/$1.score" 2> /dev/null || echo "–"
}
rayscell() { # NAME: mean angle at the ray hits, and hits
    local n
    n=$(v "$1" rays %d)
    [ "$n" = 0 ] || [ "$n" = "–" ] && { echo "–"; return; }
    echo "$(v "$1" rays_angle_mean_deg %.2f) ($(v "$1" rays_hit %d)/$n hit)"
}
label() { case $1 in area) echo "vsi, area" ;; volume) echo "vsi, area at fixed volume" ;;
    thinplate) echo "vsi, bending, thin plate alone" ;; quadratic) echo "vsi, bending, normals at full weight" ;; bending) echo "vsi, bending" ;; rbf) echo "**oracle Hermite RBF**" ;; esac; }
title() { case $1 in
    octant40) echo "octant, 40 points" ;; sunsphere) echo "sphere, 12 points + 24 sun highlights" ;;
    object) echo "ellipsoid, 22 points + 25 flash highlights" ;; window) echo "window, 2 corners + 39 sun highlights" ;;
    torus) echo "torus, 30 points + 48 sun highlights" ;; closedpoints) echo "ellipsoid, 30 points only" ;; esac; }
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (a == "" || b == "" || a == "null" || b == "null" || b + 0 == 0) print "–";
    else printf "%.2f\n", a / b }'; }
raw() { [ -f "$W/$1.score" ] && awk -v k="$2" '$1 == k { print $2 }' "$W/$1.score"; }
ratio1() { ratio "$@" | sed 's/^\([0-9.]*\)$/\1×/'; }

REV=$(git -C "$HERE" rev-parse --short HEAD 2> /dev/null || echo unknown)
LOAD=$(cut -d' ' -f1-3 /proc/loadavg 2> /dev/null)
[ "$PAGE_ONLY" = 1 ] || awk -v a="$T0" -v b="$(now)" 'BEGIN { printf "%.0f\n", (b - a) / 60 }' > "$W/minutes"
MIN=$(cat "$W/minutes" 2> /dev/null || echo "?")
{
cat << EOF
## Smoothing models against the oracle RBF

The scenes of issue 13, each a function of its seed ([scenes.sh](../bench/accuracy/scenes.sh)):
40 random points on the octant x, y, z > 0.03 of the unit sphere, points
only, in the sphere's box grown by a quarter (Fig. 3's data, denser); the
unit sphere from 12 random points and the highlights of one sun seen by 24 of
28 cameras around it; the ellipsoid (1, 0.7, 0.5) with 22 points and 25
camera-flash highlights (Fig. 2's scene); the car window (the top of a
cylinder of radius 10/3, within 0.003 of z = −0.15 x² on the patch) with its
2 corners and 39 sun highlights (Fig. 1's scene); the torus of radii 1 and
0.4 (genus one) from 30 random points and 48 sun highlights seen by 30
cameras around it, some at grazing incidence; and a points-only closed
case, 30 random points on the same ellipsoid. $RES voxels across the domain.

Each scene is reconstructed by \`vsi reconstruct FILE --resolution $RES --smoothing M\`
with every other option at its default (the row "thin plate alone" is the
bending model with \`--curvature-variation 0\`, the default until
2026-12-18; "normals at full weight" is the bending model with
\`--normal-scale 0\`, the paper's quadratic normal term, the default until
2026-12-18, at $RES across only), and by the row a user would pick
instead, **given the oracle**: the Hermite RBF implicit (Macêdo, Gois &
Velho 2011) through the true position and the true normal of every
constraint (points at their closest true point with the truth's normal,
rays at their true hit with their N_i), kernel \|x\|³ with a linear
polynomial (the biharmonic \|x\| has no gradient at 0, so no Hermite
system), a dense LU solve of 4n + 4 unknowns
([rbf.cpp](../bench/accuracy/rbf.cpp)). It is sampled on the vsi run's
grid and redistanced to a level set (fast sweeping, sign and zero
crossings kept), and scored by the same \`vsi_score\`. Its residual error is
the sampling's and the interpolant's, not the data's: a lower bound a
smoothing model can approach, not beat by much. Its zero set goes on
beyond the data (on the octant, out to the domain's walls: see the
pictures); only the region of interest is scored.

Columns: RMS distance of the result's surface to the truth over the region
of interest (world units; voxels); *coverage*: the share of the region's
true surface within 1% of the object's size (0.02) of the result (a voxel
here is $(v octant40_rbf_$RES voxel_size %.3g)–$(v object_rbf_$RES voxel_size %.3g)); the largest \|φ\| at a point;
the mean angle between the result's normal and the true one at the
points, and at each ray's first crossing of the result against its N_i;
iterations and how the run ended (converged: the mean interface speed fell
below the tolerance; settled: it stopped falling; the cap; or a failure);
wall time of the command. "RMS /
oracle RMS" is issue 13's "within 2x of the oracle RBF". A run that
fails (an unstable step) is scored on the last good state it writes.
${BENDING_NOTE:+$BENDING_NOTE }Engine \`$REV\`; the section's runs took $MIN minutes on $(nproc) cores at
load average $LOAD (the machine shared with other work: the wall times are
indicative only).

EOF
for s in $SCENES; do
    printf '### %s\n\n' "$(title "$s")"
    printf '| model | RMS (world) | RMS (vox) | RMS / oracle RMS | coverage (1%% of size) | points max (vox) | normal at points (°) | normal at ray hits (°) | iterations | wall (s) |\n'
    printf '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n'
    for m in $MODELS rbf; do
        n=${s}_${m}_$RES H=$(raw ${s}_rbf_$RES voxel_size)
        printf '| %s | %s | %s | %s | %s | %s | %s | %s | %s | %s |\n' "$(label $m)" "$(world "$n")" "$(vox "$n" "$H")" \
            "$(ratio1 "$(raw "$n" rms_voxels)" "$(raw ${s}_rbf_$RES rms_voxels)")" \
            "$(v "$n" coverage_size %.3f)" "$(v "$n" points_max_voxels)" "$(v "$n" points_normal_mean_deg %.2f)" \
            "$(rayscell "$n")" "$([ $m = rbf ] && echo – || stop "$n" "$H")" "$(v "$n" wall_seconds %.1f)"
    done
    echo
done
cat << EOF
### Pictures at $RES across

EOF
hdr="| scene |" sep="| --- |"
for m in $MODELS rbf; do hdr="$hdr $(label $m | tr -d '*') |" sep="$sep --- |"; done
echo "$hdr"
echo "$sep"
for s in $PICS; do
    line="| $(title "$s") |"
    for m in $MODELS rbf; do line="$line ![](img/acc_study_${s}_${m}_$RES.png) |"; done
    echo "$line"
done
cat << EOF

### Resolution: does the error fall as voxels shrink?

RMS in units of the object's size (2), at $(echo $SWEEP | sed 's/ /, /g') voxels across, and its ratio per
doubling (coarse / fine: 2 for an error ∝ h, 4 for ∝ h²; 1 when it does not fall).

EOF
hdr="| scene | model |" sep="| --- | --- |"
for r in $SWEEP; do hdr="$hdr $r |" sep="$sep --- |"; done
prev=""
for r in $SWEEP; do [ -n "$prev" ] && hdr="$hdr $prev→$r |" sep="$sep --- |"; prev=$r; done
for r in $SWEEP; do hdr="$hdr coverage at $r |" sep="$sep --- |"; done
echo "$hdr"
echo "$sep"
for s in $SWEEP_SCENES; do
    for m in $SWEEP_MODELS rbf; do
        line="| $(title "$s") | $(label $m) |"
        for r in $SWEEP; do line="$line $(v ${s}_${m}_$r rms_size)$(st=$(v ${s}_${m}_$r exit_status %d); [ "$st" != 0 ] && [ "$st" != – ] && echo " (failed)") |"; done
        prev=""
        for r in $SWEEP; do
            if [ -n "$prev" ]; then
                if [ "$(v ${s}_${m}_$prev exit_status %d)" = 1 ] || [ "$(v ${s}_${m}_$r exit_status %d)" = 1 ]; then line="$line – |"
                else line="$line $(ratio "$(raw ${s}_${m}_$prev rms_size)" "$(raw ${s}_${m}_$r rms_size)") |"; fi
            fi
            prev=$r
        done
        for r in $SWEEP; do line="$line $(v ${s}_${m}_$r coverage_size %.2f) |"; done
        echo "$line"
    done
done
echo
# Reading: the oracle's worst RMS, and per scene the vsi model that covers
# most of the truth (a speck has a small RMS; at equal coverage the lower
# RMS) and its ratio to the oracle.
worst=0 cmin=1 pmax=0 best_lines=""
for s in $SCENES; do
    o=$(raw ${s}_rbf_$RES rms_voxels)
    worst=$(awk -v a="$worst" -v b="${o:-0}" 'BEGIN { print (b + 0 > a + 0) ? b : a }')
    c=$(raw ${s}_rbf_$RES coverage_size) p=$(raw ${s}_rbf_$RES points_max_voxels)
    cmin=$(awk -v a="$cmin" -v b="${c:-0}" 'BEGIN { print (b + 0 < a + 0) ? b : a }')
    pmax=$(awk -v a="$pmax" -v b="${p:-0}" 'BEGIN { print (b + 0 > a + 0) ? b : a }')
    bm="" bv="" br=""
    for m in $MODELS; do
        [ "$(v ${s}_${m}_$RES exit_status %d)" = 0 ] || continue
        x=$(raw ${s}_${m}_$RES coverage_size) r=$(raw ${s}_${m}_$RES rms_size)
        [ -n "$x" ] && [ "$x" != null ] || continue
        if [ -z "$bv" ] || [ "$(awk -v a="$x" -v b="$bv" -v r="$r" -v q="$br" \
            'BEGIN { print (a + 0 > b + 0 || (a + 0 == b + 0 && r + 0 < q + 0)) }')" = 1 ]; then
            bm=$m bv=$x br=$r
        fi
    done
    [ -n "$bm" ] && best_lines="$best_lines $(title "$s"): $(label "$bm" | sed 's/^vsi, //') at $(ratio1 "$(raw ${s}_${bm}_$RES rms_size)" "$(raw ${s}_rbf_$RES rms_size)")
the oracle's RMS, coverage $(v ${s}_${bm}_$RES coverage_size %.2f);"
done
cat << EOF
Reading: the oracle RBF is within $(printf '%.2g' "$worst") voxel RMS of the truth on every scene at
$RES across, every point within $(printf '%.2g' "$pmax") voxel, coverage ≥ $(printf '%.2f' "$cmin"). Its error is
the interpolant's own, from this many constraints, not the grid's: in the
sweep its RMS in units of size is $(for r in $SWEEP; do v ${SWEEP_SCENES%% *}_rbf_$r rms_size; done | paste -sd' ' | sed 's/ /, /g') on the
sphere and $(for r in $SWEEP; do v ${SWEEP_SCENES##* }_rbf_$r rms_size; done | paste -sd' ' | sed 's/ /, /g') on the ellipsoid, at $(echo $SWEEP | sed 's/ /, /g') across (the
truth itself scores 0.02–0.04 voxel, the meshing). RMS is taken over the
result's own surface, so a result that shrank to a speck can show a small
one: read it with the coverage. The vsi model that ends without a failure
and covers most, per scene:${best_lines%;}. Issue 13 asks
a new model to come within 2× of the oracle on every scene.

EOF
} > "$OUT"
log "wrote $OUT"
