"""Does a sweep's aggregate equal `drake-teleop valve`'s summary of the same trials?

    python scripts/compare_table2.py SWEEP_OUT VALVE_OUT

SWEEP_OUT holds ``aggregate.json`` and ``trials/*/summary.json`` (``drake-teleop sweep
studies/table2.yaml --out SWEEP_OUT``), VALVE_OUT holds ``summary.json`` (``drake-teleop
valve --trials 10 --seed 0 --out VALVE_OUT``). Compares every method's summary and every
trial's metrics to 1e-9, skipping wall-clock fields; prints what differs and exits 1 if
anything does, else prints the count of compared numbers and exits 0.
"""

import json
import math
import sys
from pathlib import Path

#: Wall-clock fields (they differ between any two runs), as tests/test_sweep.py skips them.
CLOCK = ("wall", "real_time", "cpu", "eval_ms", "fit_wall", "train_time")


def compare(a, b, path: str, diffs: list, count: list) -> None:
    if any(c in path for c in CLOCK):
        return
    if isinstance(a, dict) and isinstance(b, dict):
        if set(a) != set(b):
            diffs.append(f"{path}: keys {sorted(set(a) ^ set(b))}")
        for k in set(a) & set(b):
            compare(a[k], b[k], f"{path}.{k}", diffs, count)
    elif isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            diffs.append(f"{path}: lengths {len(a)} != {len(b)}")
        for i, (x, y) in enumerate(zip(a, b, strict=False)):
            compare(x, y, f"{path}[{i}]", diffs, count)
    elif isinstance(a, float) and isinstance(b, float):
        count[0] += 1
        if not (math.isclose(a, b, rel_tol=0, abs_tol=1e-9) or (a != a and b != b)):
            diffs.append(f"{path}: {a!r} != {b!r}")
    else:
        count[0] += 1
        if a != b:
            diffs.append(f"{path}: {a!r} != {b!r}")


def main(argv=None) -> int:
    sweep_out, valve_out = (Path(p) for p in (argv or sys.argv[1:]))
    ref = json.loads((valve_out / "summary.json").read_text())
    agg = {r["method"]: r for r in json.loads((sweep_out / "aggregate.json").read_text())}
    diffs, count = [], [0]
    for method, summary in ref["methods"].items():
        compare(agg[method]["summary"], summary, f"{method}.summary", diffs, count)
    for folder in sorted((sweep_out / "trials").iterdir()):
        mine = json.loads((folder / "summary.json").read_text())["trial_metrics"]
        for method, trials in mine.items():
            index = int(folder.name.split("-")[1])
            compare(trials[0], ref["trial_metrics"][method][index], folder.name, diffs, count)
    for d in diffs:
        print(d)
    print(f"{count[0]} values compared, {len(diffs)} differ")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
