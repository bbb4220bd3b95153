# Thin wrapper over CMake. `make demo` installs what is missing, builds and
# runs the shipped example; `make test` builds and runs the test suite;
# `make sanitize` and `make fuzz` run it under ASan/UBSan and the fuzzers.
BUILD ?= build
JOBS ?= 2
FUZZ_BUILD ?= build-fuzz
ASAN_BUILD ?= build-asan
export JOBS

.PHONY: all setup build demo test accuracy bench fuzz sanitize format format-check clean

all: build

setup:
	bash .ci/setup.sh

build:
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release
	cmake --build $(BUILD) -j$(JOBS)

demo: setup build
	$(BUILD)/vsi demo -o out

# JOBS tests at a time: most are short single-process runs that leave a core
# idle, and none depends on timing or on another's files (docs/robustness.md).
test: build
	cd $(BUILD) && ctest --output-on-failure -j$(JOBS)

# Regenerates docs/accuracy.md and docs/img/acc_*.png (bench/accuracy, issue 4).
# ACC_ONLY=study make accuracy: only the smoothing models against the oracle
# RBF (bench/accuracy/study.sh, issue 13), its section replaced in the page;
# ACC_ONLY=page: the page rewritten from the last run's work files.
accuracy: build
	bash bench/accuracy/experiments.sh $(BUILD)

# Regenerates docs/bench.md, bench/results.csv, bench/examples.csv and
# docs/bench.png (bench/, issue 5): grid sizes 64..1024 with the OpenVDB
# anchors and the bending model's CG iteration, time to solution of the
# sphere and the examples, also with --smoothing bending capped at 20 outer
# iterations a level and 60 s (~15-20 minutes on 2 cores, 2 GB). Options: BENCH_ARGS="--sizes 64,128,256 --tts none"
# (build/bench/vsi_bench --help).
bench: build
	$(BUILD)/bench/vsi_bench $(BENCH_ARGS)

# libFuzzer targets for the constraint parser and the C API (clang; tests/fuzz/,
# docs/robustness.md): regression inputs, then FUZZ_RUNS executions each
# (default 200000) from seeds made of examples/*.txt. Fails on any finding.
fuzz:
	bash tests/fuzz/run.sh $(FUZZ_BUILD)

# The library and the ctest suite under AddressSanitizer + UBSan (clang,
# VSI_SANITIZE; tests/sanitize/, docs/robustness.md).
sanitize:
	bash tests/sanitize/run.sh $(ASAN_BUILD)

# One style for the C and C++ sources (.clang-format; Debian's clang-format 14).
FORMAT_FILES = $(shell git ls-files 'core/*.[ch]' 'core/*.[ch]pp' 'narrowband/*.[ch]pp' \
                 'narrowband/*.inl' 'io/*.[ch]' 'io/*.cpp' 'io/*.hpp' 'io/cli/*.[ch]')
CLANG_FORMAT ?= clang-format
format:
	$(CLANG_FORMAT) -i $(FORMAT_FILES)

# Fails if a file is not in the style (no file is changed).
format-check:
	$(CLANG_FORMAT) --dry-run --Werror $(FORMAT_FILES)

clean:
	rm -rf $(BUILD) out
