#!/usr/bin/env bash
# Set up ISM Lab in ./.venv (idempotent). With --test, also what the test suite needs:
# the test extras, the lint extra (ruff, mypy, pre-commit: .ci/run runs them), the peers
# extra (so the VMAS comparison is tested), the benchmarl extra (so BenchMARL's MAPPO is
# tested on our worlds), the wandb and mlflow extras (so --logger is tested with both,
# offline) and Debian's Chromium for the browser tests (Playwright drives it; no browser
# download). With --peers, the peer simulators for `ism-lab bench env --peer vmas`; with
# --benchmarl, BenchMARL, TorchRL and TensorDict for `ism-lab bench benchmarl` and
# ism_lab/integrations/.
#
# Torch: pinned to the CPU build 2.13.0 by default (it installs from local disk on our
# machines). GPU users: install your own torch into .venv first (or pass --keep-torch)
# and this script leaves it alone. The extras go in after torch, so that VMAS (which asks
# for any torch) never makes pip fetch PyPI's default CUDA build. The benchmarl extra
# pins torchvision 0.28.0, which asks for torch 2.13.0 exactly (pyproject.toml says why).
set -euo pipefail
cd "$(dirname "$0")/.."
with_tests=0; keep_torch=0; extras=()
for arg in "$@"; do
  case "$arg" in
    --test) with_tests=1; extras+=(test lint peers benchmarl wandb mlflow) ;;
    --peers) extras+=(peers) ;;
    --benchmarl) extras+=(benchmarl) ;;
    --keep-torch) keep_torch=1 ;;
    *) echo "setup.sh: unknown option $arg (use --test, --peers, --benchmarl, --keep-torch)" >&2; exit 2 ;;
  esac
done
py=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$py" -m venv .venv
pip=(.venv/bin/python -m pip install -q --disable-pip-version-check)
if [ "$keep_torch" = 0 ] && ! .venv/bin/python -c "import torch" 2>/dev/null; then
  "${pip[@]}" "torch==2.13.0"
fi
if [ ${#extras[@]} -gt 0 ]; then
  "${pip[@]}" -e ".[$(printf '%s\n' "${extras[@]}" | sort -u | paste -sd, -)]"
else
  "${pip[@]}" -e .
fi
if [ "$with_tests" = 1 ]; then
  if ! command -v chromium >/dev/null 2>&1; then
    if [ "$(id -u)" = 0 ]; then
      export DEBIAN_FRONTEND=noninteractive
      apt-get update -qq && apt-get install -y -qq chromium >/dev/null
    else
      sudo apt-get update -qq && sudo apt-get install -y -qq chromium >/dev/null
    fi
  fi
fi
echo "ISM Lab is set up in .venv ($(.venv/bin/python -c 'import torch; print("torch", torch.__version__)'))"
