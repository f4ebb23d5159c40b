"""The progress bar of long commands: ``tqdm`` when it is installed, else a plain line.

Shown on stderr, only on a terminal, and only once the work has run for ``delay`` seconds, so
that short commands print nothing extra. Both forms give the elapsed time and an ETA.
"""

from __future__ import annotations

import sys
import time
from typing import Any


class _Line:
    """The fallback without tqdm: ``label  50% 3/6 [1.2 s < 1.2 s]`` rewritten in place."""

    def __init__(self, label: str, total: int, delay: float) -> None:
        self.label, self.total, self.delay, self.n = label, total, delay, 0
        self.t0 = time.perf_counter()

    def update(self, k: int) -> None:
        self.n += k
        t = time.perf_counter() - self.t0
        if t < self.delay:
            return
        frac = self.n / self.total
        eta = t * (1 - frac) / frac if frac > 0 else float("nan")
        sys.stderr.write(
            f"\r{self.label} {100 * frac:5.1f}% {self.n}/{self.total} [{t:.1f} s < {eta:.1f} s]"
        )
        sys.stderr.flush()

    def close(self) -> None:
        if time.perf_counter() - self.t0 >= self.delay:
            sys.stderr.write("\n")


def _bar(label: str, total: int, unit: str, delay: float) -> Any:
    try:
        from tqdm import tqdm
    except ImportError:
        return _Line(label, total, delay)
    return tqdm(total=total, desc=label, unit=unit, delay=delay, file=sys.stderr, leave=True)


class ProgressBar:
    """A ``progress(done, total)`` callback for the library's long functions.

    Args:
        label: the text before the bar.
        enabled: draw it (default: only if stderr is a terminal).
        unit: what is counted (``"block"``, ``"step"``).
        delay: seconds of work before the bar first shows.
    """

    def __init__(
        self, label: str, enabled: bool | None = None, unit: str = "it", delay: float = 2.0
    ) -> None:
        self.label, self.unit, self.delay = label, unit, delay
        self.enabled = sys.stderr.isatty() if enabled is None else enabled
        self._bar: Any = None

    def __call__(self, done: int, total: int) -> None:
        if not self.enabled or total <= 0:
            return
        if self._bar is None:
            self._bar = _bar(self.label, total, self.unit, self.delay)
        self._bar.update(done - self._bar.n)
        if done >= total:
            self.close()

    def __enter__(self) -> ProgressBar:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """End the bar (also after an interruption); idempotent."""
        if self._bar is not None:
            self._bar.close()
            self._bar = None
