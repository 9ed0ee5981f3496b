"""scripts/check_sizes.py: which files and functions it counts as too long."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path
from types import ModuleType

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "check_sizes.py"


def _sizes() -> ModuleType:
    spec = importlib.util.spec_from_file_location("check_sizes", SCRIPT)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def _function(name: str, body_lines: int, params: int = 0, decorator: str = "") -> str:
    head = f"{decorator}\n" if decorator else ""
    args = "".join(f"    p{i}: int = {i},\n" for i in range(params))
    body = "".join(f"    x{i} = {i}\n" for i in range(body_lines - 1))
    return f"{head}def {name}(\n{args}) -> None:\n{body}    return None\n\n\n"


def test_limits_count_decorators_docstrings_and_bodies(tmp_path: Path) -> None:
    lib = tmp_path / "semfuse_cli" / "stage"
    cli = tmp_path / "semfuse_cli" / "cli"
    lib.mkdir(parents=True)
    cli.mkdir()
    (tmp_path / "scripts").mkdir()
    # 1 decorator + def + ")" + 58 body lines = 61 lines; one line less passes.
    (lib / "a.py").write_text(
        _function("long", 58, decorator="@staticmethod") + _function("fits", 57, decorator="@x")
    )
    (lib / "b.py").write_text("x = 1\n" * 501)
    # A command's 40 option lines do not count: def line + 59 body lines = 60 passes.
    (cli / "_cmd.py").write_text(_function("command", 59, params=40) + _function("more", 60))
    found = [line for _, line in _sizes().offenders(tmp_path)]
    assert found == [
        "semfuse_cli/cli/_cmd.py:104: more() 61 lines (max 60)",
        "semfuse_cli/stage/a.py:2: long() 61 lines (max 60)",
        "semfuse_cli/stage/b.py: 501 lines (max 500)",
    ]
