# Thin wrapper over CMake. `make demo` installs what is missing, builds and
# runs the shipped example; `make test` builds and runs the test suite.
BUILD ?= build
JOBS ?= 2

.PHONY: all setup build demo test accuracy bench clean

all: build

setup:
	bash .ci/setup.sh

build:
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release
	cmake --build $(BUILD) -j$(JOBS)

demo: setup build
	$(BUILD)/vsi demo -o out

test: build
	cd $(BUILD) && ctest --output-on-failure

# Regenerates docs/accuracy.md and docs/img/acc_*.png (bench/accuracy, issue 4).
accuracy: build
	bash bench/accuracy/experiments.sh $(BUILD)

# Regenerates docs/bench.md, bench/results.csv, bench/examples.csv and
# docs/bench.png (bench/, issue 5): grid sizes 64..1024 with the OpenVDB
# anchors, time to solution of the sphere and the examples (~15 minutes on
# 2 cores, 1.2 GB). Options: BENCH_ARGS="--sizes 64,128,256 --tts none"
# (build/bench/vsi_bench --help).
bench: build
	$(BUILD)/bench/vsi_bench $(BENCH_ARGS)

clean:
	rm -rf $(BUILD) out
