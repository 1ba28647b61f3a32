#!/usr/bin/env bash
# Install aomj against each end of its dependency ranges and run the tests there.
#
#   scripts/check_ranges.sh [oldest|newest|both] [pytest arguments...]
#
# For each end, makes a fresh virtual environment in .venv-<end>/ (a fresh one: downgrading
# mujoco in place mixes files), installs aomj with its test extras under
# constraints/<end>.txt (pip install -c), prints the versions it got, and runs pytest with the
# given arguments (default: the whole suite, stopping at the first failure). Exits non-zero if
# any end fails to install or to pass.
set -u
cd "$(dirname "$0")/.."
which=${1:-both}
shift || true
args=("$@")
[ ${#args[@]} -eq 0 ] && args=(-q -x -p no:cacheprovider)
case "$which" in
  both) ends=(oldest newest) ;;
  oldest|newest) ends=("$which") ;;
  *) echo "usage: $0 [oldest|newest|both] [pytest arguments...]" >&2; exit 2 ;;
esac
python=${PYTHON:-python3}
status=0
for end in "${ends[@]}"; do
  venv=".venv-$end"
  echo "== $end: $venv (constraints/$end.txt)"
  rm -rf "$venv"
  "$python" -m venv "$venv" || { status=1; continue; }
  if ! "$venv/bin/python" -m pip install -q -c "constraints/$end.txt" -e ".[test]"; then
    echo "== $end: install FAILED" >&2
    status=1
    continue
  fi
  "$venv/bin/python" -m pip list 2>/dev/null | grep -E -i '^(mujoco|numpy|scipy|threadpoolctl|rerun-sdk|pytest|hypothesis|matplotlib|dask|distributed|mypy) '
  if RERUN_ANALYTICS=0 "$venv/bin/python" -m pytest "${args[@]}"; then
    echo "== $end: passed"
  else
    echo "== $end: FAILED" >&2
    status=1
  fi
done
exit $status
