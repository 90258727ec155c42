# tauflow: the two quick-start commands are `make demo` and `make test`.
SHELL := /bin/bash
CARGO ?= cargo
VENV ?= .venv
export TAUFLOW_PYTHON ?= $(abspath $(VENV))/bin/python
export CARGO_TARGET_DIR ?= $(CURDIR)/target

.PHONY: setup demo test lint doc fuzz bench

## Install missing Debian packages and the Python test virtualenv.
setup:
	@scripts/setup.sh "$(VENV)"

## Run the main job (for now: arm, take off, start, stop and land across the emulated link).
demo: setup
	$(CARGO) build --workspace --bins
	scripts/demo.sh

## Formatting, lints, the whole test suite, and the docs.
test: setup lint
	$(CARGO) build --workspace --bins
	set -o pipefail; $(CARGO) test --workspace 2>&1 | tee "$(CARGO_TARGET_DIR)/test-output.txt"
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --workspace --no-deps
	@awk '/^test result:/ { p += $$4; f += $$6 } END { printf "tests: %d passed, %d failed\n", p, f }' \
		"$(CARGO_TARGET_DIR)/test-output.txt"

lint:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

## Fuzz every decoder and parser (cargo-fuzz, nightly), FUZZ_SECONDS each: fuzz/README.md.
FUZZ_SECONDS ?= 30
fuzz:
	FUZZ_SECONDS=$(FUZZ_SECONDS) scripts/fuzz.sh

## Benchmarks: criterion (vision, renderer, DroneCAN, mcast, zenoh), then the end-to-end
## measurements of the release binaries, and one table of every figure beside its baseline
## and target (benchmarks/README.md). BENCH_ARGS=--quick for a short check.
BENCH_ARGS ?=
bench: setup
	$(CARGO) build --release --workspace --bins
	$(CARGO) bench -p benchmarks
	$(CARGO_TARGET_DIR)/release/benchmarks $(BENCH_ARGS)
