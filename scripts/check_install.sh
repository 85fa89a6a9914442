#!/usr/bin/env bash
# A plain (non-editable) install, checked as a new user meets it.
#
#   scripts/check_install.sh latest|next|lock VENV
#
# Builds the wheel, installs it into the fresh venv VENV (removed afterwards) with the newest releases that
# pyproject.toml's ranges allow (latest), the newest releases on the registry with every upper bound lifted (next:
# scripts/ranges.py lifted), or the locked versions (lock), checks that nothing generic landed in
# site-packages, runs `mobman list`, `mobman check` and a short `mobman run paper` from a folder outside the
# checkout, and runs the fast test suite against that install. Both modes install the robots extra (TIAGo) and the
# gym extra (Gymnasium: its tests are part of the suite).
set -euo pipefail
mode=${1:?usage: check_install.sh latest|next|lock VENV}
venv=${2:?usage: check_install.sh latest|next|lock VENV}
repo=$(cd "$(dirname "$0")/.." && pwd)
py=${PY:-python3}
work=$(mktemp -d)
trap 'rm -rf "$venv" "$work"' EXIT

"$py" -m venv "$venv"
"$venv/bin/pip" install --quiet --upgrade pip
"$venv/bin/pip" wheel --quiet --no-deps -w "$work/dist" "$repo"
rm -rf "$repo/build"  # setuptools' in-tree build folder
wheel=$(ls "$work"/dist/*.whl)
case "$mode" in
  latest) "$venv/bin/pip" install --quiet --upgrade "$wheel[dev,robots,gym]" ;;
  next)
    "$venv/bin/pip" install --quiet packaging
    "$venv/bin/python" "$repo/scripts/ranges.py" lifted "$repo/pyproject.toml" > "$work/lifted.txt"
    echo "the ranges with their upper bounds lifted:"; sed 's/^/  /' "$work/lifted.txt"
    "$venv/bin/pip" install --quiet --no-deps "$wheel"
    "$venv/bin/pip" install --quiet --upgrade -r "$work/lifted.txt" ;;
  lock)
    "$venv/bin/pip" install --quiet --require-hashes -r "$repo/requirements.lock"
    "$venv/bin/pip" install --quiet --no-deps "$wheel" ;;
  *) echo "check_install.sh: unknown mode '$mode' (latest, next or lock)" >&2; exit 2 ;;
esac
echo "installed ($mode):"
"$venv/bin/pip" list --format=freeze | grep -iE '^(mujoco|pin|rerun-sdk|numpy|numba|matplotlib|distributed|pyarrow|tomli.w)=='

site=$("$venv/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["purelib"])')
for bare in controllers models scenarios; do
  if [ -e "$site/$bare" ]; then
    echo "check_install.sh: a bare top-level '$bare' was installed into site-packages" >&2
    exit 1
  fi
done

mkdir "$work/user" && cd "$work/user"
"$venv/bin/mobman" list
"$venv/bin/mobman" check --states 3
"$venv/bin/mobman" check --robot tiago --states 3
"$venv/bin/mobman" run paper --duration 0.2 --out run
test -s run/metrics.json && test -s run/recording.rrd
if [ -e MUJOCO_LOG.TXT ]; then echo "check_install.sh: MUJOCO_LOG.TXT left in the user's folder" >&2; exit 1; fi

cd "$repo"
"$venv/bin/pytest" -q -n "${WORKERS:-2}" --dist loadgroup -m 'not slow' -p no:cacheprovider
