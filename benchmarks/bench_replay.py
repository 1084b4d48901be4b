"""Size and speed of the HTML replay: file size, load time and playing frame rate in headless Chromium.

A script, not a test: ``python benchmarks/bench_replay.py [--duration S] [--record-every K]``.
Each case runs with :class:`safewing.replay.ReplayRecorder`, writes ``replay.html`` and opens it
from ``file://`` in Debian's chromium (``/usr/bin/chromium``, through Playwright; every request
other than the file is aborted and counted). Load time: ``performance.now()`` when the page is
ready (data decoded, first frame drawn), i.e. since navigation start. Frame rate: the page plays,
looping, with an aircraft selected, fast enough that every animation frame shows a new recorded
state; ``requestAnimationFrame`` callbacks and the page's own draws are counted over
``--seconds`` in the page (the load average is printed: the figures depend on it).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from safewing.replay import ReplayRecorder, write_replay
from safewing.scenarios import load_scenario
from safewing.sim import simulate

#: (label, scenario, overrides, simulated seconds)
CASES = [
    ("20 aircraft, circle-20 (full run)", "circle-20", [], 120.0),
    ("200 aircraft, circle r=1500 m", "circle-200", ["formation.radius=1500"], 30.0),
    (
        "1000 aircraft, random 15 km box",
        "random-100",
        ["formation.count=1000", "formation.size=15000", "formation.min_spacing=330"],
        10.0,
    ),
]
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
        "--disable-component-update", "--disable-sync", "--no-first-run"]  # fmt: skip

COUNT_FRAMES = """async (ms) => {
    const replay = window.safewingReplay;
    const meta = replay.meta;
    replay.select(Math.floor(meta.count / 2));
    // Fast enough that every animation frame shows a new recorded state; looping.
    replay.setSpeed(1.25 * 60 * meta.dt * meta.recordEvery * meta.stride);
    replay.setLoop(true);
    replay.seek(0);
    replay.play();
    const draws = replay.drawCount;
    let ticks = 0;
    const start = performance.now();
    await new Promise((done) => {
        const tick = (now) => { ticks++; if (now - start < ms) requestAnimationFrame(tick); else done(); };
        requestAnimationFrame(tick);
    });
    const seconds = (performance.now() - start) / 1000;
    replay.pause();
    return [ticks / seconds, (replay.drawCount - draws) / seconds, replay.frame];
}"""


def _only(url: str, foreign: list[str]):
    """A route handler that lets the file through and aborts (and logs) anything else."""

    def handle(route):
        if route.request.url == url:
            route.continue_()
        else:
            foreign.append(route.request.url)
            route.abort()

    return handle


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds of every case")
    parser.add_argument("--record-every", type=int, default=10)
    parser.add_argument("--seconds", type=float, default=5.0, help="playing time measured per case")
    parser.add_argument("--chromium", default="/usr/bin/chromium")
    args = parser.parse_args()
    from playwright.sync_api import sync_playwright

    folder = Path(tempfile.mkdtemp(prefix="bench-replay-"))
    print(f"{'case':34s} {'frames':>6s} {'pairs':>8s} {'MB':>7s} {'write s':>7s} {'load s':>7s} "
          f"{'rAF/s':>6s} {'draws/s':>7s} {'requests':>8s}")  # fmt: skip
    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=args.chromium, args=ARGS)
        for label, source, overrides, duration in CASES:
            duration = args.duration or duration
            scenario = load_scenario(source, overrides + [f"sim.duration={duration}"])
            result = simulate(scenario, record_every=args.record_every, recorders=[ReplayRecorder()])
            path = folder / f"{scenario.name}-{scenario.count}.html"
            start = time.perf_counter()
            write_replay(result, path)
            written = time.perf_counter() - start
            page = browser.new_page(viewport={"width": 1400, "height": 900})
            url = path.resolve().as_uri()
            foreign: list[str] = []
            page.route("**/*", _only(url, foreign))
            page.goto(url)
            page.wait_for_function("window.safewingReplay && safewingReplay.ready", timeout=120_000)
            load_s = page.evaluate("safewingReplay.loadMs") / 1000
            raf, draws, _ = page.evaluate(COUNT_FRAMES, args.seconds * 1000)
            frames = page.evaluate("safewingReplay.frameCount")
            pairs = len(result.extras["replay.h"])
            size = path.stat().st_size / 1e6
            print(f"{label:34s} {frames:6d} {pairs:8d} {size:7.2f} {written:7.2f} {load_s:7.2f} "
                  f"{raf:6.1f} {draws:7.1f} {len(foreign):8d}")  # fmt: skip
            page.close()
        browser.close()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
