"""Commands that generate reports write into their output folder, never the working directory."""

from __future__ import annotations

import drake_teleop.studies.reliability as reliability
import drake_teleop.tasks.valve.fits as fits
from drake_teleop.cli import main as cli


def _fake_valve_row(scene, trial, mapping, info, row) -> dict:
    return {
        "label": row["label"],
        "group": row["group"],
        "delay_ms": row.get("delay_ms", 0),
        "feedback": row["feedback"].mode,
        "done": True,
        "turned": True,
        "valve_deg": 89.5,
        "duration_s": 15.75,
        "force_mean_n": 1.39,
        "force_max_n": 4.56,
        "force_oscillation_n": 0.18,
        "tracking_error_m": 0.0026,
        "mapped_error_m": 0.0028,
        "mapped_error_max_m": 0.0082,
        "channels": {},
        "outage_drift_m": 6e-5,
    }


def _fake_startup_run(mode: str, duration: float = 4.0) -> dict:
    return {
        "mode": mode,
        "peak_reference_speed_mps": 0.1,
        "speed_limit_mps": None,
        "peak_remote_speed_mps": 0.14,
        "max_torque_ratio": 0.26,
        "final_distance_m": 0.0,
    }


def test_reliability_writes_its_report_into_out_only(tmp_path, monkeypatch, capsys):
    """The study's trials are stood in for (they take minutes); what is under test is where
    ``drake-teleop reliability`` puts ``RELIABILITY.md``, the figure and the results."""
    monkeypatch.setattr(reliability, "_valve_row", _fake_valve_row)
    monkeypatch.setattr(reliability, "startup_run", _fake_startup_run)
    monkeypatch.setattr(fits, "fit_mapping", lambda method, scene, **kw: (None, {}))
    cwd, out = tmp_path / "cwd", tmp_path / "out"
    cwd.mkdir()
    monkeypatch.chdir(cwd)
    assert cli.main(["reliability", "--quick", "--out", str(out)]) == 0
    written = {p.name for p in out.iterdir()}
    assert {"RELIABILITY.md", "reliability_force.png", "results.json"} <= written
    assert list(cwd.iterdir()) == []
    report = (out / "RELIABILITY.md").read_text()
    assert "![operator force vs delay](reliability_force.png)" in report
    assert str(out / "RELIABILITY.md") in capsys.readouterr().out
