"""Fault injection for semfuse: bad inputs, signals and full disks, tried as a user would.

Each category module lists :class:`~faults.case.Case` objects whose ``build`` makes the bad
input in an empty folder (from the project's own writers and a small simulated flight,
:mod:`faults.assets`) and says which ``semfuse`` commands to run on it;
:mod:`faults.runner` runs them as real processes (``scripts/fault_campaign.py``) or in this
process (the fault suite in ``tests/faults``) and judges the outcome (:mod:`faults.checks`).
"""

from __future__ import annotations

import importlib

from faults.case import Case

#: The categories, in the order the campaign runs them.
CATEGORIES: tuple[str, ...] = (
    "logs",
    "messages",
    "configs",
    "models",
    "ground_truth",
    "signals",
    "disk",
    "security",
    "cli",
)


def category_cases(category: str) -> list[Case]:
    """The cases of one category (``baseline``: the normal runs)."""
    if category != "baseline" and category not in CATEGORIES:
        raise KeyError(f"unknown category {category!r}; the categories are {', '.join(CATEGORIES)}")
    module = importlib.import_module(f"faults.{category}")
    found: list[Case] = module.cases()
    return found


def all_cases() -> dict[str, Case]:
    """Every case by its id (``category/name``), baseline excluded."""
    out: dict[str, Case] = {}
    for category in CATEGORIES:
        for case in category_cases(category):
            if case.id in out:
                raise ValueError(f"two cases are named {case.id}")
            out[case.id] = case
    return out
