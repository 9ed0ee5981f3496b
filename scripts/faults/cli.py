"""Command-line mistakes: bare ``semfuse``, unknown commands and options, missing and bad
values, and ``--skip-corrupt`` on damaged logs."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from faults import commands, mutate
from faults.assets import Assets, copy_into
from faults.case import EITHER, ERROR, OK, Case, Plan, step

Build = Callable[[Assets, Path], Plan]


def _words(*words: str, expect: frozenset[int] = ERROR) -> Build:
    """A command line of fixed words, run in the case folder; the placeholders ``LOG`` (the
    base flight), ``RUN`` (a finished run), both copied there, ``GT`` (the annotated map)
    and ``USER`` (the user's folder) become paths."""

    def build(assets: Assets, folder: Path) -> Plan:
        paths: dict[str, Callable[[], Path]] = {
            "LOG": lambda: copy_into(assets.flight("mcap"), folder),
            "RUN": lambda: copy_into(assets.run(), folder),
            "GT": assets.ground_truth,
            "USER": lambda: folder / "user_files",
        }
        args = [str(paths[w]()) if w in paths else w for w in words]
        return Plan([step(*args, expect=expect)])

    return build


_USAGE: dict[str, tuple[str, ...]] = {
    "bare": (),
    "unknown-option": ("--bogus",),
    "unknown-command": ("bogus",),
    "process-no-log": ("process",),
    "info-no-log": ("info",),
    "evaluate-no-run": ("evaluate",),
    "simulate-no-out": ("simulate",),
    "export-no-command": ("export",),
    "export-unknown-command": ("export", "bogus"),
    "export-map-no-run": ("export", "map"),
    "export-map-no-out": ("export", "map", "RUN"),
    "models-unknown-command": ("models", "bogus"),
    "models-check-missing-file": ("models", "check", "nope.onnx"),
    "process-unknown-option": ("process", "LOG", "--bogus"),
    "process-out-without-value": ("process", "LOG", "-o"),
    "process-config-without-value": ("process", "LOG", "--config"),
    "info-unknown-option": ("info", "LOG", "--bogus"),
}

_BAD_VALUES: dict[str, tuple[str, ...]] = {
    "max-scans-negative": ("--max-scans", "-1"),
    "max-scans-zero": ("--max-scans", "0"),
    "max-scans-text": ("--max-scans", "many"),
    "max-scans-float": ("--max-scans", "2.5"),
    "start-nan": ("--start", "nan"),
    "start-inf": ("--start", "inf"),
    "start-negative": ("--start", "-1"),
    "end-nan": ("--end", "nan"),
    "end-before-start": ("--start", "0.3", "--end", "0.1"),
    "start-after-log": ("--start", "1e6"),
    "start-1e300": ("--start", "1e300"),
    "sources-unknown": ("--sources", "bogus"),
    "videos-flag-with-value": ("--no-videos=maybe",),
}

_SIM_VALUES: dict[str, tuple[str, ...]] = {
    "duration-zero": ("--duration", "0"),
    "duration-negative": ("--duration", "-1"),
    "duration-nan": ("--duration", "nan"),
    "duration-inf": ("--duration", "inf"),
    "columns-77": ("--columns", "77"),
    "lidar-unknown": ("--lidar", "bogus"),
    "format-unknown": ("--format", "bogus"),
    "seed-text": ("--seed", "abc"),
    "format-mismatch": ("--format", "bag"),
}

_EVAL_EXPORT: dict[str, tuple[str, ...]] = {
    "evaluate-voxel-size-zero": ("evaluate", "RUN", "-g", "GT", "--voxel-size", "0"),
    "evaluate-voxel-size-nan": ("evaluate", "RUN", "-g", "GT", "--voxel-size", "nan"),
    "evaluate-voxel-size-negative": ("evaluate", "RUN", "-g", "GT", "--voxel-size", "-1"),
    "evaluate-label-set-unknown": ("evaluate", "RUN", "-g", "GT", "--label-set", "bogus"),
    "evaluate-no-ground-truth": ("evaluate", "USER"),
    "export-format-unknown": ("export", "map", "RUN", "-o", "m.xyz", "--format", "xyz"),
    "export-horizon-unknown": ("export", "map", "RUN", "-o", "m.ply", "--horizon", "medium"),
    "export-position-unknown": ("export", "map", "RUN", "-o", "m.ply", "--position", "top"),
    "export-npz-with-horizon": (
        "export",
        "map",
        "RUN",
        "-o",
        "m.npz",
        "--format",
        "npz",
        "--horizon",
        "short",
    ),
}


def _checked(build: Build, check: Callable[[str], str | None]) -> Build:
    def with_check(assets: Assets, folder: Path) -> Plan:
        plan = build(assets, folder)
        plan.check = check
        return plan

    return with_check


def _limited(build: Build, timeout_s: float) -> Build:
    """A case that may run until killed on a bug (``--duration inf``)."""

    def limited(assets: Assets, folder: Path) -> Plan:
        plan = build(assets, folder)
        plan.timeout_s = timeout_s
        return plan

    return limited


def _skip_corrupt(command: str, damage: Callable[[Path], None], fmt: str = "mcap") -> Build:
    def build(assets: Assets, folder: Path) -> Plan:
        log = copy_into(assets.flight(fmt), folder)
        damage(log)
        if command == "info":
            steps = [commands.info(log, "--skip-corrupt", expect=EITHER)]
        else:
            steps = [commands.process(log, folder / "run", "--skip-corrupt", expect=EITHER)]
        return Plan(steps, check=_not_a_usage_error)

    return build


def _not_a_usage_error(stderr: str) -> str | None:
    if "No such option" in stderr:
        return "--skip-corrupt is not an option of this command"
    return None


def _middle_chunk_zeroed(path: Path) -> None:
    chunks = mutate.mcap_layout(path).chunks
    mutate.zero(path, chunks[len(chunks) // 2].records, 4096)


def cases() -> list[Case]:
    out = []
    for name, words in _USAGE.items():
        out.append(Case(name, "cli", f"semfuse {' '.join(words)}".strip(), _words(*words)))
    valid = _words("process", "LOG", "-o", "run", "--no-videos", "--skip-corrupt", expect=OK)
    what = "semfuse process LOG --skip-corrupt (an undamaged log)"
    out.append(Case("process-skip-corrupt-valid", "cli", what, _checked(valid, _not_a_usage_error)))
    for name, words in _BAD_VALUES.items():
        what = f"semfuse process LOG {' '.join(words)}"
        build = _words("process", "LOG", "-o", "run", "--no-videos", *words)
        out.append(Case(f"process-{name}", "cli", what, build))
    empty = _words("process", "LOG", "-o", "run", "--no-videos", "--sources", "", expect=EITHER)
    out.append(Case("process-sources-empty", "cli", "semfuse process LOG --sources ''", empty))
    for name, words in _SIM_VALUES.items():
        what = f"semfuse simulate flight.mcap {' '.join(words)}"
        short = () if name.startswith("duration") else ("--duration", "0.2")
        base = ("simulate", "flight.mcap", "--columns", "512", "--no-thermal", *short)
        out.append(Case(f"simulate-{name}", "cli", what, _limited(_words(*base, *words), 30.0)))
    for name, words in _EVAL_EXPORT.items():
        expect = EITHER if name == "export-npz-with-horizon" else ERROR
        out.append(Case(name, "cli", f"semfuse {' '.join(words)}", _words(*words, expect=expect)))
    for name, words in (
        ("help", ("--help",)),
        ("version", ("--version",)),
        ("process-help", ("process", "--help")),
    ):
        out.append(Case(name, "cli", f"semfuse {' '.join(words)}", _words(*words, expect=OK)))
    damages: dict[str, tuple[Callable[[Path], None], str]] = {
        "mcap-truncated": (lambda p: mutate.truncate_fraction(p, 0.6), "mcap"),
        "mcap-zeroed-chunk": (_middle_chunk_zeroed, "mcap"),
        "bag-zeroed-4k": (lambda p: mutate.zero(p, p.stat().st_size // 2, 4096), "bag"),
    }
    for name, (damage, fmt) in damages.items():
        for command in ("info", "process"):
            what = f"{command} --skip-corrupt on a {name.replace('-', ' ')} log"
            out.append(
                Case(
                    f"{command}-skip-corrupt-{name}",
                    "cli",
                    what,
                    _skip_corrupt(command, damage, fmt),
                )
            )
    return out
