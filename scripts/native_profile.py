"""Where a trial's simulation time goes, C++ included (BENCHMARKS.md).

    pip install py-spy
    OMP_NUM_THREADS=1 python scripts/native_profile.py METHOD [--seconds 12] [--raw FILE]

Samples ``scripts/rtf_trial.py METHOD --t-max SECONDS`` with ``py-spy record --native``
(Python and C++ frames in one stack; written to ``--raw``, default a temporary file) and
sorts every sample taken inside ``Simulator.AdvanceTo`` into:

* the MultibodyPlants' own C++ step (contact solver, geometry queries, dynamics), where
  no Python frame lies below the plant's step;
* each Python system, by the file of its outermost callback: everything below it, its
  pydrake calls and the upstream systems its ``Eval`` pulls, counts for it;
* the rest of Drake's C++: the framework (events, caches, dependency tracking) and its
  C++ systems (holds, multiplexers, gains, loggers).

``--raw FILE`` with an existing FILE only summarizes it. The plant and framework shares
bound the real-time factor that removing every Python callback could reach:
``rtf / (plant + framework)``. Prints a table.
"""

import argparse
import collections
import os
import shutil
import subprocess
import sys
import tempfile

_HERE = os.path.dirname(os.path.abspath(__file__))


def classify(stack: list[str]) -> str | None:
    """The category of one sampled stack (outermost frame first), ``None`` outside
    ``AdvanceTo``."""
    at = next((i for i, f in enumerate(stack) if "Simulator<double>::AdvanceTo" in f), None)
    if at is None:
        return None
    below = stack[at + 1 :]
    for f in below:
        if "(drake_teleop/" in f:
            path = f.split("(drake_teleop/", 1)[1].split(":", 1)[0]
            return "python: " + path
    if any("MultibodyPlant<double>::CalcStepUnrestricted" in f for f in below):
        return "plant step (C++)"
    return "Drake framework and C++ systems"


def summarize(raw_path: str) -> tuple[collections.Counter, int]:
    """Samples per category in py-spy's raw (collapsed) output, and their total."""
    counts: collections.Counter = collections.Counter()
    with open(raw_path) as f:
        for line in f:
            stack, _, n = line.rstrip("\n").rpartition(" ")
            if not n.isdigit():
                continue
            kind = classify(stack.split(";"))
            if kind is not None:
                counts[kind] += int(n)
    return counts, sum(counts.values())


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("method", choices=["iterative", "nn", "direct"])
    ap.add_argument("--seconds", type=float, default=12.0, help="simulated seconds")
    ap.add_argument("--raw", help="py-spy raw output (summarized only if it exists)")
    args = ap.parse_args(argv)
    if not args.seconds > 0:
        ap.error(f"--seconds must be > 0, got {args.seconds}")
    raw = args.raw or os.path.join(tempfile.mkdtemp(), f"{args.method}.txt")
    if not os.path.exists(raw):
        spy = shutil.which("py-spy")
        if spy is None:
            ap.error("py-spy not found on PATH: pip install py-spy")
        cmd = [spy, "record", "--native", "-r", "250", "-f", "raw", "-o", raw, "--"]
        cmd += [sys.executable, os.path.join(_HERE, "rtf_trial.py"), args.method]
        cmd += ["--t-max", str(args.seconds)]
        subprocess.run(cmd, check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    counts, total = summarize(raw)
    if total == 0:
        sys.exit(f"error: no samples inside Simulator.AdvanceTo in {raw}")
    print(f"{args.method}: {total} samples inside AdvanceTo ({raw})")
    python = sum(v for k, v in counts.items() if k.startswith("python"))
    for kind, n in counts.most_common():
        print(f"  {100 * n / total:5.1f} %  {kind}")
    print(f"  {100 * python / total:5.1f} %  all Python systems")
    floor = counts["plant step (C++)"] + counts["Drake framework and C++ systems"]
    print(f"  real-time factor with no Python per step: <= rtf x {total / floor:.2f}")


if __name__ == "__main__":
    main()
