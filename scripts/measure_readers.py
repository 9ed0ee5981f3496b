"""Measure semfuse's log readers against the ``mcap`` and ``rosbags`` libraries' readers.

Two parts, printed as Markdown tables:

- **Speed** on the benchmark flight (an indexed, zstd-chunked ros2-profile MCAP): the raw
  messages (no deserialization, which all readers share) of the topic set of pass 1 of
  ``semfuse process`` (odometry, TF, camera infos) and of pass 2 (LiDAR, colour, depth,
  thermal), CRCs checked, by semfuse's chunk walk (``logs/_mcap_chunks.py``; pass 1 with
  partial chunks, as ``process`` reads it), the ``mcap`` library's seeking reader
  (``make_reader(..., validate_crcs=True).iter_messages(log_time_order=True)``), its
  non-seeking reader (file order) and rosbags' ``AnyReader``. CPU seconds of this process
  and their ratio to semfuse's, in one run: the ratios are what carry over to another
  machine or load.
- **Damage**: the fault campaign's base flight (``scripts/faults/assets.py``: 0.5 s,
  reduced sensors) as MCAP and as an lz4 ROS 1 bag, each truncated, with a corrupt chunk
  (bits flipped) and with a zeroed 4 KiB block. Per reader: the error without
  ``--skip-corrupt`` (semfuse: ``open_log``, ``mcap_library=True`` for MCAP as ``process``
  opens it) and the messages read with it (a library reader: the messages it yields before
  it raises).

    PYTHONPATH=. python scripts/measure_readers.py --flight build/bench/bench_flight.mcap

The flight is made once with ``python scripts/bench/bench_sim.py --keep FLIGHT`` (or by
``scripts/bench/bench_process.py``); ``--work`` holds the damaged copies.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

from mcap.reader import NonSeekingReader, make_reader
from rosbags.highlevel import AnyReader

from semfuse_cli.errors import SemfuseError
from semfuse_cli.logs import open_log
from semfuse_cli.logs._damage import READ_ERRORS, describe
from semfuse_cli.logs._mcap_chunks import indexed_messages
from semfuse_cli.logs._typestores import ros2_store

sys.path.insert(0, str(Path(__file__).resolve().parent))
from faults import mutate
from faults.assets import Assets

ROOT = Path(__file__).resolve().parents[1]
FLIGHT = ROOT / "build" / "bench" / "bench_flight.mcap"
PASS1_TYPES = ("Odometry", "TFMessage", "CameraInfo", "PoseStamped", "TransformStamped")
PASS2_TYPES = ("PointCloud2", "Image", "CompressedImage")

#: What a reader raises on damage: the libraries' errors, semfuse's.
_STOPS: tuple[type[BaseException], ...] = (*READ_ERRORS, SemfuseError)

#: A reader's raw messages: ``(path, topics or None)`` -> ``(topic, payload length)``.
RawReader = Callable[[Path, Sequence[str] | None], Iterator[tuple[str, int]]]


def _ours(partial: bool) -> RawReader:
    def read(path: Path, topics: Sequence[str] | None) -> Iterator[tuple[str, int]]:
        with path.open("rb") as f:
            summary = make_reader(f).get_summary()
            items = indexed_messages(
                f, summary, topics, None, None, check_crcs=True, partial=partial
            )
            for _, channel, message in items:
                yield channel.topic, len(message.data)

    return read


def _mcap_seeking(path: Path, topics: Sequence[str] | None) -> Iterator[tuple[str, int]]:
    with path.open("rb") as f:
        reader = make_reader(f, validate_crcs=True)
        for _, channel, message in reader.iter_messages(topics, log_time_order=True):
            yield channel.topic, len(message.data)


def _mcap_linear(path: Path, topics: Sequence[str] | None) -> Iterator[tuple[str, int]]:
    with path.open("rb") as f:
        reader = NonSeekingReader(f, validate_crcs=True)
        for _, channel, message in reader.iter_messages(topics, log_time_order=False):
            yield channel.topic, len(message.data)


def _rosbags(path: Path, topics: Sequence[str] | None) -> Iterator[tuple[str, int]]:
    with AnyReader([path], default_typestore=ros2_store()) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, _, data in reader.messages(connections=conns):
            yield conn.topic, len(data)


def _semfuse(path: Path, topics: Sequence[str] | None) -> Iterator[tuple[str, int]]:
    """``open_log`` as ``process`` opens a log (strict: no ``--skip-corrupt``)."""
    with open_log(path, mcap_library=path.suffix == ".mcap") as log:
        for stamp_topic, _ in log.stamps(topics):
            yield stamp_topic, 0


MCAP_READERS: dict[str, RawReader] = {
    "semfuse chunk walk": _ours(partial=False),
    "mcap make_reader (seeking)": _mcap_seeking,
    "mcap NonSeekingReader": _mcap_linear,
    "rosbags AnyReader": _rosbags,
}


def topic_sets(path: Path) -> dict[str, list[str]]:
    """Pass 1's and pass 2's topics of a log, by message type."""
    with open_log(path, mcap_library=True) as log:
        types = {t: s.msgtype.rsplit("/", 1)[-1] for t, s in log.topics.items()}
    return {
        "pass 1": sorted(t for t, m in types.items() if m in PASS1_TYPES),
        "pass 2": sorted(t for t, m in types.items() if m in PASS2_TYPES),
    }


def _timed(read: RawReader, path: Path, topics: Sequence[str]) -> tuple[float, float, int, int]:
    """CPU and wall seconds, messages and payload bytes of one read."""
    cpu, wall = time.process_time(), time.perf_counter()
    count = size = 0
    for _, n in read(path, topics):
        count += 1
        size += n
    return time.process_time() - cpu, time.perf_counter() - wall, count, size


def speed(path: Path) -> list[str]:
    """The speed table's rows."""
    with path.open("rb") as f:  # once, so that every reader finds the file in the page cache
        while f.read(1 << 24):
            pass
    rows = [
        "| topics | reader | messages | payload MB | CPU s | wall s | CPU / semfuse |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    print("\n".join(rows), flush=True)
    for label, topics in topic_sets(path).items():
        readers = dict(MCAP_READERS)
        if label == "pass 1":
            readers = {"semfuse chunk walk, partial chunks": _ours(partial=True), **readers}
        base: float | None = None
        for name, read in readers.items():
            cpu, wall, count, size = _timed(read, path, topics)
            base = cpu if base is None else base
            rows.append(
                f"| {label} | {name} | {count} | {size / 1e6:.0f} | {cpu:.2f} | {wall:.2f} "
                f"| {cpu / base:.2f} |"
            )
            print(rows[-1], flush=True)
    return rows


# --------------------------------------------------------------------------- damage
def _mcap_damages() -> dict[str, Callable[[Path], None]]:
    def chunk(path: Path) -> mutate.Chunk:
        chunks = mutate.mcap_layout(path).chunks
        return chunks[len(chunks) // 2]

    def flip(path: Path) -> None:
        c = chunk(path)
        mutate.flip_bits(path, c.records, c.end, 8, seed=c.start)

    return {
        "truncated at 50 %": lambda p: mutate.truncate_fraction(p, 0.5),
        "corrupt middle chunk (8 bits flipped)": flip,
        "zeroed 4 KiB in the middle chunk": lambda p: mutate.zero(p, chunk(p).records + 1000, 4096),
    }


def _bag_damages() -> dict[str, Callable[[Path], None]]:
    def flip(path: Path) -> None:
        size = path.stat().st_size
        mutate.flip_bits(path, size // 2, size // 2 + 20000, 8, seed=5)

    return {
        "truncated at 50 %": lambda p: mutate.truncate_fraction(p, 0.5),
        "corrupt middle chunk (8 bits flipped)": flip,
        "zeroed 4 KiB in the middle": lambda p: mutate.zero(p, p.stat().st_size // 2, 4096),
    }


def _count(read: RawReader, path: Path) -> tuple[int, str]:
    """Messages a reader yields before it stops, and its error (``-`` for none)."""
    count = 0
    try:
        for _ in read(path, None):
            count += 1
    except _STOPS as err:
        text = describe(err).replace(f"{path.parent}/", "")  # the name, not the temp folder
        return count, f"{type(err).__name__}: {text}"
    return count, "-"


def _recovered(path: Path) -> tuple[int, str]:
    """Messages semfuse reads with ``--skip-corrupt`` (deserialized), and its damage note."""
    with open_log(path, mcap_library=path.suffix == ".mcap", skip_corrupt=True) as log:
        count = sum(1 for _ in log.messages())
        return count, log.damage or "-"


def damage(work: Path) -> list[str]:
    """The damage table's rows."""
    assets = Assets(work / "assets")
    bases = {"MCAP": assets.flight("mcap"), "ROS 1 bag (lz4)": assets.bag("lz4")}
    rows = [
        "| log | damage | reader | messages read | error without --skip-corrupt |",
        "|---|---|---|---:|---|",
    ]
    print("\n".join(rows), flush=True)
    for kind, base in bases.items():
        whole = sum(s.count for s in _topics(base))
        rows.append(f"| {kind} | none | every reader | {whole} | - |")
        print(rows[-1], flush=True)
        damages = _mcap_damages() if kind == "MCAP" else _bag_damages()
        for name, hurt in damages.items():
            path = work / str(len(rows)) / f"damaged{base.suffix}"
            path.parent.mkdir()
            path.write_bytes(base.read_bytes())
            hurt(path)
            rows.extend(_damage_rows(kind, name, path))
    return rows


def _topics(path: Path) -> list[Any]:
    with open_log(path) as log:
        return list(log.topics.values())


def _damage_rows(kind: str, name: str, path: Path) -> list[str]:
    readers: dict[str, RawReader] = {"semfuse": _semfuse}
    if kind == "MCAP":
        readers.update({k: v for k, v in MCAP_READERS.items() if k != "semfuse chunk walk"})
    else:
        readers["rosbags AnyReader"] = _rosbags
    rows = []
    for reader, read in readers.items():
        count, error = _count(read, path)
        if reader == "semfuse":
            count, _ = _recovered(path)
        label = "semfuse --skip-corrupt" if reader == "semfuse" else reader
        rows.append(f"| {kind} | {name} | {label} | {count} | {error} |")
        print(rows[-1], flush=True)
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--flight", type=Path, default=FLIGHT, help="the benchmark flight")
    parser.add_argument("--work", type=Path, default=None, help="for the damaged copies")
    parser.add_argument("--no-speed", action="store_true", help="only the damage table")
    args = parser.parse_args()
    load = os.getloadavg()
    print(f"load average: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, {os.cpu_count()} cores")
    if not args.no_speed:
        if not args.flight.is_file():
            print(f"no benchmark flight at {args.flight}: make it with bench_sim.py --keep")
            return 1
        print(f"\nspeed, {args.flight.name} ({args.flight.stat().st_size / 1e9:.2f} GB)\n")
        speed(args.flight)
    print("\ndamage, the fault campaign's base flight\n")
    with tempfile.TemporaryDirectory(dir=args.work) as tmp:
        damage(Path(tmp))
    return 0


if __name__ == "__main__":
    sys.exit(main())
