#!/usr/bin/env bash
# `vsi import colmap` end to end (io/cli/import.c):
#   colmap_cli_test.sh VSI TEST_COLMAP
# The synthetic model (test_colmap --write-model) in text and in binary gives
# the same constraint file but for the header's model line; usage and input
# errors exit 2 with their message and write nothing; the file is
# reconstructed (a small grid).
set -u
vsi=$1 gen=$2
case $vsi in /*) ;; *) vsi=$PWD/$vsi ;; esac
imp() { "$vsi" import "$@"; }
t=$(mktemp -d "${TMPDIR:-/tmp}/vsi-colmap-cli.XXXXXX")
trap 'rm -rf "$t"' EXIT
fails=0
fail() { echo "FAIL: $*"; fails=$((fails + 1)); }

"$gen" --write-model "$t" || { echo "FAIL: cannot write the model"; exit 1; }
printf '# highlights\nimg_00.jpg 320.5 240.25\nimg_04.jpg 100 200 sun:0,0,1\n' >"$t/hl.txt"
cd "$t"
imp colmap text --highlights hl.txt --light flash -o a.txt 2>err || fail "text import: $(cat err)"
imp colmap bin --highlights hl.txt --light flash -o b.txt --quiet 2>err || fail "binary import: $(cat err)"
[ -s err ] && fail "--quiet printed: $(cat err)"
cmp -s <(tail -n +2 a.txt) <(tail -n +2 b.txt) || fail "text and binary models give different constraints"
grep -q '^# vsi import colmap: model text (text), 5 cameras, 7 images, 20 points3D$' a.txt || fail "header: $(head -1 a.txt)"
[ "$(grep -c '^specular ' a.txt)" = 2 ] || fail "two speculars"
[ "$(grep -c '^point ' a.txt)" = 9 ] || fail "nine points"

expect() { # STATUS MESSAGE ARGS...
  local want=$1 msg=$2
  shift 2
  imp "$@" >out 2>err
  local rc=$?
  [ $rc = "$want" ] || fail "$* exits $rc, not $want"
  grep -qF -- "$msg" err || fail "$*: message '$(cat err)' lacks '$msg'"
}
expect 2 "no COLMAP model here" colmap . -o x.txt
expect 2 "no output: give -o OUT.txt" colmap text
expect 2 "unknown option '--res'" colmap text -o x.txt --res 3
expect 2 "option '--output' given twice" colmap text -o x.txt -o y.txt
expect 2 "hl.txt:2: no light for this highlight" colmap text -o x.txt --highlights hl.txt
expect 2 "--masks 'm': not a directory" colmap text -o x.txt --masks m
expect 2 "--contour-step without --masks does nothing" colmap text -o x.txt --contour-step 5
expect 2 "--light without --highlights does nothing" colmap text -o x.txt --light flash
expect 2 "no point passes the filters" colmap text -o x.txt --min-track 7
expect 2 "unknown format 'bundler'" bundler text -o x.txt
[ -e x.txt ] && fail "an output after an error"
imp colmap --help | grep -q '^Usage: vsi import colmap MODEL -o OUT.txt' || fail "--help"

"$vsi" reconstruct a.txt -o a.vdb --resolution 32 --quiet >out 2>err || fail "reconstruct: $(tail -3 err)"
[ -s a.vdb ] || fail "no a.vdb"
[ $fails = 0 ] && echo "colmap cli: all checks pass" || echo "colmap cli: $fails failures"
[ $fails = 0 ]
