"""The README's Quickstart and "Using it" say what the repository does."""

from __future__ import annotations

import pathlib
import re
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _block(marker: str) -> str:
    m = re.search(rf"<!-- {marker} -->\n```\w*\n(.*?)```", README, re.S)
    assert m, marker
    return m.group(1)


def test_using_it_is_the_script_and_its_output():
    script = ROOT / "examples" / "quickstart.py"
    assert _block("using-it:script") == script.read_text()
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, check=True)
    assert _block("using-it:output") == out.stdout
