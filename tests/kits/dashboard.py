"""What the dashboard tests share: small recorded runs and sweeps, a dashboard serving one
on a free loopback port, and Debian's Chromium driven by Playwright (never a downloaded
browser: `make test` installs the `chromium` package)."""

from __future__ import annotations

import contextlib
import http.client
import json
import shutil
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from embevo.experiment.builders import network_spec
from embevo.experiment.config import load_config, parse_config
from embevo.experiment.runner import Run
from embevo.experiment.study import Study, grid_points, parse_grid
from embevo.experiment.sweep import Sweep, run_task
from embevo.genome import ChromosomeLayout
from embevo.monitor.dashboard.serving import Dashboard
from embevo.monitor.records import RobotRecord, SeasonRecord
from embevo.monitor.store import STORE_NAME, Store

CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                 "--disable-background-networking", "--disable-component-update",
                 "--disable-sync"]
"""Headless Chromium that tries no connection of its own (this machine's network is
closed; without these flags it keeps asking Google's hosts)."""


def exp3_config(generations: int, replicates: int = 1, seconds: float = 10.0,
                trajectory_every: int = 10) -> object:
    """Experiment 3 made small: fewer and shorter seasons, seasons recorded."""
    data = load_config("exp3").model_dump(mode="json")
    data["experiment"].update(generations=generations, replicates=replicates)
    data["season"]["seconds"] = seconds
    data["record"]["trajectory_every"] = trajectory_every
    return parse_config(data)


def recorded_run(out: Path, generations: int = 6, replicates: int = 1) -> Path:
    run = Run.start(exp3_config(generations, replicates), out)
    try:
        run.run()
    finally:
        run.close()
    return out


def preset_run(out: Path, preset: str, generations: int, seconds: float) -> Path:
    """A preset's run made short (fewer and shorter seasons), to its end."""
    from embevo.experiment.runs import start_run

    data = load_config(preset).model_dump(mode="json")
    data["experiment"]["generations"] = generations
    data["season"]["seconds"] = seconds
    run = start_run(parse_config(data), out)
    try:
        run.run()
    finally:
        run.close()
    return out


@contextlib.contextmanager
def paced_run(out: Path, generations: int, pause: float) -> Iterator[threading.Thread]:
    """A run recording one generation every `pause` seconds or so, on a thread: a run in
    progress for a page to watch."""
    run = Run.start(exp3_config(generations), out)

    def work() -> None:
        try:
            run.run(lambda summary: time.sleep(pause))
        finally:
            run.close()

    thread = threading.Thread(target=work, name="paced-run")
    thread.start()
    try:
        yield thread
    finally:
        thread.join(120)


def recorded_sweep(folder: Path, rates: str = "evolution.mutation_rate=0.01,0.05,0.2",
                   replicates: int = 2, generations: int = 4) -> Path:
    """A sweep store with every task recorded, made in this process (no Dask)."""
    study = folder / "tiny.toml"
    study.write_text('[experiment]\nname = "tiny"\nseed = 5\n'
                     f'generations = {generations}\n'
                     '[evolution]\nselection = "inheritance"\n[season]\nseconds = 2.0\n')
    spec = Study.of("rates", [str(study)], [parse_grid(rates)], replicates)
    out = folder / "sweep"
    sweep = Sweep.start(spec, out)
    try:
        for point in grid_points(spec):
            ids = list(range(replicates))
            rows = run_task(point.config.model_dump(mode="json"), ids)
            sweep.store.write_task(point.point, ids, rows)
    finally:
        sweep.close()
    return out


def large_store(out: Path, generations: int, replicates: int, seed: int = 3) -> Path:
    """A run folder of `generations` x `replicates` whose robot and season rows are made
    up (random fitness, behaviour and roles; no frames, no trajectories): the size of a
    long study without the hours of running it."""
    config = exp3_config(generations, replicates)
    run = Run.start(config, out)
    run.close("interrupted")
    rng = np.random.default_rng(seed)
    length = ChromosomeLayout(network_spec(config).total_bits).length
    store = Store.open(out / STORE_NAME)
    try:
        for g in range(generations):
            robots, seasons = [], []
            for b in range(replicates):
                best = int(rng.integers(1, 7))
                for r in range(1, 7):
                    robots.append(RobotRecord(
                        b, g, r, int(rng.integers(3000, 4700)), float(rng.random()),
                        "survive" if r == best else "mate", None if r == best else best,
                        rng.integers(0, 2, length, dtype=np.uint8).tobytes(), b"",
                        int(rng.integers(0, 20)), float(rng.random() * 8),
                        tuple(int(n) for n in rng.multinomial(1000, [1 / 8] * 8)),
                        float(rng.random() * 0.1), float(rng.random())))
                seasons.append(SeasonRecord(b, g, 4.0, 14, 0, 0, 0, float(rng.random() * 0.4)))
            store.write_generation(g, robots, seasons, [], [], b"")
    finally:
        store.close()
    return out


@contextlib.contextmanager
def serving(folder: Path) -> Iterator[Dashboard]:
    server = Dashboard(folder, port=0).start()
    try:
        yield server
    finally:
        server.stop()


def get(server: Dashboard, path: str, method: str = "GET") -> tuple[int, bytes]:
    """(status, body) of a request sent with `path` exactly as written (no client-side
    normalisation of `..` or of percent-escapes)."""
    connection = http.client.HTTPConnection(server.host, server.port, timeout=30)
    try:
        connection.request(method, path)
        response = connection.getresponse()
        return response.status, response.read()
    finally:
        connection.close()


def get_json(server: Dashboard, path: str) -> dict:
    status, body = get(server, path)
    assert status == 200, (path, status, body[:300])
    return json.loads(body)


def chromium() -> str:
    found = shutil.which("chromium") or shutil.which("chromium-browser")
    assert found, "Debian's chromium is not installed (make test installs it with apt)"
    return found


class Watched:
    """A page with everything that went wrong on it collected: console errors, page
    errors, failed requests and responses of 400 or more."""

    def __init__(self, page) -> None:
        self.page = page
        self.problems: list[str] = []
        page.on("console", lambda m: m.type == "error" and self.problems.append(
            f"console: {m.text}"))
        page.on("pageerror", lambda e: self.problems.append(f"page error: {e}"))
        page.on("requestfailed", lambda r: self.problems.append(f"failed: {r.url}"))
        page.on("response", lambda r: r.status >= 400 and self.problems.append(
            f"{r.status}: {r.url}"))

    def open(self, url: str, ready: str = "run") -> None:
        self.page.goto(url)
        self.page.wait_for_selector(f"body[data-ready={ready}]", timeout=30_000)

    def state(self, expression: str):
        return self.page.evaluate(f"() => {expression}")

    def wait_until(self, expression: str, timeout: float = 20_000) -> None:
        self.page.wait_for_function(f"() => {expression}", timeout=timeout)

    def shot(self, path: Path) -> Path:
        self.page.screenshot(path=str(path), full_page=True)
        return path


@contextlib.contextmanager
def browser_page(viewport: tuple[int, int] = (1400, 1300)) -> Iterator[Callable[[], Watched]]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium(), args=CHROMIUM_ARGS)
        try:
            yield lambda: Watched(browser.new_page(
                viewport={"width": viewport[0], "height": viewport[1]}))
        finally:
            browser.close()
