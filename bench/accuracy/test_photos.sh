#!/usr/bin/env bash
# test_photos.sh — the generator's cameras as a COLMAP model (ctest
# accuracy_photos):
#
#   bash test_photos.sh VSI_SCENE VSI_SCORE VSI
#
# An ellipsoid seen by 10 cameras under a flash and the sun; vsi_scene writes
# its constraint file and the cameras' COLMAP model with the highlight pixels;
# `vsi import colmap` turns the model back into constraints, which must be
# the generator's own: the same records in the same order, the points and
# the rays' origins, directions and lights within 1e-9 (PINHOLE, text), 1e-6
# (OPENCV distortion, binary; its undistortion is iterative). With --digits
# 17 the generator's numbers are exact and the differences are those of the
# round trip alone (quaternion, pixel, back-projection: ~1e-15); at the
# default 12 digits, its own rounding (~1e-12). Text and binary models import
# to the same records; the masks' silhouettes are where the generator's
# contour rays graze the shape. Then the reconstruction: from the imported file and
# from the generator's (both with the import's domain record, since the
# generator's domain is the shape's box and the import's the points' box),
# the level set is the same, byte for byte (the mesh), and the report's
# summary and energy records agree within 1e-12 relative: the imported
# values differ from the generator's in their last bits, which the float grid
# does not see but the double energies (N_i . grad phi) do.
set -u
SCENE=${1:?usage: test_photos.sh VSI_SCENE VSI_SCORE VSI}
VSI=${3:?usage: test_photos.sh VSI_SCENE VSI_SCORE VSI}
HERE=$(cd "$(dirname "$0")" && pwd)
abs() { case $1 in /*) echo "$1" ;; *) echo "$PWD/$1" ;; esac; }
SCENE=$(abs "$SCENE") VSI=$(abs "$VSI")
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
cd "$T"
fail=0
ok() { echo "ok   $*"; }
bad() { echo "FAIL $*"; fail=1; }
same() { # NAME TOL A.txt B.txt
    local m
    if m=$(awk -v tol="$2" -f "$HERE/compare_records.awk" "$3" "$4"); then ok "$1: $m"; else bad "$1: $m"; fi
}
scene="--shape ellipsoid:0.1,-0.05,0.2,1,0.7,0.5 --points 30 --cameras sphere:10:3.5 --flash --sun 0.3,0.2,1 --seed 4"

"$SCENE" $scene --digits 17 -o exact.txt --colmap text --highlights hl.txt 2> log || { cat log; exit 1; }
grep -q ' sun:' hl.txt && grep -q '^view_[0-9]*\.png [0-9.]* [0-9.]*$' hl.txt || bad "highlights: flash lines bare, sun lines with their light"
"$VSI" import colmap text --highlights hl.txt --light flash -o text.txt --quiet || bad "import (text)"
same "PINHOLE, text, exact numbers" 1e-9 exact.txt text.txt
"$SCENE" $scene -o rounded.txt --colmap text12 --highlights hl12.txt 2> log || { cat log; exit 1; }
"$VSI" import colmap text12 --highlights hl12.txt --light flash -o text12.txt --quiet || bad "import (text12)"
same "PINHOLE, text, 12 digits" 1e-9 rounded.txt text12.txt
cmp -s text/points3D.txt text12/points3D.txt && cmp -s text/images.txt text12/images.txt || bad "--digits changes the model"

"$SCENE" $scene --digits 17 -o exact.txt --colmap bin --colmap-binary --distortion opencv --highlights hlb.txt 2> log ||
    { cat log; exit 1; }
"$SCENE" $scene --digits 17 -o exact.txt --colmap dtext --distortion opencv --highlights hlb2.txt 2> log ||
    { cat log; exit 1; }
ls bin | tr '\n' ' ' | grep -qx 'cameras.bin images.bin points3D.bin ' || bad "binary model files: $(ls bin)"
grep -q '^1 OPENCV 160 120 ' dtext/cameras.txt || bad "OPENCV camera: $(tail -1 dtext/cameras.txt)"
"$VSI" import colmap bin --highlights hlb.txt --light flash -o bin.txt --quiet || bad "import (binary)"
"$VSI" import colmap dtext --highlights hlb2.txt --light flash -o dtext.txt --quiet || bad "import (text, OPENCV)"
same "OPENCV, binary, exact numbers" 1e-6 exact.txt bin.txt
cmp -s <(grep -v '^#' bin.txt | sed 's/#.*//') <(grep -v '^#' dtext.txt | sed 's/#.*//') && ok "OPENCV: binary and text models import to the same bytes" ||
    bad "OPENCV: binary and text models import differently"

cmp -s <(cut -d' ' -f1 hl.txt) <(cut -d' ' -f1 hlb.txt) && ! cmp -s hl.txt hlb.txt || bad "OPENCV: not distorted"
# Every track entry (IMAGE_ID, POINT2D_IDX) names a 2D point of that image
# that names the point back.
awk 'FNR == 1 { f++ } /^#/ { next }
     f == 1 { if (++line % 2) { img = $1; next } for (i = 3; i <= NF; i += 3) id[img, (i - 3) / 3] = $i; next }
     { for (i = 9; i < NF; i += 2) { n++; if (id[$i, $(i + 1)] != $1) bad++ } }
     END { exit !(n > 0 && bad == 0) }' text/images.txt text/points3D.txt &&
    ok "tracks and 2D points agree" || bad "tracks and 2D points disagree"

# Points: noise moves the written points, the 2D points stay the true
# projections, so the errors are positive and the import keeps the noisy
# points; without noise every error is 0.
"$SCENE" $scene --digits 17 --point-noise 0.01 -o noisy.txt --colmap noisy 2> log || { cat log; exit 1; }
"$VSI" import colmap noisy --max-error 1e9 -o noisy_imp.txt --quiet || bad "import (noisy)"
same "noisy points" 1e-9 <(grep '^point' noisy.txt) <(grep '^point' noisy_imp.txt)
awk '!/^#/ { n++; if ($8 > 0) pos++ } END { exit !(n == 30 && pos == 30) }' noisy/points3D.txt &&
    awk '!/^#/ { n++; if ($8 == 0) z++ } END { exit !(n == 30 && z == 30) }' text/points3D.txt &&
    ok "points3D errors: all > 0 with point noise, 0 without" || bad "points3D errors"
awk '!/^#/ { t = (NF - 8) / 2; if (t < 3) short++ } END { exit short > 0 }' text/points3D.txt &&
    ok "every point has a track of 3 or more images (the import's default --min-track)" ||
    bad "short tracks in points3D.txt"

# The masks agree with the model: the generator's contour rays, projected
# with the model's camera and poses, fall on the silhouettes (a quarter-pixel
# shift of the pixel convention fails this).
"$SCENE" $scene --contours 16 -o cont.txt --colmap cmodel --masks masks 2> log || { cat log; exit 1; }
python3 "$HERE/photo_check.py" contours masks cmodel cont.txt > out && ok "$(cat out)" || bad "masks and contours"

# The reconstruction from either file, on the explicit flow (--smoothing
# volume), whose result is continuous in the input: 12 digits give the same
# mesh. The default bending model's is not to the bit (its conjugate
# gradients stop at a relative residual, so a change of 1e-12 can change an
# iteration count): measured, different meshes and energy records 1.2%
# apart (docs/method.md, "Free faces").
dom=$(grep '^domain' text.txt)
{ echo "$dom"; grep -v '^domain' exact.txt; } > gen.txt
for f in gen text; do
    "$VSI" reconstruct $f.txt -o $f.vdb --mesh $f.ply --report $f.json --resolution 32 --quiet \
        --smoothing volume 2> log ||
        { bad "reconstruct $f.txt: $(tail -2 log)"; }
done
cmp -s gen.ply text.ply && ok "the same level set (mesh cmp)" || bad "the meshes differ"
if python3 - gen.json text.json <<'PY'
import json, sys
a, b = (json.load(open(p)) for p in sys.argv[1:3])
worst = 0.0
def cmp(x, y, where):
    global worst
    if isinstance(x, dict):
        for k in x: cmp(x[k], y[k], where + "." + k)
    elif isinstance(x, list):
        assert len(x) == len(y), where
        for i, (p, q) in enumerate(zip(x, y)): cmp(p, q, "%s[%d]" % (where, i))
    elif isinstance(x, float) and isinstance(y, float):
        worst = max(worst, abs(x - y) / max(abs(x), abs(y), 1e-300))
    else:
        assert x == y, "%s: %r != %r" % (where, x, y)
cmp(a["summary"], b["summary"], "summary")
cmp(a["energies"], b["energies"], "energies")
print("summary and %d energy records: largest relative difference %.2g" % (len(a["energies"]), worst))
sys.exit(worst > 1e-12)
PY
then ok "report: summary and energies within 1e-12"; else bad "report: summary or energies differ"; fi

# Bad options say what is wrong and write nothing.
"$SCENE" $scene -o x.txt --highlights h.txt 2> err; grep -q 'needs --colmap' err || bad "--highlights alone: $(cat err)"
"$SCENE" $scene -o x.txt --colmap m --distortion fisheye 2> err; grep -q "expected opencv" err || bad "--distortion: $(cat err)"
[ ! -e x.txt ] && [ ! -e m ] || bad "a bad option wrote something"
exit $fail
