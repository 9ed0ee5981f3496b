"""List the files over 500 lines and the functions over 60 lines in semfuse_cli/ and scripts/.

A function counts from its first decorator to its last line, docstring included. The typer
commands in ``semfuse_cli/cli/`` do not count their parameter lists (the CLI's options and
their help): only their ``def`` line and body. Entries of ``KNOWN`` are reported apart and
do not fail the check; remove an entry once its file passes.

Usage::

    .venv/bin/python scripts/check_sizes.py            # exit 1 when anything new is too long
    .venv/bin/python scripts/check_sizes.py --all      # also list the known exceptions
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections.abc import Iterator
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = ("semfuse_cli", "scripts")
MAX_FILE_LINES = 500
MAX_FUNCTION_LINES = 60
CLI = "semfuse_cli/cli/"

#: Files being rewritten elsewhere whose sizes are reported, not failed (none now).
KNOWN: frozenset[str] = frozenset()


def function_lines(node: ast.FunctionDef | ast.AsyncFunctionDef, in_cli: bool) -> int:
    """The lines a function counts: decorators to end, or ``def`` line plus body for a
    typer command (its parameter list is the CLI's option list)."""
    end = node.end_lineno or node.lineno
    if in_cli and node.body:
        return end - node.body[0].lineno + 2
    start = min([node.lineno, *(d.lineno for d in node.decorator_list)])
    return end - start + 1


def offenders(root: Path = ROOT) -> Iterator[tuple[str, str]]:
    """``(relative path, what is too long)`` for every file and function over the limits."""
    for folder in FOLDERS:
        for path in sorted((root / folder).rglob("*.py")):
            rel = path.relative_to(root).as_posix()
            text = path.read_text(encoding="utf-8")
            lines = text.count("\n")
            if lines > MAX_FILE_LINES:
                yield rel, f"{rel}: {lines} lines (max {MAX_FILE_LINES})"
            for node in ast.walk(ast.parse(text, filename=rel)):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    n = function_lines(node, rel.startswith(CLI))
                    if n > MAX_FUNCTION_LINES:
                        yield rel, f"{rel}:{node.lineno}: {node.name}() {n} lines (max 60)"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--all", action="store_true", help="also list the known exceptions")
    args = parser.parse_args(argv)
    new: list[str] = []
    known: list[str] = []
    for rel, line in offenders():
        (known if rel in KNOWN else new).append(line)
    for line in new:
        print(line)
    if args.all:
        for line in known:
            print(f"known: {line}")
    if new:
        print(f"{len(new)} too long; split them (limits in scripts/check_sizes.py)")
        return 1
    print(f"sizes ok ({len(known)} known exceptions; --all lists them)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
