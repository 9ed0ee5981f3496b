"""Keep a stream of written files out of the operating system's page cache.

``semfuse process`` writes one labeled PLY per scan (about 6 MB at 131k points with
scores: 3.6 GB for a 60 s flight) and never reads them back. By default the kernel keeps
every written page cached, so a long run grows the page cache by its whole output,
evicting what other programs had there, and each new page costs the kernel a fresh frame
(several times the system time of a write whose pages are released behind the writer).

:class:`ReleaseBehind` advises the kernel (``posix_fadvise(POSIX_FADV_DONTNEED)``) twice
per file: right after writing, which starts the write-back of its dirty pages without
waiting for it, and ``lag`` files later, when those pages are clean and can be dropped.
Advice never discards data: dirty pages are written back first, and a page still under
write-back stays cached. Where ``posix_fadvise`` is missing (macOS, Windows) it does
nothing.
"""

from __future__ import annotations

import os
from collections import deque
from pathlib import Path

#: Files written after a file before its pages are dropped (write-back has had time).
LAG = 4


def release(path: str | Path) -> bool:
    """Advise the kernel to write back and drop ``path``'s cached pages; False where the
    platform has no such advice or the file cannot be opened (nothing changes then)."""
    advise = getattr(os, "posix_fadvise", None)
    if advise is None:
        return False
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return False
    try:
        advise(fd, 0, 0, os.POSIX_FADV_DONTNEED)
    except OSError:
        return False
    finally:
        os.close(fd)
    return True


class ReleaseBehind:
    """Releases the page cache of files written one after another, ``lag`` files behind.

    Example::

        behind = ReleaseBehind()
        for scan in scans:
            behind.written(write_cloud(scan))   # each file once it is complete
        behind.flush()                          # the last ``lag`` files too
    """

    def __init__(self, lag: int = LAG) -> None:
        self.lag = max(0, lag)
        self._pending: deque[Path] = deque()

    def written(self, path: str | Path) -> None:
        """``path`` is complete: start its write-back; drop the file ``lag`` files back."""
        release(path)
        self._pending.append(Path(path))
        while len(self._pending) > self.lag:
            release(self._pending.popleft())

    def flush(self) -> None:
        """Advise on every pending file now (at the end of a run)."""
        while self._pending:
            release(self._pending.popleft())
