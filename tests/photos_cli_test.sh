#!/usr/bin/env bash
# `vsi highlights` and `vsi import colmap --masks` end to end (io/cli/highlights.c,
# io/cli/import.c):
#   photos_cli_test.sh VSI TEST_PHOTOS
# test_photos --write renders the photo set (a glossy sphere, six cameras,
# masks); the highlights found in the flash photographs name the model's
# images and import with the masks into speculars and contours that
# reconstruct; bad images, names and options exit 2 and write nothing.
set -u
vsi=$1 gen=$2
case $vsi in /*) ;; *) vsi=$PWD/$vsi ;; esac
t=$(mktemp -d "${TMPDIR:-/tmp}/vsi-photos-cli.XXXXXX")
trap 'rm -rf "$t"' EXIT
fails=0
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }

"$gen" --write "$t/set" >/dev/null || { echo "FAIL: cannot render the photo set"; exit 1; }
cd "$t"
# the model names its images shot_N.png; the flash shots (PNG and JPEG) under those names
mkdir photos
for i in 0 1 2 3 4 5; do
  f=$(ls set/flash_shot_$i.png.*)
  cp "$f" photos/shot_$i.png
done
"$vsi" highlights photos/*.png -o hl.txt --preview prev 2>err || fail "highlights: $(cat err)"
grep -q "vsi: 6 images: 6 highlights" err || fail "summary: $(cat err)"
[ "$(grep -vc '^#' hl.txt)" = 6 ] || fail "six highlight lines: $(cat hl.txt)"
grep -q '^shot_0.png 200.0000 150.0000 ' hl.txt || fail "shot_0's highlight: $(grep '^shot_0' hl.txt)"
[ "$(ls prev | wc -l)" = 6 ] && [ -s prev/shot_3.png.png ] || fail "previews: $(ls prev)"
"$vsi" highlights photos/*.png -o hl2.txt --quiet 2>err && [ ! -s err ] || fail "--quiet: $(cat err)"
cmp -s hl.txt hl2.txt || fail "two runs differ"

"$vsi" import colmap set/model --highlights hl.txt --light flash --masks set/masks --min-track 1 \
  -o c.txt 2>err || fail "import with masks: $(cat err)"
grep -q '6 speculars, 347 contours from 6 masks$' c.txt || fail "header: $(sed -n 3p c.txt)"
grep -q -- '--masks set/masks --contour-step 10 --mask-blur 1 ' c.txt || fail "options line: $(sed -n 2p c.txt)"
[ "$(grep -c '^contour ' c.txt)" = 347 ] || fail "347 contour records"
"$vsi" import colmap set/model --masks set/masks --min-track 1 --contour-step 20 -o c20.txt 2>err \
  || fail "--contour-step 20: $(cat err)"
n20=$(grep -c '^contour ' c20.txt)
[ "$n20" -gt 150 ] && [ "$n20" -lt 190 ] || fail "--contour-step 20 gives $n20 contours"
# The contours carve the bending model's surface to the silhouettes and it
# comes to rest (docs/method.md, "Contour rays"; measured: settled after 37
# steps, normals 1.8 deg off on average, 0.04 voxel from the sphere; meeting
# contours at their first crossing instead, the paper's way: still moving at
# the cap, 18.6 deg).
"$vsi" reconstruct c.txt -o s.vdb --resolution 32 --iterations 300 2>err || fail "reconstruct: $(cat err)"
sum=$(grep '^vsi: [0-9]* iterations' err)
case $sum in *" converged;"* | *" settled;"*) ;; *) fail "reconstruct does not come to rest: $sum" ;; esac
mean=$(sed -n 's/.*normal error mean \([0-9.]*\) deg.*/\1/p' <<<"$sum")
awk -v m="${mean:-99}" 'BEGIN { exit !(m < 3) }' || fail "reconstruct: normals $mean deg off (over 3): $sum"
# an EXR (vsi render's half RGBA) reads too
"$vsi" render s.vdb -o s.exr --size 160x120 --quiet 2>err || fail "render: $(cat err)"
"$vsi" highlights s.exr -o e.txt --quiet --preview eprev 2>err || fail "highlights of an EXR: $(cat err)"
grep -q '^# s.exr: 160x120 EXR, maximum ' e.txt || fail "EXR comment: $(sed -n 3p e.txt)"
[ -s eprev/s.exr.png ] || fail "EXR preview"

expect() { # STATUS MESSAGE ARGS...
  local want=$1 msg=$2
  shift 2
  "$vsi" "$@" >out 2>err
  local rc=$?
  [ $rc = "$want" ] || fail "$* exits $rc, not $want"
  grep -qF -- "$msg" err || fail "$*: message '$(cat err)' lacks '$msg'"
}
printf 'not an image\n' >photos/bad.png
head -c 3000 photos/shot_1.png >photos/cut.png
expect 2 "photos/bad.png: not an image" highlights photos/shot_0.png photos/bad.png -o x.txt --preview px
expect 2 "truncated JPEG" highlights photos/cut.png -o x.txt
[ -n "$(ls px 2>/dev/null)" ] && fail "previews written on error"
[ -e x.txt ] && fail "x.txt written on error"
expect 2 "have the same name 'shot_0.png' (give --root" highlights photos/shot_0.png ./photos/shot_0.png -o x.txt
expect 2 "no image" highlights -o x.txt
expect 2 "no output: give -o OUT.txt" highlights photos/shot_0.png
expect 2 "--threshold '1.5': must be within (0, 1]" highlights photos/shot_0.png -o x.txt --threshold 1.5
expect 2 "--threshold and --level: give one" highlights photos/shot_0.png -o x.txt --threshold 0.5 --level 0.5
expect 2 "--max-area '0': at least --min-area" highlights photos/shot_0.png -o x.txt --max-area 0
expect 2 "is not under --root" highlights photos/shot_0.png -o x.txt --root set
cp photos/shot_0.png "photos/a b.png"
expect 2 "holds a space" highlights "photos/a b.png" -o x.txt
expect 2 "IMAGE 'nope.png': No such file" highlights nope.png -o x.txt
[ -e x.txt ] && fail "x.txt written on error"
mkdir -p set/sub && cp photos/shot_0.png set/sub/
"$vsi" highlights --root set set/sub/shot_0.png -o r.txt --quiet || fail "--root"
grep -q '^sub/shot_0.png 200.0000 150.0000 ' r.txt || fail "--root name: $(grep -v '^#' r.txt)"
# a mask of the wrong size (test_photos' own bad case): nothing written
expect 2 "masks_size/shot_1.png.png: the mask is 200x150 pixels, image shot_1.png is 400x300" \
  import colmap set/model --masks set/masks_size --min-track 1 -o w.txt
[ -e w.txt ] && fail "w.txt written on error"

[ $fails = 0 ] && echo ok
exit $((fails > 0))
