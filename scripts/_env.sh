# Sourced by quickstart.sh and test.sh: create or reuse the project's virtual environment (.venv)
# and install what it needs. A second run reuses what the first installed.
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
PY="${PYTHON:-python3}"
# torch is pinned: an unpinned "torch" may resolve to a multi-GB CUDA build; 2.13.0 is the CPU
# build this machine has on disk. Override with TAGBERT_TORCH="torch==X" for a GPU cluster.
TORCH_SPEC="${TAGBERT_TORCH:-torch==2.13.0}"
# one stamp per set of extras, so quickstart.sh and test.sh do not reinstall after each other
STAMP=".venv/.tagbert-installed-${1//,/-}"
WANT="$(cat pyproject.toml setup.py scripts/_env.sh | sha256sum | cut -c1-16)-$TORCH_SPEC"

if [ ! -x .venv/bin/python ]; then
  echo "[tagbert] creating .venv with $($PY --version)"
  "$PY" -m venv .venv
fi
if [ "$(cat "$STAMP" 2>/dev/null)" != "$WANT" ]; then
  echo "[tagbert] installing dependencies into .venv (first run takes a few minutes)"
  .venv/bin/python -m pip install -q --upgrade pip
  .venv/bin/python -m pip install -q "$TORCH_SPEC"
  .venv/bin/python -m pip install -q -e ".[$1]"
  echo "$WANT" > "$STAMP"
else
  echo "[tagbert] reusing .venv"
fi
export PATH="$ROOT/.venv/bin:$PATH"
