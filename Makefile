# Thin wrapper over CMake. `make demo` installs what is missing, builds and
# runs the shipped example; `make test` builds and runs the test suite.
BUILD ?= build
JOBS ?= 2

.PHONY: all setup build demo test accuracy clean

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

clean:
	rm -rf $(BUILD) out
