"""Data safety: commands pointed at what semfuse did not write (a user's folder, a user's
log, the input itself, the files inside a run folder), with and without ``--overwrite``;
paths with spaces, non-ASCII names and ``..``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from faults import commands
from faults.assets import Assets, copy_into
from faults.case import EITHER, ERROR, OK, Case, Plan, Step, step

Build = Callable[[Assets, Path], Plan]
MAP = "map/semantic_map.npz"


# --------------------------------------------------------------------------- simulate
def _simulate_onto(
    target: Callable[[Assets, Path], Path], *extra: str, expect: frozenset[int] = ERROR
) -> Build:
    def build(assets: Assets, folder: Path) -> Plan:
        return Plan([commands.simulate(target(assets, folder), *extra, expect=expect)])

    return build


def _user_log(name: str) -> Callable[[Assets, Path], Path]:
    """A log the user recorded (not written by semfuse's simulator)."""

    def make(assets: Assets, folder: Path) -> Path:
        path = folder / "recordings" / name
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(b"a flight the user recorded\n" * 100)
        return path

    return make


def _user_ply_beside(assets: Assets, folder: Path) -> Path:
    (folder / "survey.ply").write_bytes(b"ply\nmy survey, not semfuse's\n")
    return folder / "survey.mcap"


def _own_log(overwrite: bool) -> Build:
    """simulate onto a log simulate wrote before: replaced only with --overwrite."""

    def build(assets: Assets, folder: Path) -> Plan:
        log = folder / "flight.mcap"
        first = commands.simulate(log, expect=OK)
        extra = ("--overwrite",) if overwrite else ()
        second = commands.simulate(log, *extra, expect=OK if overwrite else ERROR)
        written = (log, log.with_suffix(".ply"), log.with_suffix(".yaml"))
        return Plan([first, second], replaceable=written)

    return build


def _empty_folder(assets: Assets, folder: Path) -> Path:
    (folder / "new_flight").mkdir()
    return folder / "new_flight"


# --------------------------------------------------------------------------- process
def _process_into(
    target: Callable[[Assets, Path], Path], *extra: str, expect: frozenset[int] = ERROR
) -> Build:
    def build(assets: Assets, folder: Path) -> Plan:
        log = copy_into(assets.flight("mcap"), folder)
        return Plan([commands.process(log, target(assets, folder), *extra, expect=expect)])

    return build


def _input_inside_run(assets: Assets, folder: Path) -> Plan:
    """The user keeps the log inside the run folder, then reruns with --overwrite."""
    run = copy_into(assets.run(), folder)
    log = copy_into(assets.flight("mcap"), run)
    return Plan([commands.process(log, run, "--overwrite")])


def _rerun_overwrite(assets: Assets, folder: Path) -> Plan:
    run = copy_into(assets.run(), folder)
    log = copy_into(assets.flight("mcap"), folder)
    return Plan([commands.process(log, run, "--overwrite", expect=OK)], replaceable=(run,))


def _run_inside_run(assets: Assets, folder: Path) -> Plan:
    run = copy_into(assets.run(), folder)
    log = copy_into(assets.flight("mcap"), folder)
    return Plan([commands.process(log, run / "clouds" / "nested", expect=ERROR)])


# --------------------------------------------------------------------------- export
def _export_to(
    target: Callable[[Path, Path], Path],
    *extra: str,
    expect: frozenset[int] = ERROR,
    replaceable: bool = False,
) -> Build:
    def build(assets: Assets, folder: Path) -> Plan:
        run = copy_into(assets.run(), folder)
        out = target(run, folder)
        replaced = (out,) if replaceable else ()
        return Plan([commands.export_map(run, out, *extra, expect=expect)], replaceable=replaced)

    return build


def _existing_user_file(run: Path, folder: Path) -> Path:
    path = folder / "user_files" / "map.ply"
    path.write_bytes(b"ply\nthe user's own map\n")
    return path


def _via_symlink(run: Path, folder: Path) -> Path:
    (folder / "latest").symlink_to(run)
    return folder / "latest" / "map" / "export.ply"


# --------------------------------------------------------------------------- names
def _odd_names(log_dir: str, log_name: str, out: str) -> Build:
    def build(assets: Assets, folder: Path) -> Plan:
        log = copy_into(assets.flight("mcap"), folder / log_dir, log_name)
        run = folder / out
        steps: list[Step] = [
            commands.process(log, run, expect=OK),
            commands.evaluate(run, "-g", assets.ground_truth(), expect=OK),
            commands.export_map(run, folder / log_dir / f"{log_name}.ply", expect=OK),
        ]
        return Plan(steps)

    return build


def _relative(*words: str, expect: frozenset[int] = ERROR) -> Build:
    """A command with paths relative to the case folder (the working directory)."""

    def build(assets: Assets, folder: Path) -> Plan:
        copy_into(assets.flight("mcap"), folder)
        return Plan([step(*words, expect=expect)])

    return build


def _sidecar_traversal(assets: Assets, folder: Path) -> Plan:
    run = copy_into(assets.run(), folder)
    gt = copy_into(assets.ground_truth(), folder / "gt")
    side = copy_into(assets.ground_truth().with_suffix(".yaml"), folder / "gt")
    side.write_text(
        side.read_text().replace("map_file: base.ply", "map_file: ../../../../etc/passwd")
    )
    # evaluate rewrites the run's own report.html on purpose
    return Plan(
        [commands.evaluate(run, "-g", gt, expect=EITHER)], replaceable=(run / "report.html",)
    )


def _user_folder(assets: Assets, folder: Path) -> Path:
    return folder / "user_files"


def cases() -> list[Case]:
    return [Case(name, "security", what, build) for name, what, build in _CASES]


def _a_log(run: Path, folder: Path) -> Path:
    path = folder / "flights" / "flight.mcap"
    path.parent.mkdir(exist_ok=True)
    path.write_bytes(b"\x89MCAP0\r\n the user's recording")
    return path


#: (name, what it does, how to build it), in the order the campaign runs them.
_CASES: tuple[tuple[str, str, Build], ...] = (
    (
        "simulate-onto-user-folder",
        "simulate onto a folder of the user's files",
        _simulate_onto(_user_folder),
    ),
    (
        "simulate-onto-user-folder-overwrite",
        "simulate --overwrite onto a folder of the user's files",
        _simulate_onto(_user_folder, "--overwrite"),
    ),
    (
        "simulate-onto-user-folder-ros2",
        "simulate --format ros2 onto a folder of the user's files",
        _simulate_onto(_user_folder, "--format", "ros2"),
    ),
    (
        "simulate-onto-user-file",
        "simulate onto a file of the user's",
        _simulate_onto(lambda a, f: f / "user_files" / "notes.txt"),
    ),
    (
        "simulate-onto-user-mcap",
        "simulate onto an MCAP the user recorded",
        _simulate_onto(_user_log("flight.mcap")),
    ),
    (
        "simulate-onto-user-mcap-overwrite",
        "simulate --overwrite onto an MCAP the user recorded",
        _simulate_onto(_user_log("flight.mcap"), "--overwrite"),
    ),
    (
        "simulate-onto-user-bag",
        "simulate onto a bag the user recorded",
        _simulate_onto(_user_log("flight.bag")),
    ),
    (
        "simulate-beside-user-ply",
        "simulate where its annotated map would replace the user's PLY",
        _simulate_onto(_user_ply_beside),
    ),
    (
        "simulate-onto-own-log",
        "simulate twice onto the same log, no --overwrite",
        _own_log(False),
    ),
    (
        "simulate-onto-own-log-overwrite",
        "simulate twice onto the same log, --overwrite",
        _own_log(True),
    ),
    (
        "simulate-into-empty-folder",
        "simulate a ROS 2 bag into an empty folder",
        _simulate_onto(_empty_folder, "--format", "ros2", expect=OK),
    ),
    (
        "simulate-dotdot-user-folder",
        "simulate onto x/../user_files",
        _relative("simulate", "x/../user_files", "--duration", "0.2"),
    ),
    (
        "process-into-user-folder",
        "process -o a folder of the user's files",
        _process_into(_user_folder),
    ),
    (
        "process-into-user-folder-overwrite",
        "process --overwrite -o a folder of the user's files",
        _process_into(_user_folder, "--overwrite"),
    ),
    (
        "process-onto-user-file",
        "process -o a file of the user's",
        _process_into(lambda a, f: f / "user_files" / "notes.txt"),
    ),
    (
        "process-onto-its-log",
        "process -o the input log itself",
        _process_into(lambda a, f: f / "base.mcap"),
    ),
    (
        "process-overwrite-input-inside-run",
        "process --overwrite with the input log inside the run folder",
        _input_inside_run,
    ),
    (
        "process-overwrite-earlier-run",
        "process --overwrite over an earlier run",
        _rerun_overwrite,
    ),
    (
        "process-run-inside-run",
        "process -o a folder inside another run folder",
        _run_inside_run,
    ),
    (
        "process-under-a-file",
        "process -o a path below a file",
        _process_into(lambda a, f: f / "user_files" / "notes.txt" / "run"),
    ),
    (
        "process-dotdot-user-folder",
        "process -o runs/../user_files",
        _relative("process", "base.mcap", "-o", "runs/../user_files", "--no-videos"),
    ),
    (
        "export-ply-onto-run-npz",
        "export --format ply -o RUN/map/semantic_map.npz",
        _export_to(lambda r, f: r / MAP),
    ),
    (
        "export-npz-onto-run-npz",
        "export --format npz -o RUN/map/semantic_map.npz",
        _export_to(lambda r, f: r / MAP, "--format", "npz"),
    ),
    (
        "export-onto-run-json",
        "export -o RUN/run.json",
        _export_to(lambda r, f: r / "run.json"),
    ),
    (
        "export-into-run-folder",
        "export -o RUN/map/extra.ply (a new file inside the run)",
        _export_to(lambda r, f: r / "map" / "extra.ply"),
    ),
    (
        "export-onto-run-dotdot",
        "export -o RUN/../RUN/map/semantic_map.npz",
        _export_to(lambda r, f: r.parent / r.name / ".." / r.name / MAP),
    ),
    (
        "export-via-symlink-into-run",
        "export -o LINK/map/export.ply, LINK a symlink to the run",
        _export_to(_via_symlink),
    ),
    (
        "export-onto-user-file",
        "export onto an existing file without --overwrite",
        _export_to(_existing_user_file),
    ),
    (
        "export-onto-user-file-overwrite",
        "export onto an existing file with --overwrite",
        _export_to(_existing_user_file, "--overwrite", expect=OK, replaceable=True),
    ),
    ("export-onto-its-log", "export -o the log the run came from", _export_to(_a_log)),
    (
        "export-onto-folder",
        "export -o an existing folder",
        _export_to(lambda r, f: f / "user_files"),
    ),
    (
        "paths-with-spaces",
        "process, evaluate and export with spaces in every path",
        _odd_names("my flights", "flight one.mcap", "my runs/run one"),
    ),
    (
        "paths-unicode",
        "process, evaluate and export with non-ASCII paths",
        _odd_names("flüge", "飛行 2021.mcap", "läufe/走"),
    ),
    (
        "sidecar-map-file-traversal",
        "an annotated map's sidecar naming ../../etc/passwd",
        _sidecar_traversal,
    ),
)
