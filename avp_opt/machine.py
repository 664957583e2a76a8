"""The machine a figure was measured on: one description for the results document's header
(:func:`machine_info`), the timing experiment and the benchmarks (:func:`machine`)."""

from __future__ import annotations

import math
import os
import platform
from pathlib import Path
from typing import Any

__all__ = ["cpu_model", "machine", "machine_info"]


def cpu_model() -> str:
    """The CPU's model name from ``/proc/cpuinfo`` (``model name``, or ``Processor`` /
    ``Hardware`` on ARM), else ``platform.processor()``."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() in ("model name", "Processor", "Hardware") and value.strip():
                return value.strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def _version(module: str) -> str:
    try:
        mod = __import__(module)
    except ImportError:
        return "not installed"
    return str(getattr(mod, "__version__", "unknown"))


def _blas() -> str:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return "unknown (threadpoolctl missing)"
    import numpy  # noqa: F401  (loads its BLAS, so that threadpoolctl sees it)

    libs = [i for i in threadpool_info() if i.get("user_api") == "blas"]
    if not libs:
        return "none found"
    out = []
    for info in libs:
        name = str(info.get("internal_api", "blas"))
        if name == "openblas":
            name = "OpenBLAS"
        extra = [
            f"core type {info.get('architecture', 'unknown')}",
            f"threading layer {info.get('threading_layer', 'unknown')}",
            f"{info.get('num_threads', '?')} threads by default",
        ]
        out.append(f"{name} {info.get('version', '')} ({', '.join(extra)})")
    return "; ".join(out)


def machine_info() -> dict[str, str]:
    """The machine's description for the header, by field (CPU, cores, OS, Python, numpy,
    CasADi, BLAS)."""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    cores = f"{os.cpu_count()}" + (f" ({usable} usable by this process)" if usable else "")
    try:
        load = "load average {:.2f} / {:.2f} / {:.2f} at start".format(*os.getloadavg())
    except (OSError, AttributeError):
        load = "load average unknown"
    return {
        "CPU": cpu_model(),
        "cores": f"{cores}; {load}",
        "OS": platform.platform(),
        "Python": platform.python_version(),
        "numpy": _version("numpy"),
        "CasADi": _version("casadi"),
        "BLAS": _blas(),
    }


def machine() -> dict[str, Any]:
    """CPU model (:func:`cpu_model`), processor, CPU count and
    the 1-minute load average of the machine this runs on."""
    return {
        "cpu": cpu_model(),
        "platform": f"{platform.system()} {platform.machine()}",
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "load_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else math.nan,
    }
