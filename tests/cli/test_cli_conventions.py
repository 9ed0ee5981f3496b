"""CLI conventions: every hint names a flag and a config key that exist, every command
takes -v and -q, --set and --topic, and typer's shell completion answers."""

from __future__ import annotations

import ast
import functools
import os
import re
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest
import typer.main
import yaml

from semfuse_cli.cli import app, main
from semfuse_cli.errors import ConfigError
from semfuse_cli.pipeline.config import (
    ProcessConfig,
    apply_settings,
    apply_topic_flags,
    load_process_config,
)

PACKAGE = Path(__file__).resolve().parents[2] / "semfuse_cli"
FLAG = re.compile(r"(?<![\w-])--[a-z](?:[a-z0-9-]*[a-z0-9])?(?![-\w{])")
CONFIG_KEY = re.compile(
    r"(?<![\w./-])(?:topics|sources|models|geometry|sync|fusion|mapping|output|resolution)"
    r"(?:\.[a-z_]+)+(?![\w{])"
)
# Flags of other tools that messages tell the user to run.
# pip install --force-reinstall av; git lfs pull --include FILE
FOREIGN_FLAGS = {"--force-reinstall", "--include"}
# Geometry sections that `process` takes elsewhere (its config loader says where:
# fusion.cloud, the LiDAR model's manifest).
LIBRARY_SECTIONS = {"geometry.projection", "geometry.range_image"}


def _commands(command: object) -> Iterator[object]:
    yield command
    for sub in getattr(command, "commands", {}).values():
        yield from _commands(sub)


def _leaf_commands() -> list[object]:
    return [c for c in _commands(typer.main.get_command(app)) if not hasattr(c, "commands")]


def _all_flags() -> set[str]:
    flags: set[str] = set()
    for command in _commands(typer.main.get_command(app)):
        for param in getattr(command, "params", []):
            flags.update(o for o in [*param.opts, *param.secondary_opts] if o.startswith("--"))
    return flags | {"--help"}


@functools.cache
def _message_strings() -> tuple[tuple[str, int, str], ...]:
    """Every string constant of the package that is not a docstring (messages, hints)."""
    return tuple(_walk_strings())


def _walk_strings() -> Iterator[tuple[str, int, str]]:
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docstrings = set()
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
                docstrings.add(id(body[0].value))
        for node in ast.walk(tree):
            text = node.value if isinstance(node, ast.Constant) else None
            if isinstance(text, str) and id(node) not in docstrings:
                yield str(path.relative_to(PACKAGE)), getattr(node, "lineno", 0), text


def _config_paths() -> set[str]:
    paths: set[str] = set()

    def walk(prefix: str, node: object) -> None:
        paths.add(prefix)
        if isinstance(node, dict):
            for key, value in node.items():
                walk(f"{prefix}.{key}" if prefix else key, value)

    walk("", ProcessConfig().to_dict())
    return paths | LIBRARY_SECTIONS


def test_every_flag_a_message_names_exists() -> None:
    flags = _all_flags() | FOREIGN_FLAGS
    named = [(f, line, m) for f, line, text in _message_strings() for m in FLAG.findall(text)]
    assert len(named) > 50  # the walk finds the hints
    missing = [f"{f}:{line}: {m}" for f, line, m in named if m not in flags]
    assert not missing, missing


def test_every_config_key_a_message_names_exists() -> None:
    paths = _config_paths()
    named = [
        (f, line, m.group(0))
        for f, line, text in _message_strings()
        for m in CONFIG_KEY.finditer(text)
    ]
    assert len(named) > 20
    missing = [f"{f}:{line}: {key}" for f, line, key in named if key not in paths]
    assert not missing, missing


def test_every_command_takes_verbose_and_quiet() -> None:
    leaves = _leaf_commands()
    assert len(leaves) >= 8
    for command in leaves:
        opts = {o for p in command.params for o in p.opts}  # type: ignore[attr-defined]
        assert {"-v", "--verbose", "-q", "--quiet"} <= opts, command.name  # type: ignore[attr-defined]


def test_verbose_and_quiet_contradict(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["models", "list", "-v", "-q"])
    assert done.value.code == 2
    assert "-v and -q contradict each other" in capsys.readouterr().err


def test_quiet_models_list_prints_the_table_alone(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["models", "list", "-q"])
    out = capsys.readouterr().out
    assert "role" in out and "classes: the model's own classes" not in out


def test_set_overrides_nested_keys() -> None:
    cfg = apply_settings(
        ProcessConfig(),
        [
            "fusion.cloud.w_img=0.5",
            "resolution.rgb_max_width=0",
            "topics.thermal=none",
            "models.runtime.providers=[cpu]",
            "fusion.image.alpha={person: 0.9}",
        ],
    )
    assert cfg.fusion.cloud.w_img == 0.5 and cfg.resolution.rgb_max_width == 0
    assert cfg.topics.thermal == "none" and cfg.models.runtime.providers == ("cpu",)
    assert dict(cfg.fusion.image.alpha) == {"person": 0.9}


@pytest.mark.parametrize(
    ("item", "match"),
    [
        ("fusion.cloud.wimg=0.5", r"--set fusion.cloud.wimg: 'wimg' is not a key of fusion.cloud"),
        ("fusion=1", r"--set: fusion must be a mapping"),
        ("w_img", r"--set takes KEY=VALUE"),
        ("fusion.cloud.w_img=[1", r"--set fusion.cloud.w_img: the value is not valid YAML"),
        ("fusion.cloud.w_img=2", r"--set: fusion.cloud.w_img must lie in \[0, 1\]"),
    ],
)
def test_set_errors_name_the_key(item: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        apply_settings(ProcessConfig(), [item])


def test_topic_flags_and_off_switches() -> None:
    cfg = apply_topic_flags(
        ProcessConfig(), ["lidar=/points", "odometry=/gps/odom"], ["rgb", "thermal"]
    )
    assert cfg.topics.lidar == "/points" and cfg.topics.odometry == "/gps/odom"
    assert cfg.topics.rgb == "none" and cfg.topics.thermal == "none"
    with pytest.raises(ConfigError, match=r"--topic rgb=/cam and --no-rgb contradict"):
        apply_topic_flags(ProcessConfig(), ["rgb=/cam"], ["rgb"])
    with pytest.raises(ConfigError, match=r"'camera' is no role; the roles are lidar, rgb"):
        apply_topic_flags(ProcessConfig(), ["camera=/cam"])
    with pytest.raises(ConfigError, match=r"--topic lidar= is given twice"):
        apply_topic_flags(ProcessConfig(), ["lidar=/a", "lidar=/b"])
    two = apply_topic_flags(ProcessConfig(), ["rgb=/a/image", "rgb=/b/image", "cameras=a,b"])
    assert two.topics.rgb == ("/a/image", "/b/image") and two.topics.cameras == ("a", "b")
    with pytest.raises(ConfigError, match=r"--topic takes ROLE=TOPIC"):
        apply_topic_flags(ProcessConfig(), ["/camera/image_raw"])


def test_set_and_topic_reach_the_dumped_config(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with pytest.raises(SystemExit) as done:
        main(
            [
                "process",
                "--dump-config",
                "--set",
                "mapping.voxel_size=0.2",
                "-t",
                "rgb=/cam/image_raw",
                "--no-thermal",
            ]
        )
    assert done.value.code == 0
    dumped = yaml.safe_load(capsys.readouterr().out)
    assert dumped["mapping"]["voxel_size"] == 0.2
    assert dumped["topics"]["rgb"] == "/cam/image_raw" and dumped["topics"]["thermal"] == "none"
    path = tmp_path / "cfg.yaml"
    path.write_text(yaml.safe_dump(dumped), encoding="utf-8")
    assert load_process_config(path).topics.thermal == "none"


def test_shell_completion_answers_through_typer() -> None:
    env = {
        **os.environ,
        "_SEMFUSE_COMPLETE": "complete_bash",
        "COMP_WORDS": "semfuse pro",
        "COMP_CWORD": "1",
    }
    done = subprocess.run(
        [sys.executable, "-m", "semfuse_cli"], env=env, capture_output=True, text=True, check=False
    )
    assert done.returncode == 0 and done.stdout.split() == ["process"]
    env["COMP_WORDS"], env["COMP_CWORD"] = "semfuse process --no-", "2"
    done = subprocess.run(
        [sys.executable, "-m", "semfuse_cli"], env=env, capture_output=True, text=True, check=False
    )
    assert {"--no-rgb", "--no-odometry"} <= set(done.stdout.split())


def test_show_completion_prints_typer_script(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    # typer's own switch: take the shell named on the command line, not the detected one.
    monkeypatch.setenv("_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION", "1")
    with pytest.raises(SystemExit) as done:
        main(["--show-completion", "bash"])
    assert done.value.code == 0
    assert "_SEMFUSE_COMPLETE=complete_bash" in capsys.readouterr().out
