"""The machine a run's timings come from, as its summaries state it."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path

__all__ = ["cpu_model", "machine_summary"]


def cpu_model() -> str:
    """The CPU's model name as ``lscpu`` gives it (``/proc/cpuinfo``), else Python's."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def machine_summary(process_layout: str) -> dict:
    """Where a run's real-time factors come from: the CPU, its load, and the process
    layout (``"one process"``, or each side in its own)."""
    return {
        "python": sys.version.split()[0],
        "platform": platform.platform(),
        "cpu_model": cpu_model(),
        "cpus": os.cpu_count(),
        "load_avg_1min": os.getloadavg()[0],
        "process_layout": process_layout,
    }
