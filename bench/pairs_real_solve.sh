#!/usr/bin/env bash
# Alternate the OpenCV-only reference and `exocal solve` on one capture, N pairs; per-pair wall ratios.
#   bash bench/pairs_real_solve.sh CAPTURE [N]      (from the repository root; the venv in .venv)
# CAPTURE: a capture folder, e.g. from `exocal import industrial-calibration ../shared/realdata/... --out CAPTURE`.
set -euo pipefail
cap=$1; n=${2:-15}
py=${PYTHON:-.venv/bin/python}
out=$(mktemp -d); trap 'rm -rf "$out"' EXIT
"$py" -m compileall -q exocal >/dev/null  # byte code as an install has it (see bench_speed)
for _ in $(seq "$n"); do
  rm -rf "$out/ref" "$out/exocal"
  PYTHONPATH=$PWD /usr/bin/time -o "$out/t_ref" -f "%e %U %S" "$py" bench/opencv_reference.py "$cap" "$out/ref" >/dev/null 2>&1
  PYTHONPATH=$PWD /usr/bin/time -o "$out/t_ex" -f "%e %U %S" "$py" -c "from exocal.cli.app import main; main()" \
    solve "$cap" --out "$out/exocal" >/dev/null 2>&1
  echo "$(cat "$out/t_ref") $(cat "$out/t_ex")" >> "$out/pairs.txt"
done
"$py" - "$out/pairs.txt" <<'PY'
import statistics as s, sys
rows = [tuple(map(float, line.split())) for line in open(sys.argv[1])]
ref, ex = [r[0] for r in rows], [r[3] for r in rows]
print("reference wall [s]:", " ".join(f"{v:.2f}" for v in ref))
print("exocal wall [s]:   ", " ".join(f"{v:.2f}" for v in ex))
print(f"median reference {s.median(ref):.3f} s, exocal {s.median(ex):.3f} s; median pair ratio "
      f"{s.median(e / r for r, e in zip(ref, ex)):.3f}; exocal <= reference in {sum(e <= r for r, e in zip(ref, ex))} of {len(rows)}")
print(f"median CPU: reference {s.median(r[1] + r[2] for r in rows):.2f} s, exocal {s.median(r[4] + r[5] for r in rows):.2f} s")
PY
