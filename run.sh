#!/usr/bin/env bash
# The two commands of the README:
#   ./run.sh sim   [dgui sim options]   the main job: a simulated YCB pick-and-place session
#   ./run.sh test                       everything CI checks: fmt, clippy, core isolation, tests
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
bash setup/install-deps.sh
[[ -x "$HOME/.cargo/bin/cargo" ]] && export PATH="$HOME/.cargo/bin:$PATH"

cmd="${1:-}"
shift || true
case "$cmd" in
  sim)
    cargo build --release --quiet
    exec ./target/release/dgui sim "$@"
    ;;
  test)
    bash setup/install-python.sh
    echo "== cargo fmt --check"
    cargo fmt --all -- --check
    echo "== cargo clippy"
    cargo clippy --workspace --all-targets --quiet -- -D warnings
    echo "== the real-time core, the wire formats and the interface model must not depend on tokio or opencv"
    for core in dgui-rt dgui-wire dgui-interface; do
      if cargo tree -p "$core" -e normal --prefix none | grep -E '^(tokio|opencv)( |$)'; then
        echo "error: $core depends on tokio/opencv" >&2
        exit 1
      fi
    done
    echo "== layers: every import goes down the stack, no cycles between folders"
    python3 tools/check-layers.py src
    echo "== one clock: src/ reads time only through dgui_rt::time"
    python3 tools/check-time.py src
    echo "== tests"
    cargo test --workspace --no-fail-fast
    echo "== fuzz: every target for a bounded time (when a nightly toolchain is present)"
    bash fuzz/run-bounded.sh 15
    ;;
  *)
    echo "usage: ./run.sh sim [options] | ./run.sh test" >&2
    exit 2
    ;;
esac
