"""House rules that a reader relies on: no function under src/ longer than 80 lines of body."""

from __future__ import annotations

import ast
import pathlib

import exploratory

SRC = pathlib.Path(exploratory.__file__).parent


def test_no_function_body_over_80_lines():
    long = []
    for path in SRC.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                body = node.body
                if len(body) > 1 and isinstance(body[0], ast.Expr):  # the docstring
                    body = body[1:]
                lines = node.end_lineno - body[0].lineno + 1
                if lines > 80:
                    long.append(f"{path.relative_to(SRC)}:{node.name} ({lines} lines)")
    assert not long, long
