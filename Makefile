# bodyload — common tasks. `make test` is what CI runs.
CARGO ?= cargo
BODYLOAD = $(CARGO) run --release --quiet --
FIXTURES = fixtures/analytic.mcap fixtures/walking.mcap

.PHONY: build test lint fmt bench bench-memory fuzz fixtures example clean

build:
	$(CARGO) build --release

## The test command of the README and of CI: formatting, lints, then every test.
test: lint
	$(CARGO) test

lint:
	$(CARGO) fmt --check
	$(CARGO) clippy --all-targets -- -D warnings

fmt:
	$(CARGO) fmt

## Every criterion bench, then one table of them (time, throughput, ratio to the same-run baseline).
bench:
	$(CARGO) bench
	python3 benches/table.py

## Peak memory of `process` on a 10-minute and a 1-hour synthetic session.
bench-memory:
	benches/memory.sh

## Each fuzz target for FUZZ_SECONDS (default 120); needs nightly and `cargo install cargo-fuzz`.
FUZZ_SECONDS ?= 120
fuzz:
	FUZZ_SECONDS=$(FUZZ_SECONDS) fuzz/run.sh

## Regenerate the committed fixtures from `bodyload synth` (a test checks they do not drift).
fixtures:
	$(BODYLOAD) synth --motion analytic --duration 5 --rate 100 --seed 1 --noise 0.5 -o fixtures/analytic.mcap
	$(BODYLOAD) synth --motion walking --duration 3 --rate 100 --seed 1 -o fixtures/walking.mcap

## The README's first command: process the walking fixture and summarise the output.
example:
	$(BODYLOAD) process fixtures/walking.mcap -o out.mcap
	$(BODYLOAD) inspect out.mcap

clean:
	$(CARGO) clean
