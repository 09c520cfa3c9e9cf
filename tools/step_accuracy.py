#!/usr/bin/env python3
"""Issue 18: is a changed plant step an equal or better approximation?

Compares the timeseries.csv of runs of one scenario against a reference run at half the plant
step (docs/benchmarks.md, "Third round"). For each run and each column it prints the RMS and the
largest absolute difference to the reference over all rows, and, per run, the RMS over the
columns of (difference / RMS of the reference column).

    python3 tools/step_accuracy.py REF.csv RUN.csv [RUN.csv ...]

Standard library only. The files must have the same header and the same rows (control ticks).
"""
import csv
import math
import sys

COLUMNS = ["x", "y", "psi", "phi", "theta", "z", "u", "v", "r", "tension", "crane_fx", "crane_fy",
           "wave1_fx", "wind_fy", "thr_fx", "thr_fy", "est_x", "est_y", "est_crane_fx"]


def read(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    head, body = rows[0], rows[1:]
    cols = {}
    for name in COLUMNS:
        if name not in head:
            sys.exit(f"{path}: no column {name!r}")
        i = head.index(name)
        try:
            cols[name] = [float(r[i]) for r in body]
        except (ValueError, IndexError) as e:
            sys.exit(f"{path}: column {name!r}: {e}")
    return cols


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    ref = read(sys.argv[1])
    n = len(ref["x"])
    print(f"reference {sys.argv[1]} ({n} rows)")
    print("| column | RMS of reference | " + " | ".join(f"{p}: RMS / max of difference" for p in sys.argv[2:]) + " |")
    print("|---|---|" + "---|" * (len(sys.argv) - 2))
    runs = [read(p) for p in sys.argv[2:]]
    for run, path in zip(runs, sys.argv[2:]):
        if len(run["x"]) != n:
            sys.exit(f"{path}: {len(run['x'])} rows, the reference has {n}")
    scores = [0.0] * len(runs)
    for name in COLUMNS:
        r = ref[name]
        rms_ref = math.sqrt(sum(v * v for v in r) / n)
        cells = []
        for k, run in enumerate(runs):
            d = [a - b for a, b in zip(run[name], r)]
            rms = math.sqrt(sum(v * v for v in d) / n)
            cells.append(f"{rms:.3e} / {max(abs(v) for v in d):.3e}")
            if rms_ref > 0:
                scores[k] += (rms / rms_ref) ** 2
        print(f"| {name} | {rms_ref:.4g} | " + " | ".join(cells) + " |")
    for s, path in zip(scores, sys.argv[2:]):
        print(f"{path}: RMS over the columns of (difference / reference RMS) = {math.sqrt(s / len(COLUMNS)):.3e}")


if __name__ == "__main__":
    main()
