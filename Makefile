# The commands people type. `make test` is what CI runs (through .ci/run).
CARGO ?= cargo
NOSTD_RUSTFLAGS = -C link-arg=-nostartfiles -C link-arg=-static -C link-arg=-nostdlib
FUZZ_SECONDS ?= 20

.PHONY: soak soak-ci fuzz-controller all build test unit lint fmt check-nostd fuzz-build fuzz-smoke bench bench-instructions bench-poll bench-replan bench-render bench-parts noise-bench mission mission-thesis urg-maps rota clients

all: build

build:
	$(CARGO) build --workspace --release

## The main job: a simulated mission on the thesis's simple world, with its picture.
mission:
	$(CARGO) run --release -p rota-host-sim --bin rota-sim -- run --world worlds/thesis-simple.toml --picture out/thesis-simple.png --json

## The same mission with the thesis's planner.
mission-thesis:
	$(CARGO) run --release -p rota-host-sim --bin rota-sim -- run --world worlds/thesis-complex.toml --planner thesis --picture out/thesis-complex-thesis.png --json

## The real URG-04LX logs of data/urg-logs mapped through the firmware (odometry only, for now).
urg-maps:
	$(CARGO) run --release -p rota-host-sim --bin rota-sim -- map data/urg-logs/exp1.dat --picture out/exp1-map.png --json
	$(CARGO) run --release -p rota-host-sim --bin rota-sim -- map data/urg-logs/exp2.dat --picture out/exp2-map.png --json

## Everything CI checks: lint, the no_std link probe, every test, the fuzz targets' build, the
## real third-party clients against the emulated devices, and the static rota binaries.
test: lint check-nostd unit fuzz-build clients rota soak-ci

unit:
	$(CARGO) test --workspace --release

lint:
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings

## hokuyolx (TCP) and rsl-comm-py (pty) against `rota-sim serve`, in a venv (needs python3).
clients:
	tests/clients/run.sh

fmt:
	$(CARGO) fmt --all

## Links a #![no_std] #![no_main] binary against rota-protocol and rota-firmware (default features off),
## including a whole Controller::poll at the deployed map sizes, and checks every error type is a core::error::Error.
check-nostd:
	cd nostd-probe && RUSTFLAGS="$(NOSTD_RUSTFLAGS)" $(CARGO) build --release --target x86_64-unknown-linux-gnu
	@echo "no_std probe linked: nostd-probe/target/x86_64-unknown-linux-gnu/release/rota-nostd-probe"

## Builds the fuzz targets as plain binaries (no sanitizer; proves they compile).
fuzz-build:
	cd fuzz && $(CARGO) build --release

## Runs each fuzz target for FUZZ_SECONDS seconds (needs nightly and `cargo install cargo-fuzz`).
## `controller` runs without ASan and comparison tracing (14x faster; overflow checks stay on).
fuzz-smoke:
	cd fuzz && for t in $$($(CARGO) +nightly fuzz list); do \
		case $$t in \
		controller) flags="-s none --no-trace-compares"; extra="-dict=controller.dict -max_len=4096";; \
		*) flags=""; extra="";; \
		esac; \
		$(CARGO) +nightly fuzz run $$flags $$t -- -max_total_time=$(FUZZ_SECONDS) $$extra || exit 1; \
	done

## The whole-controller fuzz target for FUZZ_SECONDS (RELIABILITY.md's figures: 600).
fuzz-controller:
	cd fuzz && $(CARGO) +nightly fuzz run -s none --no-trace-compares controller -- \
		-max_total_time=$(FUZZ_SECONDS) -max_len=4096 -dict=controller.dict -print_final_stats=1

## BENCHMARKS.md: the planners side by side on every world set (shipped, Moving AI, the 300 BARN
## worlds, generated), the BARN metric, the simulator's speed; pictures in docs/benchmarks/; JSON
## in target/bench/ (BENCH_DIR). 16 min on the shared 2-core machine (15 min 47 s measured); BENCH_QUICK=1 a
## subset in about 2 min (it writes BENCHMARKS.md too: do not commit that one).
## The instruction-count and replanning benches run first and leave target/bench/instructions.json
## and target/bench/replan.json, which BENCHMARKS.md renders ("not run" without them).
BENCH_QUICK ?=
bench: bench-instructions bench-poll bench-replan
	BENCH_QUICK=$(BENCH_QUICK) $(CARGO) run --release -p rota-host-sim --bin rota-bench

## Re-renders BENCHMARKS.md from target/bench/*.json without running the missions again.
bench-render:
	$(CARGO) run --release -p rota-host-sim --bin rota-bench -- --render-only

## The older benches: criterion parts of the map and planner, and whole missions' per-scan cycles.
bench-parts:
	$(CARGO) bench -p rota-firmware --bench map_and_plan
	$(CARGO) bench -p rota-host-sim --bench missions

## The per-scan stages counted in instructions (iai-callgrind under valgrind; needs
## `iai-callgrind-runner` 0.16.1, which .ci/run installs): target/bench/instructions.json.
bench-instructions:
	IAI_CALLGRIND_SAVE_SUMMARY=json $(CARGO) bench -p rota-host-sim --bench instructions
	python3 scripts/instructions-json.py "$${CARGO_TARGET_DIR:-target}" target/bench/instructions.json

## Whole Controller::poll calls with a scan, in instructions under callgrind (real missions, only
## the firmware's poll counted), merged into target/bench/instructions.json. Needs valgrind.
bench-poll:
	$(CARGO) bench -p rota-host-sim --bench poll

## Clearway's route check and re-plan against a from-scratch A* (the pathfinding crate) over real
## missions' map updates, in instructions under callgrind: target/bench/replan.json.
bench-replan:
	$(CARGO) bench -p rota-host-sim --bench replan

## The std program for the youBot's onboard PC: target/release/rota, and static binaries that run
## on the robot's old Ubuntu whatever its glibc: target/x86_64-unknown-linux-musl/release/rota and,
## where that target is installed, target/i686-unknown-linux-musl/release/rota (32-bit installs).
MUSL_TARGETS = x86_64-unknown-linux-musl i686-unknown-linux-musl
rota:
	$(CARGO) build --release -p rota --bin rota
	@for t in $(MUSL_TARGETS); do \
		if rustup target list --installed 2>/dev/null | grep -qx $$t; then \
			$(CARGO) build --release -p rota --bin rota --target $$t || exit 1; \
			echo "static: target/$$t/release/rota"; \
		else echo "skipped $$t (rustup target add $$t)"; fi; \
	done

## Every world (worlds/*.toml, worlds/generated/*.toml) over seeds 1..SEEDS with NOISE and PLANNER,
## two at a time; JSON lines in out/noise-bench-NOISE.jsonl, a markdown table per world kind.
SEEDS ?= 20
NOISE ?= datasheet
PLANNER ?= clearway
noise-bench:
	scripts/noise-bench.sh $(SEEDS) $(NOISE) $(PLANNER)

## 1000 seeded missions on the generated worlds, datasheet noise and a random fault mix each,
## two at a time: writes RELIABILITY.md (and RELIABILITY.jsonl, every mission's JSON and command).
SOAK ?= 1000
soak:
	python3 scripts/soak.py $(SOAK) --out RELIABILITY.md

## The short soak CI runs: 40 missions, fails on any contact or panic (write-up in out/).
soak-ci:
	python3 scripts/soak.py 40 --out out/soak-ci.md --check
