"""A dependency-free progress bar on stderr, shown only on a terminal."""

from __future__ import annotations

import sys
import time


class ProgressBar:
    """Callable as bar(done, total); draws ``label [#####-----] 50% 1.2 s`` on a TTY."""

    def __init__(self, label: str, enabled: bool | None = None, width: int = 30) -> None:
        self.label = label
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self.width = width
        self.t0 = time.perf_counter()

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        frac = done / total
        filled = int(round(frac * self.width))
        bar = "#" * filled + "-" * (self.width - filled)
        dt = time.perf_counter() - self.t0
        sys.stderr.write(f"\r{self.label} [{bar}] {100 * frac:5.1f}% {dt:6.1f} s")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()
