"""The CLI's one error path: usage errors and bad values are `semfuse: error:` with exit 2,
interrupts exit 130, and no traceback."""

from __future__ import annotations

from pathlib import Path

import pytest

from semfuse_cli.cli import _click_exception_types, main

SAMPLE = Path(__file__).resolve().parents[2] / "sample_logs" / "urban_flight.mcap"


def _run(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    with pytest.raises(SystemExit) as done:
        main(args)
    out = capsys.readouterr()
    return int(done.value.code or 0), out.out, out.err


@pytest.mark.parametrize(
    ("args", "usage", "message"),
    [
        ([], "Usage: semfuse [OPTIONS] COMMAND", "a command is missing. `semfuse --help`"),
        (["process", "--bogus"], "Usage: semfuse process", "No such option: --bogus"),
        (["info"], "Usage: semfuse info", "Missing argument"),
        (["export"], "Usage: semfuse export", "a command is missing"),
        (["export", "map"], "Usage: semfuse export map", "Missing argument"),
        (["models"], "Usage: semfuse models", "a command is missing"),
        (["simulate"], "Usage: semfuse simulate", "Missing argument"),
        (["frobnicate"], "Usage: semfuse [OPTIONS]", "No such command 'frobnicate'"),
        (["process", "x.mcap", "--max-scans", "abc"], "Usage:", "Invalid value for '--max-scans'"),
        (["models", "check", "m.onnx", "--runs", "0"], "Usage:", "Invalid value for '--runs'"),
        # click's parser gives this one no context, hence no usage line
        (["process", "x.mcap", "-o"], None, "Option '-o' requires an argument"),
    ],
)
def test_usage_errors_are_a_usage_line_and_one_error_line(
    args: list[str], usage: str | None, message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = _run(args, capsys)
    lines = err.splitlines()
    assert code == 2 and out == ""
    if usage is None:
        assert len(lines) == 1
    else:
        assert len(lines) == 2 and lines[0].startswith(usage)
    assert lines[-1].startswith("semfuse: error: ") and message in lines[-1]
    assert lines[-1].endswith("--help` shows the usage.")


def test_the_usage_error_class_is_the_one_typer_raises() -> None:
    import typer.main

    click_module = getattr(typer.main, "_click", None) or typer.main.click  # type: ignore[attr-defined]
    assert click_module.exceptions.ClickException in _click_exception_types()


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--start", "nan"], r"--start must be a number of seconds from 0 to 1e\+09"),
        (["--end", "inf"], r"--end must be a number of seconds from 0 to 1e\+09"),
        (["--start", "-1"], "--start must be a number of seconds"),
        (["--end", "1e300"], "--end must be a number of seconds"),
        (["--max-scans", "-3"], r"--max-scans must be >= 1, got -3"),
        (["--max-scans", "0"], r"--max-scans must be >= 1, got 0"),
        (["--start", "5", "--end", "2"], r"--end \(2.0 s\) must be after --start \(5.0 s\)"),
    ],
)
def test_bad_process_values_are_one_line(
    tmp_path: Path, options: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    import re

    code, _, err = _run(["process", str(SAMPLE), "-o", str(tmp_path / "run"), *options], capsys)
    assert code == 2 and err.count("\n") == 1 and err.startswith("semfuse: error: ")
    assert re.search(message, err)
    assert not (tmp_path / "run").exists()


def test_an_interrupt_exits_130(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def interrupted(*args: object) -> None:
        raise KeyboardInterrupt

    monkeypatch.setattr("semfuse_cli.logs.inspect.summarize_log", interrupted)
    code, _, err = _run(["info", str(SAMPLE)], capsys)
    assert code == 130 and err == "semfuse: interrupted\n"


def test_help_and_version_exit_0(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = _run(["--help"], capsys)
    assert code == 0 and "Usage: semfuse" in out and err == ""
    code, out, _ = _run(["--version"], capsys)
    assert code == 0 and out.startswith("semfuse ")
    code, out, _ = _run(["process", "--help"], capsys)
    assert code == 0 and "--skip-corrupt" in out


def test_an_unexpected_exception_is_one_line(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    def broken(**_: object) -> None:
        raise ValueError("boom")

    monkeypatch.setattr("semfuse_cli.models.catalog.list_models", broken)
    monkeypatch.delenv("SEMFUSE_TRACEBACK", raising=False)
    with pytest.raises(SystemExit) as done:
        main(["models", "list"])
    err = capsys.readouterr().err
    assert done.value.code == 2
    assert err.strip().splitlines() == [
        "semfuse: error: unexpected ValueError: boom (this is a bug in semfuse; rerun with "
        "SEMFUSE_TRACEBACK=1 for the traceback and report it)"
    ]


@pytest.mark.parametrize("name", ["SIGTERM", "SIGHUP"])
def test_sigterm_and_sighup_stop_any_command_with_130(
    name: str, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    import os
    import signal

    signum = getattr(signal, name)
    before = signal.getsignal(signum)
    # as a shell starts it; an ignored signal (CI's or nohup's SIGHUP) stays ignored, by design
    signal.signal(signum, signal.SIG_DFL)

    def terminated(**_: object) -> None:
        os.kill(os.getpid(), signum)  # arrives while the command runs (or loads)
        raise AssertionError("the signal did not stop the command")

    monkeypatch.setattr("semfuse_cli.models.catalog.list_models", terminated)
    try:
        with pytest.raises(SystemExit) as done:
            main(["models", "list"])
        assert signal.getsignal(signum) == signal.SIG_DFL  # the previous handler is back
    finally:
        signal.signal(signum, before)
    assert done.value.code == 130
    assert capsys.readouterr().err.strip() == "semfuse: interrupted"
