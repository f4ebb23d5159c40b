"""The HTML report of ``exploratory demo``: the seed's results, reproduced and shown."""

from __future__ import annotations

import html
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from ..problem import LQProblem
from .demo import SECTIONS, Section, have_matplotlib

__all__ = ["Report", "build_report"]


@dataclass(frozen=True)
class Report:
    """Where the report was written, its sections, and how long it took."""

    path: Path
    sections: list[Section]
    seconds: float
    figures: bool


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list) and len(v) > 8:
        return f"[{len(v)} values]"
    if isinstance(v, dict):
        return "<br>".join(f"{html.escape(str(k))}: {_fmt(x)}" for k, x in v.items())
    if isinstance(v, list) and v and isinstance(v[0], dict):
        return "<br>".join(_fmt(r) for r in v)
    return html.escape(str(v))


def build_report(
    problem: LQProblem,
    out: str | Path,
    *,
    quick: bool = False,
    progress: Callable[[int, int], None] | None = None,
) -> Report:
    """Run every section on ``problem`` (scalar) and write ``index.html``, ``report.json`` and
    the PNG figures into ``out``."""
    t0 = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    sections = []
    for i, make in enumerate(SECTIONS):
        sections.append(make(problem, out, quick))
        if progress:
            progress(i + 1, len(SECTIONS))
    figs = have_matplotlib()
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'><title>exploratory demo</title>",
        "<style>body{font-family:sans-serif;max-width:960px;margin:auto;line-height:1.4}"
        "table{border-collapse:collapse;font-size:90%}td{border:1px solid #ccc;"
        "padding:3px 6px;vertical-align:top}img{max-width:100%}</style></head><body>",
        "<h1>exploratory: the seed's results, reproduced</h1>",
        f"<p>Problem: {html.escape(json.dumps(problem.to_dict()))}</p>",
    ]
    if not figs:
        parts.append(
            "<p><b>Figures are missing:</b> matplotlib is not installed. Install the "
            "demo extra (<code>pip install 'exploratory[demo]'</code>) for the "
            "figures; the numbers are all below.</p>"
        )
    for s in sections:
        parts.append(f"<h2>{html.escape(s.title)}</h2><p>{html.escape(s.text)}</p>")
        if s.figure:
            parts.append(f"<img src='{s.figure}' alt='{html.escape(s.title)}'>")
        if s.numbers:
            parts.append(
                "<table>"
                + "".join(
                    f"<tr><td>{html.escape(k)}</td><td>{_fmt(v)}</td></tr>"
                    for k, v in s.numbers.items()
                )
                + "</table>"
            )
    parts.append("</body></html>")
    (out / "index.html").write_text("\n".join(parts), encoding="utf-8")
    (out / "report.json").write_text(
        json.dumps(
            {s.key: {"title": s.title, "figure": s.figure, "numbers": s.numbers} for s in sections},
            indent=1,
            default=float,
        )
    )
    return Report(out / "index.html", sections, time.perf_counter() - t0, figs)
