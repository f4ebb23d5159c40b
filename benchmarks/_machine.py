"""The machine-and-versions stamp every committed benchmark result carries."""

from __future__ import annotations

import json
import os
import platform
import sys
from datetime import datetime, timezone
from pathlib import Path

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


def save(stem: Path, res: dict, markdown: str) -> None:
    """Write ``res`` to ``stem``.json and ``markdown`` to ``stem``.md, and print the latter."""
    stem.parent.mkdir(exist_ok=True)
    stem.with_suffix(".json").write_text(json.dumps(res, indent=1, default=str))
    stem.with_suffix(".md").write_text(markdown)
    print(markdown)
