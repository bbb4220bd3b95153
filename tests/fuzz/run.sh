#!/usr/bin/env bash
# Builds the libFuzzer targets (tests/fuzz/CMakeLists.txt, clang) and runs
# each: first every input in tests/fuzz/regressions/TARGET/ once, then a
# bounded fuzzing run from a seed corpus generated from examples/*.txt.
# Exits non-zero on any finding (sanitizer report, failed check, timeout,
# out-of-memory); the input is left in BUILD/artifacts/TARGET/.
#
#   tests/fuzz/run.sh [BUILD_DIR]        (default build-fuzz; `make fuzz`)
#
# Environment:
#   FUZZ_RUNS     executions per target (default 200000; at least 100000 in CI)
#   FUZZ_SEED     libFuzzer's random seed (default 1: CI runs are repeatable;
#                 0 lets libFuzzer pick one, for longer local runs)
#   FUZZ_TARGETS  which targets (default "parse api colmap image")
#   JOBS          build parallelism (default 2)
#   FUZZ_JOBS     targets fuzzed at once (default JOBS)
set -euo pipefail
cd "$(dirname "$0")/../.."
root=$PWD
B=${1:-build-fuzz}
RUNS=${FUZZ_RUNS:-200000}
SEED=${FUZZ_SEED:-1}
TARGETS=${FUZZ_TARGETS:-parse api colmap image}
JOBS=${JOBS:-2}
FUZZ_JOBS=${FUZZ_JOBS:-$JOBS}

t0=$(date +%s)
# The compiler is chosen when the build directory is new (naming it again
# later would make CMake drop its cache).
compilers=()
[ -f "$B/CMakeCache.txt" ] || compilers=(-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++)
cmake -S tests/fuzz -B "$B" "${compilers[@]}" >/dev/null
cmake --build "$B" -j"$JOBS"
t_build=$(( $(date +%s) - t0 ))
echo "fuzz: build ${t_build}s"

# Sanitizer behaviour. Leaks are findings. halt_on_error for UBSan is also
# compiled in (-fno-sanitize-recover=undefined).
export ASAN_OPTIONS="detect_leaks=1:abort_on_error=0:symbolize=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
export TMPDIR=${TMPDIR:-/tmp}

seed_corpus() { # TARGET DIR
  local t=$1 dir=$2
  rm -rf "$dir"
  mkdir -p "$dir"
  case $t in
  parse)
    local f n
    for f in examples/*.txt; do
      n=$(basename "$f" .txt)
      cp "$f" "$dir/$n.txt"
      head -n 6 "$f" >"$dir/$n.head"                        # a few records
      sed 's/$/\r/' "$f" >"$dir/$n.crlf"                     # CRLF line ends
      { printf 'domain -5 -5 -5 5 5 5\n'; cat "$f"; } >"$dir/$n.domain"
    done
    # Lines at the length limit (4096 bytes) and past it.
    { printf 'point 1 2 3%4085s\n' ''; printf 'point 0 0 0\n'; } >"$dir/limit.txt"
    { printf '# %04200d\n' 0; printf 'point 0 0 0\n'; } >"$dir/too-long.txt"
    ;;
  api)
    "$B/make_api_seeds" "$dir" examples/*.txt
    ;;
  colmap)
    "$B/make_colmap_seeds" "$dir"
    ;;
  image)
    "$B/make_image_seeds" "$dir"
    ;;
  esac
}

run_target() { # TARGET: regressions, then the bounded run; prints its report, returns non-zero on a finding
  local t=$1 bin art corpus regs f extra t1 log dt execs cov
  bin="$B/fuzz_$t"
  art="$B/artifacts/$t"
  corpus="$B/corpus/$t"
  mkdir -p "$art"
  rm -f "$art"/crash-* "$art"/leak-* "$art"/timeout-* "$art"/oom-* "$art"/slow-unit-*

  # 1. Regressions: each input once (libFuzzer runs files given as arguments).
  regs=()
  if [ -d "tests/fuzz/regressions/$t" ]; then
    while IFS= read -r -d '' f; do regs+=("$f"); done \
      < <(find "tests/fuzz/regressions/$t" -type f ! -name '*.md' -print0 | sort -z)
  fi
  if [ ${#regs[@]} -gt 0 ]; then
    if ! "$bin" -artifact_prefix="$art/" "${regs[@]}" >"$B/regressions-$t.log" 2>&1; then
      tail -n 60 "$B/regressions-$t.log"
      echo "fuzz: FAILED: a regression input of fuzz_$t fails again (log: $B/regressions-$t.log)"
      return 1
    fi
  fi
  echo "fuzz: fuzz_$t: ${#regs[@]} regression inputs pass"

  # 2. A bounded run from the seeds.
  seed_corpus "$t" "$corpus"
  extra=()
  case $t in
  parse) extra=(-dict=tests/fuzz/parse.dict -max_len=12288) ;;  # lines of up to 4096 bytes, and longer
  api) extra=(-max_len=4096) ;;
  colmap) extra=(-max_len=16384) ;;
  image) extra=(-max_len=8192) ;;
  esac
  t1=$(date +%s)
  log="$B/fuzz-$t.log"
  if "$bin" -runs="$RUNS" -seed="$SEED" -timeout=30 -rss_limit_mb=4096 -print_final_stats=1 \
      -artifact_prefix="$art/" "${extra[@]}" "$corpus" >"$log" 2>&1; then
    dt=$(( $(date +%s) - t1 ))
    execs=$(sed -n 's/^stat::number_of_executed_units: *//p' "$log" | tail -n 1)
    cov=$(grep -o 'cov: [0-9]*' "$log" | tail -n 1)
    echo "fuzz: fuzz_$t: ${execs:-?} executions in ${dt}s, ${cov:-cov: ?}, corpus $(ls "$corpus" | wc -l) inputs: no finding"
    echo "fuzz_$t ${execs:-?} execs ${dt}s" >"$B/summary-$t.txt"
    if [ -n "$execs" ] && [ "$execs" -lt "$RUNS" ]; then
      echo "fuzz: FAILED: fuzz_$t stopped after $execs of $RUNS executions"
      return 1
    fi
  else
    tail -n 80 "$log"
    echo "fuzz: FAILED: fuzz_$t found something (log: $log); the input:"
    ls -l "$art"/ || true
    echo "fuzz: reproduce with $bin ARTIFACT; once fixed, copy it to tests/fuzz/regressions/$t/"
    return 1
  fi
}

# Each libFuzzer process runs on one core: FUZZ_JOBS targets at a time (each
# with its own seed, corpus and execution count, so a target's run is the
# same as alone), their reports printed in target order when all are done.
running=0
for t in $TARGETS; do
  if [ "$running" -ge "$FUZZ_JOBS" ]; then
    wait -n || true
    running=$((running - 1))
  fi
  rm -f "$B/summary-$t.txt" "$B/run-$t.status"
  # set -e holds in the subshell: any failing step leaves no status file.
  ( run_target "$t" >"$B/run-$t.out" 2>&1; echo 0 >"$B/run-$t.status" ) &
  running=$((running + 1))
done
wait
status=0
summary=()
for t in $TARGETS; do
  cat "$B/run-$t.out"
  [ "$(cat "$B/run-$t.status" 2>/dev/null)" = 0 ] || status=1
  [ -f "$B/summary-$t.txt" ] && summary+=("$(cat "$B/summary-$t.txt")")
done
echo "fuzz: ${summary[*]:-nothing run}; total $(( $(date +%s) - t0 ))s"
[ $status -eq 0 ] && echo "fuzz: all targets clean" || echo "fuzz: FAILED"
exit $status
