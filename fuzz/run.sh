#!/usr/bin/env bash
# `make fuzz`: run every fuzz target for a bounded time (FUZZ_SECONDS each, default 120) from a
# seed corpus of small valid inputs, then copy any crashing input into
# tests/fuzz_regressions/<target>/ so that `cargo test --test fuzz_regressions` keeps it fixed.
# Needs the nightly toolchain and `cargo install cargo-fuzz`. Not run by CI.
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${FUZZ_SECONDS:-120}"
targets="${FUZZ_TARGETS:-mcap_read c3d_import trc_import mot_import model_parse protocol_parse ros_decode ros_bag}"
ref=../shared/reference
corpus=fuzz/corpus
mkdir -p "$corpus"

seed() { # target, files...
  local t="$1"; shift
  mkdir -p "$corpus/$t"
  for f in "$@"; do [ -f "$f" ] && cp -f "$f" "$corpus/$t/" || true; done
}
bin="${BODYLOAD:-${CARGO_TARGET_DIR:-target}/release/bodyload}"
[ -x "$bin" ] || cargo build --release --quiet
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
"$bin" synth --motion analytic --duration 0.05 --rate 100 -o "$tmp/analytic.mcap" >/dev/null 2>&1
"$bin" synth --motion walking --duration 0.05 --rate 100 -o "$tmp/walking.mcap" >/dev/null 2>&1
seed mcap_read "$tmp/analytic.mcap" "$tmp/walking.mcap"
seed c3d_import $(ls -S "$ref"/recordings/c3d/*.c3d 2>/dev/null | tail -n 2)
head -c 4000 "$ref/opensim-walk/subject01_walk1.trc" > "$tmp/walk.trc" 2>/dev/null || true
seed trc_import "$tmp/walk.trc"
head -c 4000 "$ref/opensim-walk/subject01_walk1_grf.mot" > "$tmp/grf.mot" 2>/dev/null || true
{ cat "$tmp/grf.mot"; printf '\xff'; cat "$ref/opensim-walk/subject01_walk1_grf.xml"; } > "$tmp/grf-xml.bin" 2>/dev/null || true
seed mot_import "$tmp/grf.mot" "$tmp/grf-xml.bin"
"$bin" model export -o "$tmp/model.toml" >/dev/null
seed model_parse "$tmp/model.toml"
seed protocol_parse data/protocols/*.toml
printf 'std_msgs/Header header\nfloat64 x\nfloat64[3] v\nstring name\nint32[] ids\n================================================================================\nMSG: std_msgs/Header\nuint32 seq\ntime stamp\nstring frame_id\n\0' > "$tmp/def.bin"
printf '\x00\x01\x00\x00\x01\x00\x00\x00\x02\x00\x00\x00\x03\x00\x00\x00\x04\x00\x00\x00fp12\x00\x00\x00\x00\x00\x00\xf0\x3f' >> "$tmp/def.bin"
seed ros_decode "$tmp/def.bin"
printf '#ROSBAG V2.0\n' > "$tmp/magic.bag"
seed ros_bag "$tmp/magic.bag"

status=0
for t in $targets; do
  echo "== $t: ${secs} s"
  if ! (cd fuzz && cargo +nightly fuzz run "$t" "corpus/$t" -- -max_total_time="$secs" \
        -rss_limit_mb=4096 -max_len=65536 -timeout=20 2>&1 | tail -n 6); then
    status=1
  fi
  if compgen -G "fuzz/artifacts/$t/*" >/dev/null; then
    mkdir -p "tests/fuzz_regressions/$t"
    cp fuzz/artifacts/$t/* "tests/fuzz_regressions/$t/"
    echo "   crash inputs copied to tests/fuzz_regressions/$t/ (fix, then commit them)"
    status=1
  fi
done
exit $status
