"""The test suite's wall time in a fresh environment, as CI measures it.

Run:  python benchmarks/suite_time.py [--baseline COMMIT]
Writes benchmarks/results/suite_time.{json,md}.

Clones the committed HEAD into a temporary directory and runs its ``.ci/run`` there: a fresh
virtual environment, the README's Quickstart install (which runs the demo), the SAC extra,
ruff, then the README's test command, whose wall time ``.ci/run`` prints. Records that time,
the whole run's, and the suite's counts of passed and skipped tests. The figure depends on the
machine and on what else runs on it; the results file says which machine, and the README quotes
it as measured there. The host's speed drifts (the same code's suite took 112 s and 154 s in
one environment on this machine, an hour apart), so ``--baseline COMMIT`` also runs that commit's
``.ci/run`` in the same session, just before HEAD's, and records the ratio of the two suite
times: the figure that says whether the code got faster.
"""

from __future__ import annotations

import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
from _machine import machine, save  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


def run_ci(commit: str | None = None) -> dict:
    """Run ``.ci/run`` on a fresh clone of HEAD (or of ``commit``); its suite time, total time
    and test counts."""
    with tempfile.TemporaryDirectory() as tmp:
        clone = Path(tmp) / "clone"
        subprocess.run(["git", "clone", "-q", str(ROOT), str(clone)], check=True)
        if commit is not None:
            subprocess.run(["git", "-C", str(clone), "checkout", "-q", commit], check=True)
        t0 = time.perf_counter()
        out = subprocess.run(
            ["bash", str(clone / ".ci" / "run")], capture_output=True, text=True, check=False
        )
        total = time.perf_counter() - t0
        rev = ["git", "-C", str(clone), "rev-parse", "--short=7", "HEAD"]
        head = subprocess.run(rev, capture_output=True, text=True, check=True).stdout.strip()
    text = out.stdout + out.stderr
    if out.returncode != 0:
        sys.exit(f"error: .ci/run failed (exit {out.returncode}):\n{text[-3000:]}")
    suite = re.search(r"the test suite took (\d+) s", text)
    counts = re.search(r"(\d+) passed(?:, (\d+) skipped)?", text)
    if suite is None or counts is None:
        sys.exit(f"error: .ci/run printed no suite time or counts:\n{text[-3000:]}")
    return {
        "commit": head,
        "suite_seconds": int(suite.group(1)),
        "ci_seconds": round(total),
        "passed": int(counts.group(1)),
        "skipped": int(counts.group(2) or 0),
    }


def main() -> None:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--baseline", default=None, help="a commit to time in the same session")
    args = ap.parse_args()
    base = run_ci(args.baseline) if args.baseline else None
    head = run_ci()
    # the clone's commit: the committed HEAD is what ran, whatever the working tree holds
    res = {"code_commit": head.pop("commit"), **head, "machine": machine()}
    if base is not None:
        base.pop("commit")
        res["baseline"] = {"commit": args.baseline, **base}
        res["ratio"] = round(res["suite_seconds"] / base["suite_seconds"], 3)
    md = "\n".join(
        [
            "# The test suite's wall time in a fresh environment",
            "",
            f"`python benchmarks/suite_time.py` at {res['code_commit']} on "
            f"{res['machine']['cpus']} CPUs, {res['machine']['date']}: `.ci/run` on a fresh "
            "clone (fresh virtual environment, install, demo, ruff, suite).",
            "",
            "| suite (s) | whole CI run (s) | passed | skipped |",
            "|---|---|---|---|",
            f"| {res['suite_seconds']} | {res['ci_seconds']} | {res['passed']} | "
            f"{res['skipped']} |",
            "",
        ]
    )
    if base is not None:
        md += (
            f"\nIn the same session, just before: the baseline {args.baseline}, suite "
            f"{base['suite_seconds']} s (whole run {base['ci_seconds']} s, {base['passed']} "
            f"passed, {base['skipped']} skipped). Ratio HEAD / baseline: {res['ratio']}.\n"
        )
    save(RESULTS / "suite_time", res, md)


if __name__ == "__main__":
    main()
