"""Does a sweep's aggregate equal `drake-teleop valve`'s summary of the same trials?

    python scripts/compare_table2.py SWEEP_OUT VALVE_OUT

SWEEP_OUT holds ``aggregate.json`` and ``trials/*/summary.json`` (``drake-teleop sweep
studies/table2.yaml --out SWEEP_OUT``), VALVE_OUT holds ``summary.json`` (``drake-teleop
valve --trials 10 --seed 0 --out VALVE_OUT``). Compares every method's summary and every
trial's metrics to 1e-9, skipping wall-clock fields; prints what differs and exits 1 if
anything does, else prints the count of compared numbers and exits 0.
"""

import json
import sys
from pathlib import Path

from drake_teleop.sweep.results import compare_summaries


def main(argv=None) -> int:
    sweep_out, valve_out = (Path(p) for p in (argv or sys.argv[1:]))
    ref = json.loads((valve_out / "summary.json").read_text())
    agg = {r["method"]: r for r in json.loads((sweep_out / "aggregate.json").read_text())}
    diffs, count = [], 0

    def compare(a, b, path):
        nonlocal count
        d, n = compare_summaries(a, b, path)
        diffs.extend(d)
        count += n

    for method, summary in ref["methods"].items():
        compare(agg[method]["summary"], summary, f"{method}.summary")
    for folder in sorted((sweep_out / "trials").iterdir()):
        mine = json.loads((folder / "summary.json").read_text())["trial_metrics"]
        index = int(folder.name.split("-")[1])
        for method, trials in mine.items():
            compare(trials[0], ref["trial_metrics"][method][index], folder.name)
    for d in diffs:
        print(d)
    print(f"{count} values compared, {len(diffs)} differ")
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
