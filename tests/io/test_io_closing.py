"""``Closing``: what leaving a ``with`` block calls, by how the block ended."""

from __future__ import annotations

import pytest

from semfuse_cli.io.closing import Closing


class _Reader(Closing):
    """Records the calls; ``abort`` is the default (``close``)."""

    def __init__(self) -> None:
        self.calls: list[str] = []

    def close(self) -> None:
        self.calls.append("close")


class _Writer(_Reader):
    def abort(self) -> None:
        self.calls.append("abort")


class _KeepingWriter(_Writer):
    close_on_interrupt = True


def test_a_block_that_ends_normally_closes() -> None:
    with _Writer() as writer:
        pass
    assert writer.calls == ["close"]


@pytest.mark.parametrize("error", [RuntimeError("boom"), KeyboardInterrupt()])
def test_an_exception_aborts_a_writer_and_closes_a_reader(error: BaseException) -> None:
    writer, reader = _Writer(), _Reader()
    with pytest.raises(type(error)), writer, reader:
        raise error
    assert writer.calls == ["abort"]
    assert reader.calls == ["close"]


def test_ctrl_c_keeps_what_a_keeping_writer_wrote() -> None:
    keeping = _KeepingWriter()
    with pytest.raises(KeyboardInterrupt), keeping:
        raise KeyboardInterrupt
    assert keeping.calls == ["close"]
    failed = _KeepingWriter()
    with pytest.raises(ValueError, match="bad"), failed:
        raise ValueError("bad")
    assert failed.calls == ["abort"]


def test_a_subclass_without_close_says_so() -> None:
    with pytest.raises(NotImplementedError), Closing():
        pass
