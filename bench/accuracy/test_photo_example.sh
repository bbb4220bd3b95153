#!/usr/bin/env bash
# test_photo_example.sh — examples/photos is what the generator makes, and
# its README's commands recover the object (ctest photos_example):
#
#   bash test_photo_example.sh VSI_SCENE VSI_SCORE VSI
#
# make.sh writes the set again into a scratch directory; the shipped files
# must be the same files with the same content: text byte for byte, else
# every number within 1e-9 relative (another maths library may round a last
# digit differently); PNGs byte for byte, else their pixels within a grey
# level (another zlib may compress differently). The images hold the
# highlights of highlights.txt and no other (photo_check.py). Then the
# README's commands: the import gives back scene.txt's records (1e-9), the
# reconstruction lies within the measured accuracy of the truth.
set -u
SCENE=${1:?usage: test_photo_example.sh VSI_SCENE VSI_SCORE VSI}
SCORE=${2:?usage: test_photo_example.sh VSI_SCENE VSI_SCORE VSI}
VSI=${3:?usage: test_photo_example.sh VSI_SCENE VSI_SCORE VSI}
HERE=$(cd "$(dirname "$0")" && pwd)
EX=$(cd "$HERE/../../examples/photos" && pwd)
T=$(mktemp -d)
trap 'rm -rf "$T"' EXIT
fail=0
ok() { echo "ok   $*"; }
bad() { echo "FAIL $*"; fail=1; }

sh "$EX/make.sh" "$SCENE" "$T/set" 2> "$T/log" || { cat "$T/log"; exit 1; }
shipped=$(cd "$EX" && find . -type f ! -name README.md ! -name make.sh | sort)
made=$(cd "$T/set" && find . -type f | sort)
[ "$shipped" = "$made" ] && ok "the same $(echo "$made" | wc -l) files" ||
    bad "files differ: $(diff <(echo "$shipped") <(echo "$made") | grep '^[<>]' | tr '\n' ' ')"
stale=0
for f in $made; do
    a=$EX/$f b=$T/set/$f
    [ -e "$a" ] || continue
    cmp -s "$a" "$b" && continue
    case $f in
    *.png) python3 "$HERE/photo_check.py" same "$a" "$b" || stale=1 ;;
    *) awk 'FNR == 1 { f++ } f == 1 { l[FNR] = $0; n1 = FNR; next }
            { n2 = FNR; k = split(l[FNR], x); m = split($0, y); if (k != m) bad = 1
              for (i = 1; i <= k; i++) if (x[i] != y[i]) {
                  d = x[i] - y[i]; s = (x[i] < 0 ? -x[i] : x[i]) + (y[i] < 0 ? -y[i] : y[i])
                  if (x[i] + 0 != x[i] || !((d < 0 ? -d : d) <= 1e-9 * s)) bad = 1 } }
            END { exit bad || n1 != n2 }' "$a" "$b" || { echo "differs: $f"; stale=1; } ;;
    esac
done
[ $stale = 0 ] && ok "shipped set = make.sh's output" ||
    bad "examples/photos is stale: run sh examples/photos/make.sh build/bench/accuracy/vsi_scene"
python3 "$HERE/photo_check.py" highlights "$EX/images" "$EX/masks" "$EX/highlights.txt" > "$T/out" &&
    ok "$(cat "$T/out")" || bad "images and highlights"

# The README's commands.
cd "$T"
"$VSI" import colmap "$EX/model" --highlights "$EX/highlights.txt" --light flash -o c.txt --quiet ||
    bad "vsi import colmap"
m=$(awk -v tol=1e-9 -f "$HERE/compare_records.awk" "$EX/scene.txt" c.txt) && ok "import = scene.txt: $m" ||
    bad "import != scene.txt: $m"
start=$(date +%s)
"$VSI" reconstruct c.txt -o object.vdb --mesh object.ply --resolution 48 --iterations 1000 --quiet ||
    bad "vsi reconstruct"
secs=$(($(date +%s) - start))
if "$SCORE" --truth "$EX/truth.txt" --constraints c.txt object.vdb --expect 'rms_voxels<0.9' \
    --expect 'max_voxels<3.5' --expect 'completeness>0.9' --expect 'points_max_voxels<0.2' \
    --expect 'rays_hit>11' --expect 'rays_truth_angle_mean_deg<3' > score.txt 2> err; then
    ok "recovered in ${secs} s: $(grep -E '^(rms_voxels|max_voxels|completeness|rays_truth_angle_mean_deg) ' score.txt |
        awk '{ printf "%s %.3g  ", $1, $2 }')"
else
    bad "the reconstruction: $(cat err)"
fi

# From the images themselves: the detector finds each image's one highlight
# within a pixel of the true one, and the masks' contours join the records.
"$VSI" highlights "$EX"/images/*.png -o found.txt --max-area 64 --quiet || bad "vsi highlights"
m=$(awk 'FNR == 1 { f++ } /^#/ || NF < 3 { next }
         f == 1 { u[$1] = $2; v[$1] = $3; n++; next }
         { if (!($1 in u) || ($1 in seen)) { extra++; next }
           seen[$1] = 1; d = sqrt(($2 - u[$1])^2 + ($3 - v[$1])^2); if (d > w) w = d }
         END { k = 0; for (i in seen) k++
               printf "%d of %d found, %d other, worst %.3f px", k, n, extra, w
               exit !(k == n && extra == 0 && w < 1) }' "$EX/highlights.txt" found.txt) &&
    ok "vsi highlights: $m" || bad "vsi highlights: $m"
"$VSI" import colmap "$EX/model" --highlights found.txt --light flash --masks "$EX/masks" \
    -o cm.txt --quiet || bad "vsi import colmap --masks"
nc=$(grep -c '^contour' cm.txt)
[ "$nc" -gt 200 ] && ok "$nc contour records from the masks" || bad "only $nc contour records"
start=$(date +%s)
# The default (bending) model, measured 2026-12-18: rms 0.24 voxel,
# coverage 0.905, mean normal error at the points 1.5 deg (0.27, 0.897 and
# 3.2 deg before contour rays met the surface at their chords' middles;
# 0.20 and 0.94 with --smoothing volume, the default until then, whose
# coverage bound was 0.9).
"$VSI" reconstruct cm.txt -o masked.vdb --resolution 48 --iterations 1000 --quiet ||
    bad "vsi reconstruct (masks)"
secs=$(($(date +%s) - start))
if "$SCORE" --truth "$EX/truth.txt" --constraints cm.txt masked.vdb --expect 'rms_voxels<0.35' \
    --expect 'max_voxels<2' --expect 'completeness>0.95' --expect 'coverage_size>0.85' \
    --expect 'points_max_voxels<0.2' --expect 'points_normal_mean_deg<2.5' > score_m.txt 2> err; then
    ok "from the images, recovered in ${secs} s: $(grep -E '^(rms_voxels|max_voxels|completeness|coverage_size|rays_hit) ' score_m.txt |
        awk '{ printf "%s %.3g  ", $1, $2 }')"
else
    bad "the reconstruction from the images: $(cat err)"
fi
exit $fail
