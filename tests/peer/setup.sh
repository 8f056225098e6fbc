#!/usr/bin/env bash
# Creates the venv of the independent-peer tests (Python `canopen` + `python-can` +
# `pyserial`, pinned) under target/peer-venv, and prints its python's path on the last
# line (absolute). Idempotent: an existing venv with the right versions is kept.
# Exit 0 with the path, or exit 3 with one line saying why not (no python3, no venv
# module, pip cannot reach the registry) — the Rust test then skips, saying so.
set -euo pipefail
cd "$(dirname "$0")/../.."
VENV="${HAPBRAKE_PEER_VENV:-$(pwd)/target/peer-venv}"
# the interpreter that makes the venv (HAPBRAKE_PEER_PYTHON3=none-such shows the skip path)
PYTHON3="${HAPBRAKE_PEER_PYTHON3:-python3}"
REQ="tests/peer/requirements.txt"
PY="$VENV/bin/python"
if [ -x "$PY" ] && "$PY" - "$REQ" <<'PYEOF' 2>/dev/null
import sys
from importlib.metadata import version
for line in open(sys.argv[1]):
    line = line.split("#")[0].strip()
    if not line:
        continue
    name, want = line.split("==")
    if version(name) != want:
        sys.exit(1)
PYEOF
then
    echo "$PY"
    exit 0
fi
command -v "$PYTHON3" >/dev/null || { echo "SKIP: $PYTHON3 not found"; exit 3; }
"$PYTHON3" -m venv "$VENV" >/dev/null 2>&1 || { echo "SKIP: $PYTHON3 -m venv failed (install python3-venv)"; exit 3; }
"$PY" -m pip install --disable-pip-version-check -q -r "$REQ" >"$VENV.pip.log" 2>&1 \
    || { echo "SKIP: pip install -r $REQ failed (no network?), see $VENV.pip.log"; exit 3; }
echo "$PY"
