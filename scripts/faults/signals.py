"""SIGINT, SIGTERM and SIGHUP sent to a real ``semfuse process`` (and ``simulate``) at
several moments; SIGKILL followed by what a user does next (a rerun, with and without
``--overwrite``, ``evaluate``, ``export``).

The run is the long flight (15 scans, with videos); the moments are found from the files it
writes: the run folder's marker, the first cloud, half of them, nearly all.
"""

from __future__ import annotations

import signal
from collections.abc import Callable
from pathlib import Path

from faults import commands
from faults.assets import Assets, copy_into
from faults.case import EITHER, ERROR, INTERRUPTED, OK, Case, Plan, Step, Trigger

MOMENTS: dict[str, Trigger] = {
    "loading": Trigger(signal.SIGINT, after_s=1.2),
    "folder-made": Trigger(signal.SIGINT, when="run/.semfuse-run"),
    "first-cloud": Trigger(signal.SIGINT, when="run/clouds/scan_*.ply"),
    "mid-run": Trigger(signal.SIGINT, when="run/clouds/scan_*.ply", count=7),
    "last-scans": Trigger(signal.SIGINT, when="run/clouds/scan_*.ply", count=13),
}
SIGNALS = {"sigint": signal.SIGINT, "sigterm": signal.SIGTERM, "sighup": signal.SIGHUP}


def _at(moment: str, sig: int) -> Trigger:
    t = MOMENTS[moment]
    return Trigger(sig, t.after_s, t.when, t.count)


def no_partials(folder: Path) -> Callable[[str], str | None]:
    """A check: no temporary ``.*.partial`` file is left behind."""

    def check(stderr: str) -> str | None:
        left = sorted(str(p.relative_to(folder)) for p in folder.rglob(".*.partial"))
        return f"temporary files left: {', '.join(left)}" if left else None

    return check


def _process(
    log: Path,
    folder: Path,
    *extra: str,
    triggers: tuple[Trigger, ...] = (),
    expect: frozenset[int] = INTERRUPTED,
    killed: bool = False,
) -> Step:
    base = commands.process(log, folder / "run", *extra, videos=True)
    return Step(base.args, expect, triggers, killed)


def _interrupted(
    triggers: tuple[Trigger, ...], expect: frozenset[int] = INTERRUPTED
) -> Callable[[Assets, Path], Plan]:
    def build(assets: Assets, folder: Path) -> Plan:
        log = copy_into(assets.long_flight(), folder)
        step = _process(log, folder, triggers=triggers, expect=expect)
        return Plan([step], process=True, check=no_partials(folder))

    return build


def _killed_then(then: Callable[[Path, Path, Assets], Step]) -> Callable[[Assets, Path], Plan]:
    def build(assets: Assets, folder: Path) -> Plan:
        log = copy_into(assets.long_flight(), folder)
        kill = _process(log, folder, triggers=(_at("mid-run", signal.SIGKILL),), killed=True)
        return Plan([kill, then(log, folder, assets)], process=True)

    return build


def _rerun(*extra: str, expect: frozenset[int]) -> Callable[[Path, Path, Assets], Step]:
    return lambda log, folder, assets: _process(log, folder, *extra, expect=expect)


def _killed_at_start_then_rerun(assets: Assets, folder: Path) -> Plan:
    log = copy_into(assets.long_flight(), folder)
    kill = _process(log, folder, triggers=(_at("folder-made", signal.SIGKILL),), killed=True)
    return Plan([kill, _process(log, folder, "--overwrite", expect=OK)], process=True)


def _simulate(triggers: tuple[Trigger, ...], killed: bool = False) -> Step:
    base = commands.simulate("flight.mcap", duration=3.0)
    return Step(base.args, INTERRUPTED, triggers, killed)


def _simulate_signalled(sig: int) -> Callable[[Assets, Path], Plan]:
    def build(assets: Assets, folder: Path) -> Plan:
        step = _simulate((Trigger(sig, when=".flight.mcap.partial"),))
        return Plan([step], process=True, check=no_partials(folder))

    return build


def _simulate_killed_then_again(assets: Assets, folder: Path) -> Plan:
    kill = _simulate((Trigger(signal.SIGKILL, when=".flight.mcap.partial"),), killed=True)
    again = commands.simulate("flight.mcap", expect=OK)
    return Plan([kill, again], process=True, check=no_partials(folder))


# A first signal mid-run, then Ctrl-C while the run writes its outputs.
_THEN_CTRL_C = (
    ("sigint-twice", signal.SIGINT, "Ctrl-C, then Ctrl-C again while it finishes"),
    ("sigterm-then-sigint", signal.SIGTERM, "SIGTERM, then Ctrl-C while it finishes"),
)


def _signal_cases() -> list[Case]:
    out = []
    for sig_name, sig in SIGNALS.items():
        for moment in MOMENTS:
            what = f"{sig_name.upper()} to process at {moment}"
            # A signal in the last scans may find the run writing its outputs, which then
            # finish whole: a complete run (0) is as right as an interrupted one (130).
            ends = frozenset({0, 130}) if moment == "last-scans" else INTERRUPTED
            out.append(
                Case(
                    f"{sig_name}-{moment}",
                    "signals",
                    what,
                    _interrupted((_at(moment, sig),), ends),
                )
            )
    for name, first, what in _THEN_CTRL_C:
        triggers = (
            _at("mid-run", first),
            Trigger(signal.SIGINT, when="run/clouds/scan_*.ply", count=8),
        )
        out.append(Case(name, "signals", what, _interrupted(triggers)))
    return out


def cases() -> list[Case]:
    rest = [Case(name, "signals", what, build) for name, what, build in _CASES]
    return [*_signal_cases(), *rest]


#: (name, what it does, how to build it), after the signal-and-moment cases.
_CASES: tuple[tuple[str, str, Callable[..., Plan]], ...] = (
    (
        "sigkill-at-start-rerun-overwrite",
        "SIGKILL once the run folder is made, then process --overwrite",
        _killed_at_start_then_rerun,
    ),
    (
        "sigkill-mid-run-rerun-overwrite",
        "SIGKILL mid-run, then process --overwrite",
        _killed_then(_rerun("--overwrite", expect=OK)),
    ),
    (
        "sigkill-mid-run-rerun",
        "SIGKILL mid-run, then process without --overwrite (refused, folder kept)",
        _killed_then(_rerun(expect=ERROR)),
    ),
    (
        "sigkill-mid-run-evaluate",
        "SIGKILL mid-run, then evaluate the incomplete run",
        _killed_then(
            lambda log, folder, assets: commands.evaluate(
                folder / "run", "-g", assets.ground_truth()
            )
        ),
    ),
    (
        "sigkill-mid-run-export",
        "SIGKILL mid-run, then export its map",
        _killed_then(
            lambda log, folder, assets: commands.export_map(
                folder / "run", folder / "m.ply", expect=EITHER
            )
        ),
    ),
    (
        "sigint-simulate",
        "Ctrl-C while simulate writes",
        _simulate_signalled(signal.SIGINT),
    ),
    (
        "sigterm-simulate",
        "SIGTERM while simulate writes",
        _simulate_signalled(signal.SIGTERM),
    ),
    (
        "sigkill-simulate-again",
        "SIGKILL while simulate writes, then simulate again",
        _simulate_killed_then_again,
    ),
)
