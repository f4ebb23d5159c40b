"""The machine-and-versions stamp every committed benchmark result carries."""

from __future__ import annotations

import os
import platform
import sys
from datetime import datetime, timezone

import numpy as np

import exploratory


def machine(**versions: str) -> dict[str, object]:
    """Platform, CPU count, Python, numpy and exploratory versions, the UTC date, and any
    further ``versions`` (e.g. ``scipy=scipy.__version__``)."""
    return {
        "platform": platform.platform(),
        "processor": platform.processor() or platform.machine(),
        "cpus": os.cpu_count(),
        "python": sys.version.split()[0],
        "numpy": np.__version__,
        **versions,
        "exploratory": exploratory.__version__,
        "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }
