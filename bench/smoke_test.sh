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
    --examples "$examples" --example-resolution 24 \
    --csv "$out/results.csv" --markdown "$out/bench.md" --plot "$out/bench.png" \
    || fail "vsi_bench exited with $?"

csv=$out/results.csv
[ -s "$csv" ] || fail "no $csv"
header=$(head -n 1 "$csv")
for col in resolution active_voxels grid_bytes rss_peak_bytes dense_bytes ms_smoothing \
           ms_normal_term ms_point_term ms_rays ms_rebuild ms_rebuild_amortised ms_iteration \
           mvox_s_iteration ms_solver_iteration ms_meancurvature mvox_s_meancurvature \
           ratio_iteration_vs_meancurvature ms_sdftosdf mvox_s_sdftosdf tts_seconds; do
    echo ",$header," | grep -q ",$col," || fail "column $col missing from $csv: $header"
done
[ "$(wc -l < "$csv")" -eq 3 ] || fail "$csv should hold a header and 2 rows"
# The 32 row: numbers where they must be, positive.
row=$(grep '^32,' "$csv") || fail "no row for 32 across"
IFS=, read -r -a names <<< "$header"
IFS=, read -r -a vals <<< "$row"
for i in "${!names[@]}"; do
    case ${names[$i]} in
    active_voxels|grid_bytes|rss_peak_bytes|dense_bytes|ms_iteration|ms_meancurvature|ms_rebuild|ms_smoothing)
        awk -v v="${vals[$i]}" 'BEGIN { exit !(v + 0 > 0) }' || fail "${names[$i]} = '${vals[$i]}' in $row"
        ;;
    esac
done
[ "$(grep -c . "$out/examples.csv")" -ge 2 ] || fail "examples.csv has no rows"
grep -q '^## Targets' "$out/bench.md" || fail "bench.md has no targets section"
grep -q 'model name\|CPU' "$out/bench.md" || fail "bench.md does not describe the machine"
[ "$(head -c 8 "$out/bench.png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] || fail "bench.png is not a PNG"
echo "bench_smoke: ok"
