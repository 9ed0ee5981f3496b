"""Running a case: its commands as real processes (or in this process), and the verdict.

A real process is ``python -m semfuse_cli ARGS`` in the case folder, with SIGINT, SIGTERM
and SIGHUP at their defaults (however the campaign itself was started: a background job
ignores SIGINT, and children inherit that), watched for its peak RSS as it runs.
A memory guard kills a command whose RSS passes a cap, to keep a decompression bomb from
taking the machine down; such a case fails the memory criterion anyway.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import FrameType

from faults import checks
from faults.assets import Assets
from faults.case import Case, Plan, Step, Trigger

REPO = Path(__file__).resolve().parents[2]
#: Peak RSS above a normal run's that fails the memory criterion (MB).
RSS_LIMIT_MB = 300.0
_POLL_S = 0.01


@dataclass
class StepResult:
    """One command's exit code (negative: killed by that signal), output and cost."""

    args: tuple[str, ...]
    code: int
    stdout: str
    stderr: str
    wall_s: float
    rss_mb: float | None = None
    timed_out: bool = False
    memory_capped: bool = False
    unsent: list[str] = field(default_factory=list)


@dataclass
class Outcome:
    """A case's verdict. ``failures`` names each criterion it fails."""

    id: str
    category: str
    what: str
    steps: list[StepResult] = field(default_factory=list)
    traceback: bool = False
    error_line: bool | None = None
    half_written: list[str] = field(default_factory=list)
    lost: list[str] = field(default_factory=list)
    bad_exit: list[str] = field(default_factory=list)
    wrong: list[str] = field(default_factory=list)
    rss_mb: float | None = None
    rss_delta_mb: float | None = None
    wall_s: float = 0.0
    skipped: str | None = None
    notes: list[str] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)

    @property
    def code(self) -> int | None:
        return self.steps[-1].code if self.steps else None


# --------------------------------------------------------------------------- commands
def run_main(args: list[str]) -> tuple[int, str, str]:
    """``semfuse_cli.cli.main(args)`` in this process: (exit code, stdout, stderr). An
    exception that escapes ``main`` is exit code 1 with its traceback on stderr, as the
    interpreter would print it."""
    from semfuse_cli.cli import main

    out, err = io.StringIO(), io.StringIO()
    code: int
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main(args)
            code = 0
        except SystemExit as done:
            code = _exit_code(done.code)
        except BaseException:
            traceback.print_exc(file=err)
            code = 1
    return code, out.getvalue(), err.getvalue()


def _exit_code(value: object) -> int:
    if value is None:
        return 0
    if isinstance(value, int):
        return value
    print(value, file=sys.stderr)  # what the interpreter does with SystemExit("text")
    return 1


_RESET = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def _children_get_default_signals() -> Iterator[None]:
    """Children start with SIGINT, SIGTERM and SIGHUP at their defaults, however this
    process was started. An ignored signal stays ignored across ``exec`` (a background job
    ignores SIGINT, ``nohup`` SIGHUP) and a handled one becomes the default, so the ignored
    ones are handled, by a no-op, while a child starts. (Only the main thread can change
    handlers; elsewhere children inherit what there is.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    ignored = [s for s in _RESET if signal.getsignal(s) == signal.SIG_IGN]
    for sig in ignored:
        signal.signal(sig, _no_op)
    try:
        yield
    finally:
        for sig in ignored:
            signal.signal(sig, signal.SIG_IGN)


def _no_op(signum: int, frame: FrameType | None) -> None:
    """A handler that does nothing (a signal while a child starts stays ignored)."""


def _environment(plan: Plan) -> dict[str, str]:
    env = dict(os.environ)
    paths = [str(REPO), *(str(p) for p in plan.python_path)]
    if env.get("PYTHONPATH"):
        paths.append(env["PYTHONPATH"])
    env["PYTHONPATH"] = os.pathsep.join(paths)
    return env


#: Runs a command as root without the capabilities that bypass file modes.
SETPRIV = ("setpriv", "--bounding-set=-dac_override,-dac_read_search", "--")


def unprivileged_prefix() -> tuple[tuple[str, ...], str | None]:
    """The words that run a command so file modes apply to it, or why that is impossible.
    A user other than root needs none."""
    if os.geteuid() != 0:
        return (), None
    if shutil.which("setpriv") is None:
        return (), "running as root without setpriv(1): root reads and writes mode-000 files"
    return SETPRIV, None


@dataclass(frozen=True)
class Limits:
    """What a command may take: seconds, and RSS in MB before the memory guard kills it."""

    timeout_s: float = 120.0
    memory_cap_mb: float = 3000.0


def run_process(step: Step, plan: Plan, folder: Path, logs: Path, limits: Limits) -> StepResult:
    """Run one step as ``python -m semfuse_cli`` in ``folder``; stdout and stderr go to
    files in ``logs``."""
    logs.mkdir(parents=True, exist_ok=True)
    out_path, err_path = logs / "stdout.txt", logs / "stderr.txt"
    env = _environment(plan)
    prefix = unprivileged_prefix()[0] if plan.unprivileged else ()
    start = time.perf_counter()
    with out_path.open("wb") as out, err_path.open("wb") as err:
        with _children_get_default_signals():
            proc = subprocess.Popen(
                [*prefix, sys.executable, "-m", "semfuse_cli", *step.args],
                cwd=folder,
                env=env,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=err,
                start_new_session=True,
            )
        status, rss_kb, timed_out, capped, unsent = _watch(
            proc, folder, step.triggers, start, limits
        )
    return StepResult(
        step.args,
        os.waitstatus_to_exitcode(status),
        out_path.read_text(errors="replace"),
        err_path.read_text(errors="replace"),
        time.perf_counter() - start,
        rss_mb=rss_kb / 1024.0,
        timed_out=timed_out,
        memory_capped=capped,
        unsent=unsent,
    )


def _watch(
    proc: subprocess.Popen[bytes],
    folder: Path,
    triggers: tuple[Trigger, ...],
    start: float,
    limits: Limits,
) -> tuple[int, int, bool, bool, list[str]]:
    """Wait for ``proc`` while sending its signals and guarding time and memory:
    (wait status, peak RSS in KB, timed out, killed at the memory cap, signals not sent).

    The peak is the command's own high-water mark (``VmHWM``, read as it runs): the
    ``ru_maxrss`` that ``wait4`` reports starts from this process's RSS at the fork, which
    ``exec`` does not reset.
    """
    pending = list(triggers)
    timed_out = capped = False
    peak_kb = 0
    while True:
        pid, status, _ = os.wait4(proc.pid, os.WNOHANG)
        if pid:
            proc.returncode = os.waitstatus_to_exitcode(status)
            unsent = [f"{signal.Signals(t.signal).name} ({t.when or t.after_s})" for t in pending]
            return status, peak_kb, timed_out, capped, unsent
        rss_kb, hwm_kb = _memory_kb(proc.pid)
        peak_kb = max(peak_kb, hwm_kb)
        elapsed = time.perf_counter() - start
        if pending and _due(pending[0], folder, elapsed):
            os.kill(proc.pid, pending.pop(0).signal)
        if not (timed_out or capped):
            if elapsed > limits.timeout_s:
                timed_out = True
                _kill_group(proc.pid)
            elif rss_kb > limits.memory_cap_mb * 1024:
                capped = True
                _kill_group(proc.pid)
        time.sleep(_POLL_S)


def _due(trigger: Trigger, folder: Path, elapsed: float) -> bool:
    if elapsed < trigger.after_s:
        return False
    return trigger.when is None or len(list(folder.glob(trigger.when))) >= trigger.count


def _memory_kb(pid: int) -> tuple[int, int]:
    """The current and the peak RSS of a running process (0, 0 once it has exited)."""
    values = {"VmRSS:": 0, "VmHWM:": 0}
    try:
        with open(f"/proc/{pid}/status", encoding="ascii", errors="replace") as f:
            for line in f:
                words = line.split()
                if words and words[0] in values:
                    values[words[0]] = int(words[1])
    except (OSError, IndexError, ValueError):
        pass
    return values["VmRSS:"], values["VmHWM:"]


def _kill_group(pid: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pid, signal.SIGKILL)


def run_in_process(step: Step, plan: Plan, folder: Path) -> StepResult:
    """Run one step through ``semfuse_cli.cli.main`` in this process, in ``folder``."""
    added = [str(p) for p in plan.python_path]
    sys.path[:0] = added
    cwd = Path.cwd()
    start = time.perf_counter()
    try:
        os.chdir(folder)
        code, out, err = run_main(list(step.args))
    finally:
        os.chdir(cwd)
        for entry in added:
            sys.path.remove(entry)
    return StepResult(step.args, code, out, err, time.perf_counter() - start)


# --------------------------------------------------------------------------- a case
USER_FILES = {
    "user_files/notes.txt": b"my notes\n",
    "user_files/flights/2021-06-09/points.csv": b"x,y,z\n1,2,3\n",
    "user_files/photo.jpg": bytes(range(256)) * 16,
}


def put_user_files(folder: Path) -> None:
    """A user's own files in the case folder, which no command may lose."""
    for rel, data in USER_FILES.items():
        path = folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)


def run_case(
    case: Case,
    assets: Assets,
    folder: Path,
    *,
    in_process: bool = False,
    limits: Limits = Limits(),
) -> Outcome:
    """Build the case in the empty ``folder``, run its steps and judge them (without the
    memory criterion, which needs a normal run's peak: see :func:`judge_memory`)."""
    outcome = Outcome(case.id, case.category, case.what)
    folder.mkdir(parents=True)
    put_user_files(folder)
    plan = case.build(assets, folder)
    outcome.notes.extend(plan.notes)
    if plan.unprivileged and not plan.skip:
        plan.skip = unprivileged_prefix()[1]
    if plan.skip:
        outcome.skipped = plan.skip
        return outcome
    try:
        _run_steps(plan, folder, outcome, in_process=in_process, limits=limits)
    finally:
        if plan.cleanup is not None:
            plan.cleanup()
    outcome.failures = _failures(outcome)
    return outcome


def _run_steps(
    plan: Plan, folder: Path, outcome: Outcome, *, in_process: bool, limits: Limits
) -> None:
    snapshot = checks.Snapshot.of(folder, exclude=plan.replaceable)
    runs_before = checks.run_folders(folder)
    logs = folder.parent / f".{folder.name}.logs"
    for index, step in enumerate(plan.steps):
        if in_process and not (plan.process or plan.unprivileged or step.triggers):
            result = run_in_process(step, plan, folder)
        else:
            if plan.timeout_s is not None:
                limits = replace(limits, timeout_s=min(limits.timeout_s, plan.timeout_s))
            result = run_process(step, plan, folder, logs / str(index), limits)
        outcome.steps.append(result)
        _judge_step(step, result, outcome)
        if step.killed:  # what the kill left is judged by the steps after it
            runs_before = checks.run_folders(folder)
    outcome.wall_s = sum(s.wall_s for s in outcome.steps)
    rss = [s.rss_mb for s in outcome.steps if s.rss_mb is not None]
    outcome.rss_mb = max(rss) if rss else None
    outcome.lost = snapshot.lost(folder)
    if not plan.steps[-1].killed:
        outcome.half_written = checks.half_written(folder, runs_before)
    stderr = "\n".join(s.stderr for s in outcome.steps)
    if plan.check is not None and (problem := plan.check(stderr)):
        outcome.wrong.append(problem)


def _judge_step(step: Step, result: StepResult, outcome: Outcome) -> None:
    two = step.args[:1] in (("export",), ("models",))
    words = " ".join(step.args[: 2 if two else 1]) or "semfuse"
    if checks.has_traceback(result.stderr):
        outcome.traceback = True
    if result.timed_out:
        outcome.wrong.append(f"{words}: timed out")
    if result.unsent:
        outcome.wrong.append(f"{words}: ended before {', '.join(result.unsent)} was sent")
    if step.killed:
        return
    if result.code not in step.expect:
        outcome.bad_exit.append(
            f"{words}: exit {result.code}, expected {'/'.join(map(str, sorted(step.expect)))}"
        )
    if result.code == 2:
        ok = checks.error_line_ok(result.stderr)
        outcome.error_line = ok if outcome.error_line is None else outcome.error_line and ok


def _failures(outcome: Outcome) -> list[str]:
    failed = []
    if outcome.traceback:
        failed.append("traceback")
    if outcome.bad_exit:
        failed.append("exit")
    if outcome.error_line is False:
        failed.append("error-line")
    if outcome.half_written:
        failed.append("half-written")
    if outcome.lost:
        failed.append("lost")
    if outcome.wrong:
        failed.append("wrong")
    return failed


def judge_memory(outcome: Outcome, normal_mb: dict[str, float]) -> None:
    """Compare each step's peak RSS with a normal run's of the same command (``process``,
    ``info``, ...; the smallest for others) and add the ``memory`` failure above
    :data:`RSS_LIMIT_MB` or where the guard killed a step."""
    deltas = []
    for result in outcome.steps:
        if result.rss_mb is None or not normal_mb:
            continue
        command = result.args[0] if result.args else ""
        deltas.append(result.rss_mb - normal_mb.get(command, min(normal_mb.values())))
    if not deltas:
        return
    outcome.rss_delta_mb = max(deltas)
    capped = any(s.memory_capped for s in outcome.steps)
    if (outcome.rss_delta_mb > RSS_LIMIT_MB or capped) and "memory" not in outcome.failures:
        outcome.failures.append("memory")


def remove_case_folder(folder: Path) -> None:
    """Delete a finished case's folder and its logs (a full file system is unmounted by
    its case first)."""
    for path in (folder, folder.parent / f".{folder.name}.logs"):
        shutil.rmtree(path, ignore_errors=True)
