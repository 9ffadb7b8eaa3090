#!/usr/bin/env bash
# Sets up the peer benchmarks (tools/bench/run.py): a virtual environment with the pinned
# peers in tools/bench/.venv (git-ignored) and the release build of the grovemap binary.
# Then: tools/bench/.venv/bin/python tools/bench/run.py
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
python3 -m venv "$here/.venv"
"$here/.venv/bin/pip" install --quiet --upgrade pip
"$here/.venv/bin/pip" install --quiet -r "$here/requirements.txt"
(cd "$root" && cargo build --release -p grovemap-cli)
echo "ready: $here/.venv/bin/python $here/run.py"
