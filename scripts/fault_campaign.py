"""The fault-injection campaign: hundreds of bad inputs, signals and full disks, each a real
``semfuse`` command run as a new user would run it, judged on tracebacks, exit codes,
half-written run folders, files lost and peak memory.

Usage::

    python scripts/fault_campaign.py                   # every case (about 10 minutes)
    python scripts/fault_campaign.py --only logs --only cli --json faults.json
    python scripts/fault_campaign.py --list            # the case ids and what each tries
    python scripts/fault_campaign.py -k bomb --keep    # cases whose id holds "bomb"

It prints a table per category and exits 1 when any case fails a criterion (see
docs/user-guide.md, "Fault campaign").
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from faults import CATEGORIES, all_cases, category_cases
from faults.assets import Assets
from faults.case import Case
from faults.report import failures, table, write_json
from faults.runner import Limits, Outcome, judge_memory, remove_case_folder, run_case


def _arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--only", action="append", choices=CATEGORIES, help="a category (repeatable)"
    )
    parser.add_argument("-k", dest="pattern", help="only cases whose id contains this text")
    parser.add_argument("--list", action="store_true", help="list the cases and exit")
    parser.add_argument("--json", type=Path, help="write every case's outcome to this file")
    parser.add_argument(
        "--workspace", type=Path, help="folder for the inputs (default: a temp folder)"
    )
    parser.add_argument("--keep", action="store_true", help="keep each case's folder")
    parser.add_argument("--timeout", type=float, default=120.0, help="seconds per command (120)")
    parser.add_argument(
        "--memory-cap-mb",
        type=float,
        default=3000.0,
        help="kill a command whose RSS passes this (MB, 3000): it fails the memory criterion",
    )
    return parser.parse_args(argv)


def _selected(args: argparse.Namespace) -> list[Case]:
    cases = list(all_cases().values())
    if args.only:
        cases = [c for c in cases if c.category in args.only]
    if args.pattern:
        cases = [c for c in cases if args.pattern in c.id]
    return cases


def _run(case: Case, assets: Assets, root: Path, args: argparse.Namespace) -> Outcome:
    folder = root / case.category / case.name
    try:
        limits = Limits(timeout_s=args.timeout, memory_cap_mb=args.memory_cap_mb)
        return run_case(case, assets, folder, limits=limits)
    finally:
        if not args.keep:
            remove_case_folder(folder)


def main(argv: list[str] | None = None) -> int:
    args = _arguments(argv)
    cases = _selected(args)
    if args.list:
        for case in cases:
            print(f"{case.id:60s} {case.what}")
        print(f"{len(cases)} cases")
        return 0
    workspace = args.workspace or Path(tempfile.mkdtemp(prefix="semfuse-faults-"))
    assets, root = Assets(workspace / "assets"), workspace / "cases"
    print(f"workspace: {workspace}", flush=True)
    start = time.perf_counter()
    normal: dict[str, float] = {}
    outcomes = []
    for case in category_cases("baseline"):
        outcome = _run(case, assets, root, args)
        if {"exit", "traceback"} & set(outcome.failures) or outcome.rss_mb is None:
            print(f"the normal run {case.id} failed: {failures([outcome])}")
            return 1
        command = outcome.steps[0].args[0]
        normal[command] = max(normal.get(command, 0.0), outcome.rss_mb)
        outcomes.append(outcome)
    print("normal peak RSS (MB): " + ", ".join(f"{k} {v:.0f}" for k, v in normal.items()))
    for outcome in outcomes:
        judge_memory(outcome, normal)
    for index, case in enumerate(cases, start=1):
        outcome = _run(case, assets, root, args)
        judge_memory(outcome, normal)
        outcomes.append(outcome)
        verdict = (
            (outcome.skipped and f"skipped: {outcome.skipped}")
            or ", ".join(outcome.failures)
            or "ok"
        )
        print(
            f"[{index:3d}/{len(cases)}] {case.id:58s} exit {outcome.code!s:>4} "
            f"{outcome.wall_s:5.1f} s  {verdict}",
            flush=True,
        )
    elapsed = time.perf_counter() - start
    print()
    print(table(outcomes))
    print(f"\n{len(outcomes)} cases in {elapsed:.0f} s")
    failed = failures(outcomes)
    if failed:
        print("\nfailing cases:\n" + failed)
    if args.json:
        write_json(args.json, outcomes, {"normal_rss_mb": normal, "wall_s": elapsed})
        print(f"\nwrote {args.json}")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
