"""Benchmark of the web dashboard on a long study: Experiment 3 for 300 generations and 30
replicates (a real run, about a minute and a half on 2 cores), then the dashboard on it.

Prints the size and time of each kind of API answer (the largest of them is what the page
must swallow at once), and, with Debian's Chromium and Playwright, the page's load time
to a drawn arena and charts, and the time to switch to another replicate.
Run: .venv/bin/python benchmarks/dashboard.py [--generations 300] [--replicates 30] [--keep DIR]
"""

from __future__ import annotations

import shutil
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

from embevo.experiment.config import load_config, parse_config
from embevo.experiment.runner import Run
from embevo.monitor.dashboard.serving import Dashboard


def option(name: str, default: int) -> int:
    return int(sys.argv[sys.argv.index(name) + 1]) if name in sys.argv else default


def make_run(out: Path, generations: int, replicates: int) -> float:
    data = load_config("exp3").model_dump(mode="json")
    data["experiment"].update(generations=generations, replicates=replicates)
    run = Run.start(parse_config(data), out, force=True)
    start = time.perf_counter()
    run.run()
    run.close()
    return time.perf_counter() - start


def fetch(url: str) -> tuple[int, float]:
    start = time.perf_counter()
    with urllib.request.urlopen(url) as response:
        size = len(response.read())
    return size, time.perf_counter() - start


def page_times(url: str, replicates: int) -> tuple[float, float]:
    from playwright.sync_api import sync_playwright

    args = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
            "--disable-component-update", "--disable-sync", "--no-first-run"]
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=shutil.which("chromium"), args=args)
        page = browser.new_page(viewport={"width": 1400, "height": 1300})
        start = time.perf_counter()
        page.goto(url)
        page.wait_for_selector("body[data-ready=run]", timeout=60_000)
        page.wait_for_function("() => window.embevo.season !== null", timeout=60_000)
        loaded = time.perf_counter() - start
        start = time.perf_counter()
        page.locator("#replicate").select_option(str(replicates - 1))
        page.wait_for_function(f"() => window.embevo.data.replicate === {replicates - 1} "
                               "&& document.body.dataset.ready === 'run'")
        switched = time.perf_counter() - start
        browser.close()
    return loaded, switched


def main() -> None:
    generations, replicates = option("--generations", 300), option("--replicates", 30)
    keep = Path(sys.argv[sys.argv.index("--keep") + 1]) if "--keep" in sys.argv else None
    with tempfile.TemporaryDirectory() as tmp:
        out = keep or Path(tmp) / "run"
        if not (out / "records.sqlite").is_file():
            seconds = make_run(out, generations, replicates)
            print(f"exp3, {generations} generations x {replicates} replicates: "
                  f"{seconds:6.1f} s to run")
        size = (out / "records.sqlite").stat().st_size
        print(f"records.sqlite: {size / 2**20:6.1f} MB")
        server = Dashboard(out, port=0).start()
        last = generations - 1
        asks = {"summary": "api/summary", "generations (one replicate)":
                "api/generations?replicate=0",
                "season (one recorded)": f"api/season?replicate=0&generation={last}",
                "mating season": f"api/mating?replicate=0&generation={last}",
                "robot panel": f"api/robot?replicate=0&generation={last}&robot=1",
                "page + scripts": "static/vendor/uPlot.iife.min.js"}
        largest = 0
        for name, path in asks.items():
            fetch(server.url + path)
            size, seconds = min((fetch(server.url + path) for _ in range(3)),
                                key=lambda r: r[1])
            largest = max(largest, size)
            print(f"  {name:28s} {size / 1024:8.1f} kB  {1000 * seconds:7.1f} ms")
        print(f"largest answer: {largest / 1024:.1f} kB")
        if shutil.which("chromium"):
            loaded, switched = page_times(server.url, replicates)
            print(f"page load to a drawn arena and charts: {loaded:5.2f} s; "
                  f"switching replicate: {switched:5.2f} s")
        else:
            print("chromium not installed: no page timings")
        server.stop()


if __name__ == "__main__":
    main()
