"""Benchmark: reading and decoding the three real Ouster OS-1-128 scans into frames.

Target (issue 2): decoding the three scans takes under 0.2 s together.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from semfuse_cli.logs import decode_message, open_log

REAL = Path(__file__).resolve().parents[2].parent / "shared" / "real"
LOG = REAL / "ouster_os1_128_urban.mcap"
REPEATS = 5


def main() -> int:
    if not LOG.exists():
        print(f"logs: skipped, {LOG} not found")
        return 0
    best_read = best_decode = float("inf")
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        with open_log(LOG) as log:
            messages = list(log.messages(topics=["/ouster/points"]))
        t1 = time.perf_counter()
        scans = [decode_message(m) for m in messages]
        t2 = time.perf_counter()
        best_read, best_decode = min(best_read, t1 - t0), min(best_decode, t2 - t1)
    assert len(scans) == 3
    print(f"ouster_3_scans_read_deserialize: {best_read * 1e3:.1f} ms")
    print(f"ouster_3_scans_decode_to_frames: {best_decode * 1e3:.1f} ms")
    print(f"ouster_3_scans_total: {(best_read + best_decode) * 1e3:.1f} ms (target < 200 ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
