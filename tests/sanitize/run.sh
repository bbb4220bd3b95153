#!/usr/bin/env bash
# Builds the library, the program and the test suite with AddressSanitizer +
# UndefinedBehaviorSanitizer (clang, CMake option VSI_SANITIZE) and runs the
# ctest suite under them. Any report fails the run: ASan and LeakSanitizer
# stop the process, UBSan is made to (halt_on_error). The suppressions in
# tests/sanitize/*.supp cover code that is not ours; each line says why.
#
#   tests/sanitize/run.sh [BUILD_DIR]       (default build-asan; `make sanitize`)
#
# Environment:
#   SANITIZE_CTEST_ARGS  extra ctest arguments (e.g. "-R engine")
#   SANITIZE_FULL=1      also the three longest engine tests (see below)
#   JOBS                 build and ctest parallelism (default 2)
#
# The bench/ tools and their tests are left out (VSI_BUILD_BENCH=OFF): they
# run long solves that add nothing the engine tests do not cover. -O1 -g1
# keeps the build about half as long as -O2 -g with line numbers in reports.
set -euo pipefail
cd "$(dirname "$0")/../.."
B=${1:-build-asan}
JOBS=${JOBS:-2}
here=$PWD/tests/sanitize

t0=$(date +%s)
# clang's sanitizers (it builds this in less than half gcc's CPU time); the
# compiler is chosen when the build directory is new
# (naming it again later would make CMake drop the cache and these options).
compilers=()
[ -f "$B/CMakeCache.txt" ] || compilers=(-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++)
cmake -S . -B "$B" "${compilers[@]}" -DVSI_SANITIZE=ON -DVSI_BUILD_BENCH=OFF -DVSI_BUILD_TESTS=ON \
  -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DCMAKE_C_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" \
  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="-O1 -g1 -DNDEBUG" >/dev/null
cmake --build "$B" -j"$JOBS"
t_build=$(( $(date +%s) - t0 ))
echo "sanitize: build ${t_build}s"

# Leaks are findings.
export ASAN_OPTIONS="detect_leaks=1:halt_on_error=1:strict_string_checks=1${ASAN_OPTIONS:+:$ASAN_OPTIONS}"
export LSAN_OPTIONS="suppressions=$here/lsan.supp:print_suppressions=0${LSAN_OPTIONS:+:$LSAN_OPTIONS}"
export UBSAN_OPTIONS="halt_on_error=1:print_stacktrace=1:suppressions=$here/ubsan.supp${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"

# Reduced size: the engine tests that are long solves to equilibrium (40-64
# voxels, thousands of steps; 604 of the engine's 655 s in a Release run on
# a loaded machine) are left out. The same kernels run, shorter, in the other Flow and
# Bending tests and in the cli and determinism tests: the sanitizers look
# for bad accesses and undefined behaviour on a code path, which a longer
# run of that path does not add. SANITIZE_FULL=1 runs everything.
long_tests=(Flow.NormalsImproveOnPointsAlone Flow.DensePointsReachTheSphere Flow.FixedVolumeAndConvection
            Flow.SuperStepsRestWhereTheExplicitFlowRests Flow.SuperStepsWithNormalsRestWhereTheExplicitFlowRests
            Bending.PointsOnASphereGiveTheSphere Bending.SphereStaysPutAtTwoRadii)
if [ "${SANITIZE_FULL:-0}" != 1 ] && [ -z "${GTEST_FILTER:-}" ]; then
  GTEST_FILTER="-$(IFS=:; echo "${long_tests[*]}")"
  export GTEST_FILTER
fi

t1=$(date +%s)
status=0
# shellcheck disable=SC2086
(cd "$B" && ctest --output-on-failure -j"$JOBS" ${SANITIZE_CTEST_ARGS:-}) || status=$?
t_test=$(( $(date +%s) - t1 ))
echo "sanitize: build ${t_build}s, tests ${t_test}s, total $(( $(date +%s) - t0 ))s"
if [ $status -ne 0 ]; then
  echo "sanitize: FAILED (a test failed or a sanitizer reported; see the output above)"
  exit $status
fi
echo "sanitize: clean"
