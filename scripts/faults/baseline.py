"""Normal runs: the peak RSS each command reaches on valid input, which the cases' peaks
are measured against (the memory criterion), and a check that the valid inputs work."""

from __future__ import annotations

from pathlib import Path

from faults import commands
from faults.assets import Assets, copy_into
from faults.case import OK, Case, Plan


def _process(videos: bool) -> Case:
    def build(assets: Assets, folder: Path) -> Plan:
        log = copy_into(assets.flight("mcap"), folder)
        return Plan([commands.process(log, folder / "run", expect=OK, videos=videos)])

    name = "process-videos" if videos else "process"
    return Case(name, "baseline", "a normal process run of the base flight", build)


def _info(assets: Assets, folder: Path) -> Plan:
    return Plan([commands.info(copy_into(assets.flight("mcap"), folder), expect=OK)])


def _evaluate(assets: Assets, folder: Path) -> Plan:
    run = copy_into(assets.run(), folder)
    # evaluate rewrites the run's own report.html on purpose
    return Plan(
        [commands.evaluate(run, "-g", str(assets.ground_truth()), expect=OK)],
        replaceable=(run / "report.html",),
    )


def _export(assets: Assets, folder: Path) -> Plan:
    run = copy_into(assets.run(), folder)
    return Plan([commands.export_map(run, folder / "map.ply", expect=OK)])


def _simulate(assets: Assets, folder: Path) -> Plan:
    return Plan([commands.simulate(folder / "flight.mcap", expect=OK)])


def cases() -> list[Case]:
    return [
        _process(videos=False),
        _process(videos=True),
        Case("info", "baseline", "info on the base flight", _info),
        Case("evaluate", "baseline", "evaluate the base run", _evaluate),
        Case("export", "baseline", "export the base run's map", _export),
        Case("simulate", "baseline", "a short simulated flight", _simulate),
    ]
