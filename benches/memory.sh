#!/usr/bin/env bash
# Peak resident memory of `bodyload process` against the recording's length (issue 8): a
# 10-minute and a 1-hour synthetic walking session at 100 Hz, whole-body model, measured with
# GNU time's "Maximum resident set size". Prints one line per length and the ratio.
# Usage: benches/memory.sh [extra process options…]   (builds the release binary if needed)
# MINUTES="10 60" (default) sets the two lengths compared, first the shorter.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${BODYLOAD:-${CARGO_TARGET_DIR:-target}/release/bodyload}
[ -x "$bin" ] || cargo build --release --quiet
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
declare -A rss secs
read -r -a lengths <<< "${MINUTES:-10 60}"
for minutes in "${lengths[@]}"; do
  in="$tmp/walk-$minutes.mcap"
  "$bin" synth --motion walking --treadmill --duration $((minutes * 60)) --rate 100 -o "$in" >/dev/null
  /usr/bin/time -v "$bin" process "$in" -o "$tmp/out-$minutes.mcap" "$@" 2> "$tmp/time-$minutes.txt" >/dev/null
  rss[$minutes]=$(awk -F': ' '/Maximum resident set size/ {print $2}' "$tmp/time-$minutes.txt")
  secs[$minutes]=$(awk -F': ' '/Elapsed \(wall clock\)/ {print $2}' "$tmp/time-$minutes.txt")
  printf '%3d min: input %6.1f MB, peak RSS %7.1f MB, wall %s\n' "$minutes" \
    "$(echo "$(stat -c %s "$in") / 1048576" | bc -l)" "$(echo "${rss[$minutes]} / 1024" | bc -l)" "${secs[$minutes]}"
done
short=${lengths[0]}; long=${lengths[1]}
printf 'peak RSS %s min / %s min: %.2f×\n' "$long" "$short" "$(echo "${rss[$long]} / ${rss[$short]}" | bc -l)"
