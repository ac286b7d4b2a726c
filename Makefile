# The commands people type. `make test` is what CI runs (through .ci/run).
CARGO ?= cargo
NOSTD_RUSTFLAGS = -C link-arg=-nostartfiles -C link-arg=-static -C link-arg=-nostdlib
FUZZ_SECONDS ?= 20

.PHONY: all build test unit lint fmt check-nostd fuzz-build fuzz-smoke bench mission rota clients

all: build

build:
	$(CARGO) build --workspace --release

## The main job: a simulated mission on the thesis's simple world, with its picture.
mission:
	$(CARGO) run --release -p rota-host-sim --bin rota-sim -- run --world worlds/thesis-simple.toml --picture out/thesis-simple.png --json

## Everything CI checks: lint, the no_std link probe, and every test.
test: lint check-nostd unit

unit:
	$(CARGO) test --workspace --release

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

fmt:
	$(CARGO) fmt --all

## Links a #![no_std] #![no_main] binary against rota-protocol and rota-firmware (default features off).
check-nostd:
	cd nostd-probe && RUSTFLAGS="$(NOSTD_RUSTFLAGS)" $(CARGO) build --release --target x86_64-unknown-linux-gnu
	@echo "no_std probe linked: nostd-probe/target/x86_64-unknown-linux-gnu/release/rota-nostd-probe"

## Builds the fuzz targets (needs nightly and cargo-fuzz).
fuzz-build:
	cd fuzz && $(CARGO) +nightly fuzz build

## Runs each fuzz target for FUZZ_SECONDS seconds.
fuzz-smoke:
	cd fuzz && for t in $$($(CARGO) +nightly fuzz list); do \
		$(CARGO) +nightly fuzz run $$t -- -max_total_time=$(FUZZ_SECONDS) || exit 1; \
	done

bench:
	$(CARGO) bench --workspace

## The std program for the youBot's onboard PC.
rota:
	$(CARGO) build --release -p rota-firmware --features rota-bin --bin rota
