#!/usr/bin/env bash
# CI step (issue 27, item 1): a plain `pip install pfields` — the built wheel in a fresh
# venv WITHOUT any OpenCV wheel — gives a working library and command line: every
# command's --help works, `pfields demo` runs (fields and fits; the pictures are skipped in
# one line naming pfields[opencv]), and a command that needs OpenCV says so in one line
# with exit status 2. Called from .ci/run; usage: .ci/no_opencv.sh [PYTHON]
# (PYTHON builds the wheel; default: python on PATH, which needs `build`).
set -euo pipefail
cd "$(dirname "$0")/.."
python=${1:-python}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$python" -m build --wheel --outdir "$work/dist" . > "$work/build.log" 2>&1 \
    || { cat "$work/build.log"; exit 1; }
"$python" -m venv "$work/venv"
venv_python="$work/venv/bin/python"
"$venv_python" -m pip install -q "$work"/dist/pfields-*.whl
pfields="$work/venv/bin/pfields"
cd "$work"
"$venv_python" - <<'PY'
import importlib.metadata as metadata
import importlib.util

wheels = [d.metadata["Name"] for d in metadata.distributions()]
assert not any(n.lower().startswith("opencv") for n in wheels), wheels
assert importlib.util.find_spec("cv2") is None, "cv2 is importable"
import pfields as pf

cam = pf.Pinhole.from_degrees(64, 48, vfov_deg=60, roll_deg=5, pitch_deg=10)
result = pf.calibrate(pf.perspective_field(cam))
assert result.success, result
print("library without OpenCV: fields and calibration ok")
PY
echo "== every command's --help without OpenCV"
"$pfields" --help > /dev/null
commands=$("$venv_python" -c "from pfields.cli import COMMANDS; print(' '.join(COMMANDS))")
for command in $commands; do
    "$pfields" "$command" --help > /dev/null || { echo "pfields $command --help failed"; exit 1; }
done
echo "== pfields demo without OpenCV"
"$pfields" demo --out demo --size 160x120 | tee demo.txt
grep -q 'pictures skipped: .*pip install "pfields\[opencv\]"' demo.txt
echo "== a command that needs OpenCV: one line, exit 2"
status=0
"$pfields" field --size 32x24 --picture f.png 2> err.txt > /dev/null || status=$?
cat err.txt
[ "$status" -eq 2 ] || { echo "exit status $status, not 2"; exit 1; }
[ "$(wc -l < err.txt)" -eq 1 ] || { echo "not one line"; exit 1; }
grep -q 'pip install "pfields\[opencv\]"' err.txt
echo "no_opencv: ok"
