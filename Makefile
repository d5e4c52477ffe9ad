# bodyload — common tasks. `make test` is what CI runs.
CARGO ?= cargo
BODYLOAD = $(CARGO) run --release --quiet --
FIXTURES = fixtures/analytic.mcap fixtures/walking.mcap

.PHONY: build test lint fmt bench fixtures example clean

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

bench:
	$(CARGO) bench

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
