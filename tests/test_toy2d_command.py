"""``drake-teleop toy2d``: writes the table, results, mappings and Fig. 4; never overwrites."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_contract import rotation_angle

from drake_teleop.cli.main import main
from drake_teleop.mappings import load_mapping
from drake_teleop.tasks.toy2d.plots import plot_fig4
from drake_teleop.tasks.toy2d.scene import toy_poses
from drake_teleop.tasks.toy2d.table import METHOD_LABELS, format_table, measure


@pytest.mark.slow
def test_toy2d_fast_run_writes_everything_and_refuses_to_overwrite(tmp_path, capsys):
    out = tmp_path / "run"
    assert (
        main(
            [
                "toy2d",
                "--fast",
                "--out",
                str(out),
                "--repeats",
                "20",
                "--coupling-layers",
                "4",
                "--hidden-units",
                "16",
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "| NN (Real NVP) | 1 |" in printed and "(1500)" in printed  # beside the paper's value
    results = json.loads((out / "results.json").read_text())
    rows = {r["method"]: r for r in results["rows"]}
    assert set(rows) == {"iterative", "nn"}
    for r in rows.values():
        assert r["ns"] == 1 and r["converged"]
        assert r["position_error_m"] <= 1e-3 and r["orientation_error_rad"] <= 0.025
        assert r["forward_ms"] > 0 and r["batch"]["forward_per_s"] > 0
    assert rows["nn"]["paper"]["train_s"] == 1.5e3
    png = (out / "fig4.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    # The saved mappings are the ones in the table: their errors on the scene, recomputed
    # here from forward(), are the table's and meet the tolerances.
    local, remote, _ = toy_poses(1)
    for method, r in rows.items():
        m = load_mapping(out / f"{method}_ns1.npz")
        p2, q2 = m.forward(local.positions, local.quaternions)
        ep = np.linalg.norm(p2 - remote.positions, axis=1).mean()
        eq = rotation_angle(q2, remote.quaternions).mean()
        assert ep <= 1e-3 and eq <= 0.025, method
        assert r["position_error_m"] == pytest.approx(ep, rel=1e-6), method
        assert r["orientation_error_rad"] == pytest.approx(eq, rel=1e-6, abs=1e-9), method
    before = (out / "results.json").read_bytes()
    capsys.readouterr()
    assert main(["toy2d", "--fast", "--out", str(out)]) == 2
    assert "not empty" in capsys.readouterr().err
    assert (out / "results.json").read_bytes() == before


@pytest.mark.parametrize(
    "args, match",
    [
        (["--ns", "0"], "--ns"),
        (["--max-seconds", "0"], "--max-seconds"),
        (["--coupling-layers", "0"], "--coupling-layers"),
    ],
)
def test_toy2d_rejects_bad_options_before_work(tmp_path, capsys, args, match):
    out = tmp_path / "never"
    assert main(["toy2d", "--out", str(out), *args]) == 2
    assert match in capsys.readouterr().err
    assert not out.exists()


def test_the_table_row_and_figure_of_the_iterative_fit(tmp_path):
    """What the command does per method, for the quick one alone (the NN trains in the
    slow test above)."""
    row, m = measure("iterative", 1, repeats=20)
    assert (row.method, row.ns, row.n_points) == ("iterative", 1, 5) and row.converged
    assert row.position_error_m <= 1e-3 and row.orientation_error_rad <= 0.025
    assert row.forward_ms > 0 and row.batch["forward_per_s"] > 0
    assert row.to_dict()["paper"]["forward_ms"] > 0  # the paper's value beside ours
    assert "| Iterative | 1 |" in format_table([row])
    png = plot_fig4({1: {"iterative": m}}, tmp_path / "fig4.png", labels=METHOD_LABELS)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(FileExistsError):
        plot_fig4({1: {"iterative": m}}, png)
