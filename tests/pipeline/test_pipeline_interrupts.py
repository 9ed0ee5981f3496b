"""Ctrl-C deferred to the end of a critical block (a scan entering the map)."""

from __future__ import annotations

import signal
import threading

import pytest

from semfuse_cli.pipeline.interrupts import DeferredInterrupt

pytestmark = pytest.mark.skipif(not hasattr(signal, "raise_signal"), reason="raises SIGINT")


def test_ctrl_c_inside_a_critical_block_is_raised_at_its_end() -> None:
    done = []
    with DeferredInterrupt() as guard:
        assert guard.installed
        with pytest.raises(KeyboardInterrupt), guard.critical():
            signal.raise_signal(signal.SIGINT)
            done.append("after the signal")  # the block goes on
            with guard.critical():  # nested: raised at the outermost end only
                done.append("nested")
            done.append("end of block")
        assert done == ["after the signal", "nested", "end of block"]
        with guard.critical():  # nothing pending any more
            done.append("next block")
        with pytest.raises(KeyboardInterrupt):  # outside a block: at once
            signal.raise_signal(signal.SIGINT)
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


def test_an_error_inside_the_block_is_not_masked() -> None:
    guard = DeferredInterrupt()
    with guard, pytest.raises(ValueError, match="own error"), guard.critical():
        signal.raise_signal(signal.SIGINT)
        raise ValueError("own error")


def test_nothing_is_installed_off_the_main_thread_or_over_another_handler() -> None:
    seen: list[bool] = []

    def worker() -> None:
        with DeferredInterrupt() as guard:
            seen.append(guard.installed)

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join()
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with DeferredInterrupt() as guard:
            seen.append(guard.installed)
            with guard.critical():
                pass
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGINT, previous)
    assert seen == [False, False]
