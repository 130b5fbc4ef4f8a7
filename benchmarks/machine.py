"""The machine a benchmark ran on, for the tables it prints (CPU names are quoted with ratios)."""
from __future__ import annotations

import platform
import subprocess


def cpu_name() -> str:
    """`lscpu`'s model name, else what Python knows of the processor."""
    try:
        for line in subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout.splitlines():
            if line.startswith("Model name:"):
                return line.split(":", 1)[1].strip()
    except (OSError, subprocess.CalledProcessError):
        pass
    return platform.processor() or "unknown"
