"""``drake-teleop toy2d``: the 2D toy example (paper Section VI, Table I and Fig. 4)."""

from __future__ import annotations

import argparse
from pathlib import Path

from drake_teleop.cli.options.output import prepare_out_dir
from drake_teleop.cli.options.values import (
    add_no_limits_argument,
    non_negative_int,
    positive_float,
    positive_int,
)
from drake_teleop.common import interrupt
from drake_teleop.common.errors import (
    EXIT_INTERRUPTED,
    EXIT_OK,
)
from drake_teleop.common.io import write_json_atomic, write_text_atomic
from drake_teleop.common.manifest import Manifest
from drake_teleop.common.plan import announce, check_plan
from drake_teleop.tasks.toy2d.plots import plot_fig4
from drake_teleop.tasks.toy2d.table import (
    METHOD_LABELS,
    format_table,
    measure,
    toy_plans,
    warm_up,
)

METHODS = ("iterative", "nn")

EPILOG = (
    "Writes manifest.json too. exit status: 0 every fit finished; 2 bad input (one line "
    "names the option; nothing ran); 130 interrupted by Ctrl-C or SIGTERM (the finished "
    'fits are kept as files, results.json says "complete": false; a second Ctrl-C exits '
    "at once)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--ns",
        type=positive_int,
        nargs="+",
        default=[1, 10, 100],
        help="points per object, N_s (default: 1 10 100)",
    )
    parser.add_argument(
        "--methods",
        nargs="+",
        choices=METHODS,
        default=list(METHODS),
        help="mappings to fit (default: both)",
    )
    parser.add_argument(
        "--out", type=Path, default=None, help="output folder (default: a fresh folder under runs/)"
    )
    parser.add_argument(
        "--force", action="store_true", help="allow writing into an existing non-empty --out folder"
    )
    parser.add_argument(
        "--max-seconds",
        type=positive_float,
        default=120.0,
        help="training budget of the NN mapping per N_s (default: 120)",
    )
    parser.add_argument(
        "--repeats",
        type=positive_int,
        default=1000,
        help="single-pose calls per timing (median; default: 1000)",
    )
    parser.add_argument(
        "--seed", type=non_negative_int, default=0, help="NN training seed (default: 0)"
    )
    parser.add_argument(
        "--coupling-layers",
        type=positive_int,
        default=8,
        help="NN coupling layers K (default: 8; the paper's is 4, which fits as "
        "fast but bends the grid more, see BENCHMARKS.md)",
    )
    parser.add_argument(
        "--hidden-units",
        type=positive_int,
        default=16,
        help="hidden units of each coupling MLP (default: 16)",
    )
    parser.add_argument(
        "--fast", action="store_true", help="quick check: N_s = 1 only, 100 timing repeats"
    )
    parser.add_argument("--progress", action="store_true", help="show training progress bars")
    add_no_limits_argument(parser)


def run(args: argparse.Namespace) -> int:
    ns_list = [1] if args.fast else list(dict.fromkeys(args.ns))
    repeats = min(args.repeats, 100) if args.fast else args.repeats
    flow_options = {"coupling_layers": args.coupling_layers, "hidden_units": args.hidden_units}
    # Before anything is sampled, allocated or written: --ns and --repeats size arrays.
    checks, plan = toy_plans(ns_list, args.methods, repeats, nn_seconds=args.max_seconds)
    for check in checks:
        check_plan(check, no_limits=args.no_limits)
    out = prepare_out_dir(args.out, args.force, command="toy2d")
    announce(plan)

    import warnings

    settings = {
        "ns": ns_list,
        "methods": args.methods,
        "max_seconds": args.max_seconds,
        "repeats": repeats,
        "seed": args.seed,
        "flow_options": flow_options,
    }
    manifest = Manifest(out, "toy2d", args)
    manifest.record(config=settings, seeds={"nn_training": args.seed})
    rows, mappings = [], {}
    status = "crashed"
    try:
        with interrupt.graceful_signals("toy2d"):
            warm_up(args.methods)
            for ns in ns_list:
                for method in args.methods:
                    if interrupt.requested():
                        break
                    print(
                        f"fitting {METHOD_LABELS[method]} mapping, N_s = {ns} ({5 * ns} points)"
                        " ...",
                        flush=True,
                    )
                    with warnings.catch_warnings(record=True) as caught:
                        warnings.simplefilter("always")
                        row, m = measure(
                            method,
                            ns,
                            max_seconds=args.max_seconds,
                            seed=args.seed,
                            repeats=repeats,
                            progress=args.progress,
                            # A stop request ends the training (KeyboardInterrupt inside it).
                            flow_options={
                                **flow_options,
                                "callback": interrupt.raise_if_requested,
                            }
                            if method == "nn"
                            else flow_options,
                        )
                    if interrupt.requested():
                        print(f"  stopped: the {method} N_s = {ns} fit is not kept", flush=True)
                        break
                    for w in caught:
                        print(f"  warning: {w.message}", flush=True)
                    print(
                        f"  trained in {row.train_s:.3g} s: position error "
                        f"{row.position_error_m * 1e3:.3f} mm, orientation error "
                        f"{row.orientation_error_rad:.4f} rad, converged={row.converged}",
                        flush=True,
                    )
                    rows.append(row)
                    mappings.setdefault(ns, {})[method] = m
                    # Saved at once: an interrupted run keeps every finished fit.
                    m.save(out / f"{method}_ns{ns}.npz", overwrite=args.force)
            stopped = interrupt.requested()
            complete = not stopped
            table = format_table(rows) if rows else "(no finished fits)"
            print()
            print(table)
            write_text_atomic(out / "table1.md", table + "\n")
            write_json_atomic(
                out / "results.json",
                {"complete": complete, "rows": [r.to_dict() for r in rows], "settings": settings},
            )
            # Fig. 4 has a column per N_s with every method: only the finished columns.
            full = {ns: ms for ns, ms in mappings.items() if len(ms) == len(args.methods)}
            fig = None
            if full:
                fig = plot_fig4(full, out / "fig4.png", labels=METHOD_LABELS, overwrite=args.force)
        status = "interrupted" if stopped else "complete"
    finally:
        manifest.finish(status)
    wrote = ", ".join(str(p) for p in (out / "results.json", out / "table1.md", fig) if p)
    print(f"\nwrote {wrote}")
    return EXIT_INTERRUPTED if stopped else EXIT_OK
