#!/usr/bin/env bash
# Installs the real protocol peers the tests drive dgui with (stock clients and servers
# from PyPI), one venv per set so their pins cannot conflict:
#   target/py/fci5   panda-python (libfranka 0.9.2, FCI v5)
#   target/py/fr3    pylibfranka, franka-sim (FCI v10)
#   target/py/eyes   pupil-labs-realtime-api, tobiiglassesctrl
# Idempotent: a venv is rebuilt only when its requirement files change. Tests find the
# venvs through DGUI_PY (default target/py) and skip with a clear message when one is
# missing, so `cargo test` alone still runs; `./run.sh test` always installs them.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
root="${DGUI_PY:-$here/../target/py}"
mkdir -p "$root"
for set in fci5 fr3 eyes; do
  reqs=("$here/python/$set.txt")
  [[ -f "$here/python/$set-nodeps.txt" ]] && reqs+=("$here/python/$set-nodeps.txt")
  stamp="$(cat "${reqs[@]}" | sha256sum | cut -d' ' -f1)"
  venv="$root/$set"
  if [[ -f "$venv/.stamp" && "$(cat "$venv/.stamp")" == "$stamp" ]]; then
    continue
  fi
  echo "setup: python venv $set" >&2
  rm -rf "$venv"
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q --disable-pip-version-check -r "$here/python/$set.txt"
  if [[ -f "$here/python/$set-nodeps.txt" ]]; then
    "$venv/bin/pip" install -q --disable-pip-version-check --no-deps -r "$here/python/$set-nodeps.txt"
  fi
  echo "$stamp" >"$venv/.stamp"
done
