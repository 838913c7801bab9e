#!/usr/bin/env bash
# Runs every fuzz target for a bounded time on a copy of its seed corpus, when a nightly
# toolchain is installed (libFuzzer's coverage instrumentation needs it); otherwise says so
# and does nothing. Used by `./run.sh test`. A crash fails the run and leaves the input in
# $out/crash-*.
#   fuzz/run-bounded.sh [seconds per target, default 20]
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
secs="${1:-20}"
if ! rustup toolchain list 2>/dev/null | grep -q '^nightly'; then
  echo "fuzz: no nightly toolchain; skipping the bounded fuzz runs (the same properties run as proptests)"
  exit 0
fi
# What cargo-fuzz passes to rustc, without needing cargo-fuzz itself.
export RUSTFLAGS="--cfg fuzzing -Cpasses=sancov-module -Cllvm-args=-sanitizer-coverage-level=4 \
-Cllvm-args=-sanitizer-coverage-inline-8bit-counters -Cllvm-args=-sanitizer-coverage-pc-table \
-Cllvm-args=-sanitizer-coverage-trace-compares -Cdebug-assertions -Coverflow-checks"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR_FUZZ:-target-fuzz}"
# An explicit --target keeps the instrumentation off build scripts (as cargo-fuzz does).
host="$(rustc +nightly -vV | sed -n 's/^host: //p')"
cargo +nightly build --release --quiet --bins --target "$host"
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
for t in datagram mpegts rtp fci_decode control csv_layout; do
  corpus="$out/corpus-$t"
  mkdir -p "$corpus"
  [[ -d "seeds/$t" ]] && cp -r "seeds/$t/." "$corpus/"
  echo "fuzz: $t for ${secs}s"
  if ! "$CARGO_TARGET_DIR/$host/release/$t" -max_total_time="$secs" -rss_limit_mb=2048 \
      -print_final_stats=1 -artifact_prefix="$out/" "$corpus" >"$out/$t.log" 2>&1; then
    tail -40 "$out/$t.log" >&2
    echo "fuzz: $t FAILED; crashing input kept in $(ls "$out"/crash-* 2>/dev/null | head -1)" >&2
    cp "$out"/crash-* . 2>/dev/null || true
    exit 1
  fi
  grep -E 'stat::number_of_executed_units|stat::new_units_added' "$out/$t.log" | tr '\n' ' '
  echo
done
