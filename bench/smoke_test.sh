#!/usr/bin/env bash
# bench_smoke: the harness runs at a tiny size and writes its CSV (with the
# expected columns and a numeric row), the examples CSV, the markdown report
# and a PNG. Usage: smoke_test.sh VSI_BENCH OUTDIR EXAMPLES_DIR
set -euo pipefail
bench=$1 out=$2 examples=$3
rm -rf "$out"
mkdir -p "$out"
fail() { echo "FAIL: $*"; exit 1; }

"$bench" --sizes 24,32 --iterations 3 --min-seconds 0 --tts 24 --tts-limit 60 \
    --examples "$examples" --example-resolution 24 --bending-iterations 2 --bending-limit 60 \
    --csv "$out/results.csv" --markdown "$out/bench.md" --plot "$out/bench.png" \
    || fail "vsi_bench exited with $?"

csv=$out/results.csv
[ -s "$csv" ] || fail "no $csv"
header=$(head -n 1 "$csv")
for col in resolution active_voxels grid_bytes rss_peak_bytes dense_bytes ms_smoothing \
           ms_normal_term ms_point_term ms_rays ms_rebuild ms_rebuild_amortised ms_iteration \
           mvox_s_iteration ms_solver_iteration ms_meancurvature mvox_s_meancurvature \
           ratio_iteration_vs_meancurvature ms_sdftosdf mvox_s_sdftosdf tts_seconds \
           bending_unknowns ms_bending_cg mvox_s_bending_cg ratio_bending_cg_vs_stencil19 \
           ratio_bending_cg_vs_meancurvature bending_tts_seconds bending_tts_stop_reason; do
    echo ",$header," | grep -q ",$col," || fail "column $col missing from $csv: $header"
done
[ "$(wc -l < "$csv")" -eq 3 ] || fail "$csv should hold a header and 2 rows"
# The 32 row: numbers where they must be, positive.
row=$(grep '^32,' "$csv") || fail "no row for 32 across"
IFS=, read -r -a names <<< "$header"
IFS=, read -r -a vals <<< "$row"
for i in "${!names[@]}"; do
    case ${names[$i]} in
    active_voxels|grid_bytes|rss_peak_bytes|dense_bytes|ms_iteration|ms_meancurvature|ms_rebuild|ms_smoothing|\
    bending_unknowns|ms_bending_cg|ratio_bending_cg_vs_stencil19|ratio_bending_cg_vs_meancurvature)
        awk -v v="${vals[$i]}" 'BEGIN { exit !(v + 0 > 0) }' || fail "${names[$i]} = '${vals[$i]}' in $row"
        ;;
    esac
done
[ "$(grep -c . "$out/examples.csv")" -ge 2 ] || fail "examples.csv has no rows"
# The bending model's time to solution: the sphere row and one row an example
# (smoothing 3 = VSI_SMOOTH_BENDING), its seconds a number.
row=$(grep '^24,' "$csv") || fail "no row for 24 across"
IFS=, read -r -a vals <<< "$row"
for i in "${!names[@]}"; do
    [ "${names[$i]}" = bending_tts_seconds ] || continue
    awk -v v="${vals[$i]}" 'BEGIN { exit !(v + 0 > 0) }' || fail "bending_tts_seconds = '${vals[$i]}' in $row"
done
[ "$(awk -F, 'NR > 1 && $3 == 3 && $4 + 0 > 0' "$out/examples.csv" | wc -l)" -eq 3 ] \
    || fail "examples.csv should hold 3 bending rows with their seconds: $(cat "$out/examples.csv")"
grep -q '^## Bending model' "$out/bench.md" || fail "bench.md has no bending solver section"
grep -q '^| bending: sphere at 512' "$out/bench.md" || fail "bench.md has no bending targets"
grep -q '^## Targets' "$out/bench.md" || fail "bench.md has no targets section"
grep -q 'model name\|CPU' "$out/bench.md" || fail "bench.md does not describe the machine"
[ "$(head -c 8 "$out/bench.png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] || fail "bench.png is not a PNG"
echo "bench_smoke: ok"
