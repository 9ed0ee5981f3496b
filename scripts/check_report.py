"""Check a run's report.html in headless Chromium (Debian's ``chromium`` package).

    python scripts/check_report.py runs/urban_flight [--screenshot shot.png] [--require]

Loads the page from a probe copy beside it (the same page with a checking script added,
removed afterwards) and reports: console messages and failed loads (there must be none),
the size of every image (each must have one), and whether the first video plays (its
``currentTime`` advances). ``--screenshot`` also saves a picture of the page. Without
Chromium it says so and exits 0 (``--require``: exits 1).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

BROWSERS = ("chromium", "chromium-browser", "google-chrome")
PROBE = ".report_check.html"
_RESULT = re.compile(r'<pre id="semfuse-check">(.*?)</pre>', re.S)
_HEAD = """<script>window.__errors=[];window.addEventListener('error',function(e){
window.__errors.push(String(e.message||(e.target&&(e.target.src||e.target.currentSrc))))},true);
</script>"""
_TAIL = """<pre id="semfuse-check">pending</pre><script>(function(){
var out=document.getElementById('semfuse-check');
function report(played){var imgs=[].slice.call(document.images).map(function(i){
return [i.naturalWidth,i.naturalHeight];});
out.textContent=JSON.stringify({images:imgs,videos:document.querySelectorAll('video').length,
played:played,errors:window.__errors});}
var v=document.querySelector('video');
window.addEventListener('load',function(){
if(!v){report(null);return;}
v.muted=true;var t0=v.currentTime;
v.play().then(function(){setTimeout(function(){report(v.currentTime-t0);},1500);},
function(e){window.__errors.push('play: '+e);report(0);});});})();</script>"""


@dataclass
class ReportCheck:
    """What Chromium saw: image sizes, whether a video played, console lines."""

    images: list[tuple[int, int]] = field(default_factory=list)
    videos: int = 0
    played_s: float | None = None
    errors: list[str] = field(default_factory=list)
    console: list[str] = field(default_factory=list)
    screenshot: Path | None = None

    @property
    def ok(self) -> bool:
        sized = all(w > 0 and h > 0 for w, h in self.images)
        plays = self.videos == 0 or (self.played_s or 0.0) > 0.1
        return bool(self.images) and sized and plays and not self.errors and not self.console


def find_chromium() -> str | None:
    """The first Chromium-like browser on PATH."""
    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    return None


def _browser(chromium: str, *args: str, timeout: float) -> subprocess.CompletedProcess[str]:
    flags = ["--headless", "--disable-gpu", "--hide-scrollbars", "--mute-audio"]
    if os.geteuid() == 0:  # Chromium's sandbox refuses to run as root
        flags.append("--no-sandbox")
    return subprocess.run(
        [chromium, *flags, *args],
        capture_output=True,
        text=True,
        timeout=timeout,
        check=False,
    )


def check_report(
    run_dir: Path, chromium: str, *, screenshot: Path | None = None, timeout: float = 60.0
) -> ReportCheck:
    """Load ``run_dir/report.html`` in headless Chromium (see the module doc)."""
    page = run_dir / "report.html"
    text = page.read_text(encoding="utf-8")
    probe = run_dir / PROBE
    probe.write_text(
        text.replace("<head>", "<head>" + _HEAD, 1).replace("</body>", _TAIL + "</body>", 1),
        encoding="utf-8",
    )
    try:
        done = _browser(
            chromium,
            "--autoplay-policy=no-user-gesture-required",
            "--enable-logging=stderr",
            "--v=0",
            "--virtual-time-budget=10000",
            "--dump-dom",
            probe.resolve().as_uri(),
            timeout=timeout,
        )
    finally:
        probe.unlink(missing_ok=True)
    found = _RESULT.search(done.stdout)
    if found is None:
        raise RuntimeError(f"Chromium printed no result (exit {done.returncode}): {done.stderr}")
    data = json.loads(found.group(1))
    check = ReportCheck(
        images=[(int(w), int(h)) for w, h in data["images"]],
        videos=int(data["videos"]),
        played_s=data["played"],
        errors=[str(e) for e in data["errors"]],
        console=[line for line in done.stderr.splitlines() if "CONSOLE" in line],
    )
    if screenshot is not None:
        _browser(
            chromium,
            f"--screenshot={screenshot.resolve()}",
            "--window-size=1200,3000",
            page.resolve().as_uri(),
            timeout=timeout,
        )
        check.screenshot = screenshot if screenshot.is_file() else None
    return check


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("run", type=Path, help="a run folder with report.html")
    parser.add_argument("--screenshot", type=Path, help="save a picture of the page here")
    parser.add_argument("--require", action="store_true", help="fail without Chromium")
    args = parser.parse_args(argv)
    chromium = find_chromium()
    if chromium is None:
        print("check_report: no Chromium on PATH (apt-get install chromium); skipped")
        return 1 if args.require else 0
    check = check_report(args.run, chromium, screenshot=args.screenshot)
    print(
        f"images {check.images}, videos {check.videos}, played {check.played_s} s, "
        f"errors {check.errors}, console {check.console}"
        + (f", screenshot {check.screenshot}" if check.screenshot else "")
    )
    print("report.html: ok" if check.ok else "report.html: FAILED")
    return 0 if check.ok else 1


if __name__ == "__main__":
    sys.exit(main())
