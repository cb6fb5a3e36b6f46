"""The benchmark command runs end to end and reports what it claims."""

import pytest

from drake_teleop.cli import bench
from drake_teleop.cli import main as cli


@pytest.mark.slow
def test_bench_prints_table_and_paper_figures(capsys):
    rc = bench.main(["--ns", "1", "2", "--repeats", "5", "--train-repeats", "1", "--markdown"])
    out = capsys.readouterr().out
    assert rc == 0
    assert "load average" in out and "first calls" in out
    rows = [line for line in out.splitlines() if line.startswith("| 1 |")]
    assert len(rows) == 1
    cells = [c.strip() for c in rows[0].strip("|").split("|")]
    assert cells[1] == "5" and cells[6] == "yes"  # 5 objects x N_s = 1 points
    # "converged" is printed beside errors that meet the paper's tolerances.
    assert float(cells[4]) <= 1e-3 and float(cells[5]) <= 0.025
    assert cells[2].endswith("[0.051]") and cells[7].endswith("[0.44]")
    assert any(line.startswith("| 2 | 10 |") for line in out.splitlines())
    assert "N_s=1: " in out


def test_bench_is_a_cli_subcommand(capsys):
    assert cli.main(["bench", "--ns", "1", "--repeats", "3", "--train-repeats", "1"]) == 0
    assert "Iterative mapping" in capsys.readouterr().out


def test_bench_rejects_bad_options(capsys):
    assert bench.main(["--ns", "0"]) == 2
    assert "--ns" in capsys.readouterr().err
