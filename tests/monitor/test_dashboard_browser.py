"""The dashboard in a real browser: Debian's Chromium driven by Playwright.

Each test saves a screenshot under its own output folder (pytest's tmp_path), to be looked
at. The page keeps its state in `window.embevo`, which is what these tests read beside the
DOM: the arena is SVG (its obstacles and robots are elements), the charts are uPlot's."""

from __future__ import annotations

import json
import time

import pytest

from embevo.experiment.runner import Run
from embevo.monitor.dashboard import views
from embevo.monitor.store import STORE_NAME, Store
from embevo.world.arena import load_arena
from tests.kits.dashboard import (
    browser_page,
    exp3_config,
    large_store,
    paced_run,
    preset_run,
    recorded_run,
    recorded_sweep,
    serving,
)

GENERATIONS = 8


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    return recorded_run(tmp_path_factory.mktemp("browser") / "run", GENERATIONS)


@pytest.fixture(scope="module")
def pages():
    with browser_page() as new_page:
        yield new_page


@pytest.fixture
def shown(run_folder, pages):
    with serving(run_folder) as server:
        page = pages()
        page.open(server.url)
        yield page
        page.page.close()


def test_a_recorded_run_loads_with_no_errors_and_no_failed_requests(shown, tmp_path):
    shown.wait_until("window.embevo.season !== null")
    shown.shot(tmp_path / "run.png")
    assert shown.problems == []
    assert shown.state("document.getElementById('problem').hidden") is True


def test_the_arena_shows_the_layout_and_six_robots(shown, tmp_path):
    arena = load_arena("complex")
    counts = shown.state("""({
        walls: document.querySelectorAll('#arena .wall').length,
        boxes: document.querySelectorAll('#arena .box').length,
        cylinders: document.querySelectorAll('#arena .cylinder').length,
        robots: document.querySelectorAll('#arena .robot').length,
        beams: document.querySelectorAll('#arena .robot .beam').length})""")
    shown.shot(tmp_path / "arena.png")
    assert counts == {"walls": len(arena.layout.walls), "boxes": len(arena.layout.boxes),
                      "cylinders": len(arena.discs), "robots": 6, "beams": 48}


def test_the_chart_has_one_point_per_robot_per_generation(shown, run_folder):
    data = shown.state("window.embevo.charts.fitness.data")
    labels = shown.state("window.embevo.charts.fitness.series.map(s => s.label)")
    assert labels == ["generation", *(f"Robot{r}" for r in range(1, 7)), "PopAv", "best"]
    assert data[0] == list(range(1, GENERATIONS + 1))
    store = Store.open_readonly(run_folder / STORE_NAME)
    try:
        fitness = store.fitness(0)
    finally:
        store.close()
    for r in range(6):
        assert data[1 + r] == fitness[:, r].tolist()


def test_the_observer_chart_and_the_visited_cells_show_the_records(shown, tmp_path):
    shown.wait_until("window.embevo.season !== null")
    data = shown.state("window.embevo.charts.observer.data")
    page = shown.state("window.embevo.data")
    assert data[0] == list(range(1, GENERATIONS + 1))
    assert data[1] == [None if v is None else 100 * v for v in page["coverage"]]
    assert data[3] == [None if v is None else 100 * v for v in page["loop_share"]]
    assert data[4] == [100 if v else 0 for v in page["navigates"]]
    cells = shown.state("window.embevo.season.visited.robots.flat().length")
    assert cells >= 6
    assert shown.state("document.querySelectorAll('#arena .visited .cell').length") == cells
    assert shown.state("document.getElementById('arena').dataset.visited") == str(cells)
    assert "coverage" in shown.page.locator("#robot-facts").inner_text()
    shown.shot(tmp_path / "visited.png")
    shown.page.locator("#show-visited").uncheck()
    shown.wait_until("document.querySelectorAll('#arena .visited .cell').length === 0")
    assert shown.problems == []


def robots_at(page) -> list[str]:
    return page.state("[...document.querySelectorAll('#arena .robot')]"
                      ".map(g => g.getAttribute('transform'))")


def test_moving_the_generation_slider_shows_that_generation(shown, tmp_path):
    shown.wait_until("document.getElementById('arena').dataset.shown === '0:7'")
    last = robots_at(shown)
    shown.page.locator("#generation").fill("2")
    shown.wait_until("document.getElementById('arena').dataset.shown === '0:2'")
    assert shown.state("window.embevo.generation") == 2
    assert shown.page.locator("#generation-label").inner_text() == "3 of 8"
    assert shown.page.locator("#mating-generation").inner_text() == "3"
    assert robots_at(shown) != last
    shown.shot(tmp_path / "generation-3.png")
    assert shown.problems == []


def test_clicking_the_chart_shows_that_generation(shown):
    box = shown.page.locator("#fitness-chart .u-over").bounding_box()
    shown.page.mouse.move(box["x"] + 2, box["y"] + box["height"] / 2)
    shown.page.mouse.click(box["x"] + 2, box["y"] + box["height"] / 2)
    shown.wait_until("window.embevo.generation === 0")
    shown.wait_until("document.getElementById('arena').dataset.shown === '0:0'")


def test_play_advances_the_robots(shown, tmp_path):
    shown.wait_until("window.embevo.season !== null")
    start = robots_at(shown)
    assert shown.state("window.embevo.sample") == 0
    # At 1x the 10 s season plays for 10 s: Pause comes long before the replay would
    # end by itself, however slow the machine (at 20x it ended within 0.5 s, and the
    # click meant for Pause started it again).
    shown.page.locator("#speed").select_option("1")
    shown.page.locator("#play").click()
    shown.wait_until("window.embevo.sample >= 5")
    assert shown.page.locator("#play").inner_text() == "Pause"
    assert robots_at(shown) != start
    assert shown.state("document.querySelector('.trail').getAttribute('points')"
                       ".split(' ').length") > 5
    shown.page.locator("#play").click()
    assert shown.state("window.embevo.playing") is False
    assert shown.page.locator("#play").inner_text() == "Play"
    paused = shown.state("window.embevo.sample")
    assert paused < 99
    shown.page.wait_for_timeout(300)
    assert shown.state("window.embevo.sample") == paused
    shown.shot(tmp_path / "playing.png")


def test_the_robot_panel_shows_its_chromosome(shown):
    shown.page.locator("#robot").select_option("4")
    shown.wait_until("document.getElementById('chromosome').dataset.bits > 0")
    shown.wait_until("document.querySelectorAll('#table tbody tr').length === 8")
    assert shown.page.locator("#sensors span").count() == 8
    assert "S1" in shown.page.locator("#sensors").inner_text()


def test_a_run_in_progress_gains_generations_without_reload(tmp_path, pages):
    out = tmp_path / "live"
    with paced_run(out, generations=12, pause=0.4):
        while not (out / STORE_NAME).is_file():
            time.sleep(0.05)
        with serving(out) as server:
            page = pages()
            page.open(server.url)
            page.page.evaluate("() => { window.stayed = true; }")
            first = page.state("window.embevo.data.generations.length")
            page.wait_until(f"window.embevo.charts.fitness.data[0].length >= {first + 2}",
                            timeout=60_000)
            assert page.state("window.stayed") is True
            page.wait_until("window.embevo.data.generations.length === 12", timeout=60_000)
            assert page.state("window.embevo.charts.fitness.data[0].length") == 12
            assert page.state("window.stayed") is True
            assert page.page.locator("#live-state").inner_text().startswith("12 / 12")
            page.shot(tmp_path / "live.png")
            assert page.problems == []


def test_a_page_opened_before_the_first_generation_waits_for_it(tmp_path, pages):
    out = tmp_path / "starting"
    run = Run.start(exp3_config(3), out)
    try:
        with serving(out) as server:
            page = pages()
            page.open(server.url)
            assert page.state("window.embevo.data.generations.length") == 0
            assert page.page.locator("#live-state").inner_text().startswith("0 / 3")
            run.run()
            page.wait_until("window.embevo.data.generations.length === 3", timeout=60_000)
            assert page.state("window.embevo.charts.fitness.data[0].length") == 3
            assert page.page.locator("#live-state").inner_text().startswith("3 / 3")
            assert page.problems == []
    finally:
        run.close()


def test_the_sweep_view_shows_one_line_per_grid_point(tmp_path, pages):
    folder = recorded_sweep(tmp_path)
    with serving(folder) as server:
        page = pages()
        page.open(server.url, ready="sweep")
        series = page.state("window.embevo.charts.sweep.series.map(s => s.label)")
        medians = [s for s in series[1:] if not s.endswith("%")]
        assert medians == [f"tiny evolution.mutation_rate={rate}" for rate in (0.01, 0.05, 0.2)]
        assert page.state("window.embevo.sweepLines") == 3
        assert page.page.locator("#points tbody tr").count() == 3
        assert page.state("document.getElementById('run-view').hidden") is True
        page.shot(tmp_path / "sweep.png")
        assert page.problems == []


def first_of(folder, replicate: int) -> float:
    store = Store.open_readonly(folder / STORE_NAME)
    try:
        return float(store.fitness(replicate)[0, 0])
    finally:
        store.close()


def test_a_300_generation_30_replicate_run_stays_light(tmp_path, pages, monkeypatch):
    """Every answer stays small however long the run: pages of generations, one replicate
    at a time. The records here are made directly (the page is what is tested)."""
    folder = large_store(tmp_path / "large", generations=300, replicates=30)
    sizes = {}
    with serving(folder) as server:
        page = pages()
        page.page.on("response", lambda r: r.url.count("/api/") and sizes.__setitem__(
            r.url, len(r.body())))
        page.open(server.url)
        assert page.state("window.embevo.data.generations.length") == 300
        page.page.locator("#replicate").select_option("29")
        page.wait_until("window.embevo.data.replicate === 29 && "
                        "document.body.dataset.ready === 'run'")
        assert page.state("window.embevo.charts.fitness.data[0].length") == 300
        assert page.state("window.embevo.charts.fitness.data[1][0]") == first_of(folder, 29)
        page.shot(tmp_path / "large.png")
        assert page.problems == []
    assert max(sizes.values()) < 256 * 1024, json.dumps(sizes)
    assert views.PAGE >= 300


def test_a_central_baseline_shows_its_sixty_individuals_and_plays_its_first_team(tmp_path,
                                                                                 pages):
    with serving(preset_run(tmp_path / "central", "central-deap-60", 2, 10.0)) as server:
        page = pages()
        page.open(server.url)
        try:
            page.wait_until("window.embevo.season !== null")
            labels = page.state("window.embevo.charts.fitness.series.map(s => s.label)")
            robots = page.state("document.querySelectorAll('#arena .robot').length")
            start = robots_at(page)
            page.page.locator("#speed").select_option("1")
            page.page.locator("#play").click()
            page.wait_until("window.embevo.sample >= 5")
            page.shot(tmp_path / "central.png")
            assert page.problems == []
            assert labels == ["generation", *(f"Robot{r}" for r in range(1, 61)), "PopAv",
                              "best"]
            assert robots == 6 and robots_at(page) != start
        finally:
            page.page.close()


def test_a_swarm_is_down_sampled_to_sixty_robots_and_plays_all_of_them(tmp_path, pages):
    with serving(preset_run(tmp_path / "swarm", "swarm-1000", 2, 5.0)) as server:
        page = pages()
        page.open(server.url)
        try:
            page.wait_until("window.embevo.season !== null")
            labels = page.state("window.embevo.charts.fitness.series.map(s => s.label)")
            options = page.state("[...document.querySelectorAll('#robot option')]"
                                 ".map(o => Number(o.value))")
            robots = page.state("document.querySelectorAll('#arena .robot').length")
            page.shot(tmp_path / "swarm.png")
            assert page.problems == []
            assert len(labels) == views.SHOWN_ROBOTS + 3 and labels[1] == "Robot1"
            assert labels[-3] == "Robot1014" and options == views.shown_robots(1014)
            assert robots == 1014
        finally:
            page.page.close()
