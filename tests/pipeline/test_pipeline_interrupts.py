"""SIGINT, SIGTERM and SIGHUP deferred to the end of a critical block (a scan entering the
map), with handlers of their own whatever the process inherited (a background job starts
with SIGINT ignored, nohup with SIGHUP ignored)."""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator

import pytest

from semfuse_cli.pipeline.interrupts import SIGNALS, DeferredInterrupt, Interrupted

pytestmark = pytest.mark.skipif(
    not hasattr(signal, "raise_signal") or not hasattr(signal, "SIGHUP"), reason="POSIX signals"
)


@pytest.fixture(autouse=True)
def handlers() -> Iterator[None]:
    """Whatever the test sets, the runner's own handlers come back after it."""
    saved = {s: signal.getsignal(s) for s in SIGNALS}
    yield
    for s, handler in saved.items():
        signal.signal(s, handler)


@pytest.mark.parametrize("signum", SIGNALS, ids=[s.name for s in SIGNALS])
def test_a_signal_inside_a_critical_block_is_raised_at_its_end(signum: signal.Signals) -> None:
    def before(s: int, f: object) -> None:  # a known previous handler, restored at the end
        raise AssertionError("the guard's handler was not in place")

    signal.signal(signum, before)
    done = []
    with DeferredInterrupt() as guard:
        assert guard.installed
        with pytest.raises(Interrupted) as caught, guard.critical():
            signal.raise_signal(signum)
            done.append("after the signal")  # the block goes on
            with guard.critical():  # nested: raised at the outermost end only
                done.append("nested")
            done.append("end of block")
        assert caught.value.signal_name == signum.name
        assert isinstance(caught.value, KeyboardInterrupt)
        assert done == ["after the signal", "nested", "end of block"]
        with guard.critical():  # nothing pending any more
            done.append("next block")
        with pytest.raises(Interrupted):  # outside a block: at once
            signal.raise_signal(signum)
    assert signal.getsignal(signum) is before


def test_an_error_inside_the_block_is_not_masked() -> None:
    guard = DeferredInterrupt()
    with guard, pytest.raises(ValueError, match="own error"), guard.critical():
        signal.raise_signal(signal.SIGINT)
        raise ValueError("own error")


def test_an_ignored_sigint_is_handled_and_nohups_sighup_stays_ignored() -> None:
    """A background job of a script starts with SIGINT ignored: `kill -INT` still stops the
    run cleanly. nohup ignores SIGHUP so that the run survives the terminal: it stays so."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    with DeferredInterrupt() as guard:
        assert signal.getsignal(signal.SIGHUP) is signal.SIG_IGN
        signal.raise_signal(signal.SIGHUP)  # nothing happens
        with pytest.raises(Interrupted, match="SIGINT"):
            signal.raise_signal(signal.SIGINT)
        with pytest.raises(Interrupted, match="SIGTERM"), guard.critical():
            signal.raise_signal(signal.SIGTERM)
    assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_nothing_is_installed_off_the_main_thread() -> None:
    seen: list[bool] = []

    def worker() -> None:
        with DeferredInterrupt() as guard:
            seen.append(guard.installed)
            with guard.critical():
                pass

    before = {s: signal.getsignal(s) for s in SIGNALS}
    thread = threading.Thread(target=worker)
    thread.start()
    thread.join()
    assert seen == [False]
    assert {s: signal.getsignal(s) for s in SIGNALS} == before
