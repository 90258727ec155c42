# tauflow: the two quick-start commands are `make demo` and `make test`.
SHELL := /bin/bash
CARGO ?= cargo
VENV ?= .venv
export TAUFLOW_PYTHON ?= $(abspath $(VENV))/bin/python
export CARGO_TARGET_DIR ?= $(CURDIR)/target

.PHONY: setup demo test check-fresh lint doc fuzz bench

## Install missing Debian packages and the Python test virtualenv.
setup:
	@scripts/setup.sh "$(VENV)"

## Run the main job (for now: arm, take off, start, stop and land across the emulated link).
demo: setup
	$(CARGO) build --workspace --bins
	scripts/demo.sh

## Formatting, lints, the whole test suite, and the docs. Every test binary runs even when
## one fails; the last line counts passed and failed over all of them.
test: setup lint
	$(CARGO) build --workspace --bins
	@scripts/test-tools.sh
	@set -o pipefail; status=0; \
	TAUFLOW_REQUIRE_VM=1 $(CARGO) test --workspace --no-fail-fast 2>&1 | \
		tee "$(CARGO_TARGET_DIR)/test-output.txt" || status=1; \
	RUSTDOCFLAGS="-D warnings" $(CARGO) doc --workspace --no-deps || status=1; \
	awk '/^test result:/ { p += $$4; f += $$6 } END { printf "tests: %d passed, %d failed\n", p, f }' \
		"$(CARGO_TARGET_DIR)/test-output.txt"; \
	exit $$status

## `make demo` and `make test` in a bare Debian 12 root (debootstrap --variant=minbase), as on
## a new machine: scripts/check-fresh.sh. Needs root or sudo; about an hour on two cores.
check-fresh:
	scripts/check-fresh.sh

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
