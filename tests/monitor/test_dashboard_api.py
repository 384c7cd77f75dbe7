"""The dashboard's server: its answers are the records', it serves nothing but its own
files and API, it listens on loopback by default, and it can never write a record."""

from __future__ import annotations

import http.client
import json
import signal
import socket
import sqlite3
import subprocess
import sys
import time
import urllib.request

import numpy as np
import pytest
from websockets.sync.client import connect

from embevo.experiment.builders import network_spec, replicate_connectivity
from embevo.experiment.config import parse_config
from embevo.experiment.runner import Run
from embevo.genome import ChromosomeLayout, enabled_sensors, network_genes
from embevo.monitor.dashboard import HOST, PORT, views
from embevo.monitor.dashboard.app import DashboardError, create_app
from embevo.monitor.dashboard.serving import Dashboard, ServeError
from embevo.monitor.navigation import replicate_navigation, thresholds_of
from embevo.monitor.store import STORE_NAME, Store
from embevo.ramnet import compile_tables
from embevo.world.arena import load_arena
from embevo.world.entered_cells import EnteredCells
from tests.kits.commands import embevo, snapshot
from tests.kits.dashboard import exp3_config, get, get_json, paced_run, recorded_run, serving

GENERATIONS = 6


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory):
    return recorded_run(tmp_path_factory.mktemp("dashboard") / "run", GENERATIONS, replicates=2)


@pytest.fixture(scope="module")
def server(run_folder):
    with serving(run_folder) as server:
        yield server


def test_the_generations_are_the_records(server, run_folder):
    store = Store.open_readonly(run_folder / STORE_NAME)
    try:
        for b in (0, 1):
            page = get_json(server, f"/api/generations?replicate={b}")
            fitness = store.fitness(b)
            assert page["total"] == GENERATIONS and page["generations"] == list(range(6))
            assert np.array_equal(np.array(page["fitness"], dtype=float).T, fitness)
            assert page["average"] == pytest.approx(np.round(fitness.mean(axis=1), 2).tolist())
            assert page["best"] == fitness.max(axis=1).tolist()
            roles = store.query("SELECT role, partner FROM robots WHERE replicate = ? "
                                "ORDER BY generation, robot", (b,))
            assert [(r, p) for g in range(6) for r, p in zip(page["roles"][g],
                                                             page["partners"][g],
                                                             strict=True)] == roles
            minutes = store.config_data()["season"]["seconds"] / 60
            assert page["distance_per_minute"] == pytest.approx(
                store.per_robot(b, "distance").mean(axis=1) / minutes, abs=1e-3)
    finally:
        store.close()


def test_coverage_loops_and_the_verdict_are_the_records(server, run_folder):
    store = Store.open_readonly(run_folder / STORE_NAME)
    try:
        for b in (0, 1):
            page = get_json(server, f"/api/generations?replicate={b}")
            for key, name in (("robot_coverage", "coverage"), ("robot_loop_share", "loop_share")):
                np.testing.assert_allclose(np.array(page[key], dtype=float).T,
                                           store.per_robot(b, name), atol=1e-4)
            verdict = replicate_navigation(store, b)
            np.testing.assert_allclose(np.array(page["joint_coverage"], dtype=float),
                                       verdict.joint_coverage, atol=1e-4)
            np.testing.assert_allclose(np.array(page["coverage"], dtype=float),
                                       verdict.coverage, atol=1e-4)
            assert page["navigates"] == verdict.navigates.tolist()
        assert get_json(server, "/api/summary")["navigation"] == thresholds_of(
            store.config_data())
    finally:
        store.close()


def test_generations_come_in_pages_that_add_up_to_the_whole(server, monkeypatch):
    whole = get_json(server, "/api/generations?replicate=0")
    monkeypatch.setattr(views, "PAGE", 4)
    first = get_json(server, "/api/generations?replicate=0")
    second = get_json(server, f"/api/generations?replicate=0&start={first['stop']}")
    assert (first["start"], first["stop"], second["start"], second["stop"]) == (0, 4, 4, 6)
    assert [a + b for a, b in zip(first["fitness"], second["fitness"], strict=True)] \
        == whole["fitness"]
    assert first["average"] + second["average"] == whole["average"]
    window = get_json(server, "/api/generations?replicate=0&start=1&stop=3")
    assert window["generations"] == [1, 2]


def test_the_summary_holds_the_arena_and_the_run(server, run_folder):
    summary = get_json(server, "/api/summary")
    arena = load_arena("complex")
    assert summary["robots"] == 6 and summary["replicates"] == [0, 1]
    assert summary["generations_done"] == GENERATIONS
    assert summary["recorded_replicates"] == [0]
    shape = summary["arena"]
    assert len(shape["walls"]) == len(arena.layout.walls)
    assert len(shape["boxes"]) == len(arena.layout.boxes)
    assert shape["cylinders"] == arena.discs.tolist()


def test_a_season_is_the_recorded_trajectory(server, run_folder):
    store = Store.open_readonly(run_folder / STORE_NAME)
    try:
        every, arrays = store.trajectory(0, 3)
    finally:
        store.close()
    season = get_json(server, "/api/season?replicate=0&generation=3")
    assert season["samples"] == len(arrays["pose"])
    assert np.allclose(season["pose"], arrays["pose"], atol=1e-4)
    assert season["code"] == arrays["code"].tolist()
    assert season["command"] == arrays["command"].tolist()
    assert season["interval"] == pytest.approx(every * 0.01)
    visited = season["visited"]
    entered = EnteredCells.from_arrays(arrays)
    assert (visited["nx"], visited["ny"]) == (entered.nx, entered.ny) == (25, 25)
    assert visited["cell"] == pytest.approx(0.1)
    for r in range(6):
        assert visited["robots"][r] == entered.of(r).tolist()
        assert visited["robots"][r] == sorted(set(visited["robots"][r]))
        assert len(visited["robots"][r]) >= 1


def test_the_visited_cells_of_older_and_of_damaged_records():
    dense = np.zeros((2, 3, 4), dtype=bool)
    dense[0, 1, 2] = dense[1, 0, 0] = dense[1, 2, 3] = True
    older = views.visited_cells({"visited": dense})
    assert (older["nx"], older["ny"]) == (3, 4)
    assert older["robots"] == [[6], [0, 11]]
    good = EnteredCells(3, 4, np.array([6, 0, 11]), np.array([0, 1, 3])).arrays()
    assert views.visited_cells(good)["robots"] == [[6], [0, 11]]
    for damage in ({"visited_cells": np.array([6, 0, 12])},
                   {"visited_start": np.array([0, 2, 1])},
                   {"visited_grid": np.array([3])},
                   {"visited_start": np.array([0, 1, 4])}):
        assert views.visited_cells({**good, **damage}) is None
    assert views.visited_cells({"pose": np.zeros((1, 1, 3))}) is None


def test_a_long_season_is_down_sampled(server, monkeypatch):
    monkeypatch.setattr(views, "MAX_SAMPLES", 25)
    season = get_json(server, "/api/season?replicate=0&generation=0")
    assert 13 <= season["samples"] <= 25
    assert season["interval"] == pytest.approx(0.1 * (100 // season["samples"]), rel=0.5)


def test_the_mating_season_is_what_the_monitor_heard(server, run_folder):
    store = Store.open_readonly(run_folder / STORE_NAME)
    try:
        frames = store.query("SELECT time, source, kind, length(data) FROM frames "
                             "WHERE replicate = 1 AND generation = 2 ORDER BY idx")
        counts = store.query("SELECT frames_sent FROM seasons WHERE replicate = 1 "
                             "AND generation = 2")[0][0]
    finally:
        store.close()
    mating = get_json(server, "/api/mating?replicate=1&generation=2")
    assert [(f["source"], f["kind"], f["bytes"]) for f in mating["frames"]] \
        == [(s, k, n) for _, s, k, n in frames]
    assert mating["frames"][0]["time"] == 0.0
    assert [f["time"] for f in mating["frames"]] == pytest.approx(
        [t - frames[0][0] for t, *_ in frames])
    assert all(f["airtime"] == pytest.approx(f["bytes"] * 10 / 1200) for f in mating["frames"])
    assert mating["sent"] == counts and len(mating["pairs"]) == 6


def test_a_robot_panel_decodes_its_chromosome_and_table(server, run_folder):
    store = Store.open_readonly(run_folder / STORE_NAME)
    try:
        (chromosome, coverage, loops) = store.query(
            "SELECT chromosome, coverage, loop_share FROM robots WHERE replicate = 1 AND "
            "generation = 4 AND robot = 3")[0]
        config = parse_config(store.config_data())
    finally:
        store.close()
    bits = np.frombuffer(chromosome, dtype=np.uint8)
    info = get_json(server, "/api/robot?replicate=1&generation=4&robot=3")
    assert info["chromosome"] == "".join(map(str, bits))
    assert info["enabled"] == enabled_sensors(bits).tolist()
    spec = network_spec(config)
    table = compile_tables(spec, replicate_connectivity(config, 1),
                           network_genes(bits, ChromosomeLayout(spec.total_bits)))
    expected = np.bincount(table, minlength=7) / 65536
    assert list(info["table"].values()) == pytest.approx(expected.tolist())
    assert sum(info["used"].values()) == pytest.approx(1.0)
    assert (info["coverage"], info["loop_share"]) == (coverage, loops)


@pytest.mark.parametrize("path", [
    "/static/../app.py", "/static/..%2fapp.py", "/static/%2e%2e/app.py",
    "/static/%2e%2e%2fapp.py", "/static/vendor/../../views.py", "/static/%2e%2e/%2e%2e/store.py",
    "/static//etc/passwd", "/static/%2fetc%2fpasswd", "//etc/passwd", "/etc/passwd",
    "/static/" + "%2e%2e/" * 8 + "etc/passwd", "/../records.sqlite", "/records.sqlite",
    "/api/../records.sqlite", "/static/index.html/../../app.py",
])
def test_a_path_outside_the_static_folder_is_404(server, path):
    status, body = get(server, path)
    assert status == 404
    assert b"import" not in body and b"root:" not in body and b"SQLite" not in body


def test_the_page_and_its_files_are_served_with_no_outside_source(server):
    status, page = get(server, "/")
    assert status == 200 and b"/static/dashboard.js" in page
    assert b"http://" not in page and b"https://" not in page
    for name in ("dashboard.js", "dashboard.css", "vendor/uPlot.iife.min.js"):
        assert get(server, f"/static/{name}")[0] == 200


def test_bad_queries_name_the_parameter(server):
    for path, word in (("/api/season?replicate=0&generation=x", "generation"),
                       ("/api/season?replicate=0", "generation is missing"),
                       ("/api/robot?replicate=-1&generation=0&robot=1", "replicate")):
        status, body = get(server, path)
        assert status == 400 and word in json.loads(body)["error"]
    status, body = get(server, "/api/season?replicate=0&generation=99")
    assert status == 404 and "generation 100" in json.loads(body)["error"]
    status, body = get(server, "/api/generations?replicate=7")
    assert status == 404 and "replicates 0 to 1" in json.loads(body)["error"]


def test_a_run_before_its_first_generation_answers_empty_pages(tmp_path):
    run = Run.start(exp3_config(3), tmp_path / "starting")
    try:
        with serving(tmp_path / "starting") as server:
            page = get_json(server, "/api/generations?replicate=0")
            assert (page["start"], page["stop"], page["total"]) == (0, 0, 0)
            assert page["generations"] == page["average"] == page["navigates"] == []
            assert get_json(server, "/api/summary")["generations_done"] == 0
            assert get(server, "/api/generations?replicate=1")[0] == 404
            run.step()
            run.flush()
            assert get_json(server, "/api/generations?replicate=0")["total"] == 1
    finally:
        run.close()


def test_no_endpoint_writes_and_the_store_is_opened_read_only(server, run_folder):
    before = snapshot(run_folder)
    for path in ("/api/summary", "/api/generations", "/api/season?replicate=0&generation=1",
                 "/api/robot?replicate=0&generation=1&robot=1"):
        for method in ("POST", "PUT", "DELETE"):
            assert get(server, path, method)[0] == 405
    store = server.app.state.open_store()
    try:
        with pytest.raises(sqlite3.OperationalError, match="readonly"):
            store._db.execute("INSERT INTO meta VALUES ('x', '1')")
        with pytest.raises(sqlite3.OperationalError, match="readonly"):
            store._db.execute("DELETE FROM robots")
    finally:
        store.close()
    assert snapshot(run_folder) == before


def test_the_server_binds_loopback_by_default(run_folder):
    assert (HOST, PORT) == ("127.0.0.1", 8765)
    server = Dashboard(run_folder, port=0)
    try:
        assert server.socket.getsockname()[0] == "127.0.0.1"
        assert server.url.startswith("http://127.0.0.1:")
    finally:
        server.socket.close()
    out = embevo("dashboard", "--help")
    assert "127.0.0.1" in out.out and "8765" in out.out


def test_a_folder_without_records_or_a_busy_port_is_one_line(tmp_path, server):
    with pytest.raises(DashboardError, match="holds no run"):
        create_app(tmp_path)
    (tmp_path / STORE_NAME).write_bytes(b"not sqlite at all" * 100)
    with pytest.raises(DashboardError, match="not a readable embevo store"):
        create_app(tmp_path)
    refused = embevo("dashboard", tmp_path / "nothing")
    assert refused.code == 2 and len(refused.err_lines) == 1 and "holds no run" in refused.err
    with pytest.raises(ServeError, match=f"{server.port}"):
        Dashboard(server.app.state.folder, port=server.port)


def test_the_live_socket_pushes_each_new_generation(tmp_path):
    out = tmp_path / "live"
    with paced_run(out, generations=5, pause=0.3):
        while not (out / STORE_NAME).is_file():
            time.sleep(0.05)
        with serving(out) as server, connect(
                f"ws://127.0.0.1:{server.port}/api/live?replicate=0&after=0") as socket:
            seen = []
            while len(seen) < 5:
                page = json.loads(socket.recv(timeout=60))
                assert page["start"] == len(seen)
                seen += page["generations"]
    assert seen == list(range(5))


def test_run_with_dashboard_serves_the_run_and_stops_on_ctrl_c(tmp_path):
    """`embevo run --dashboard` as a user starts it: the page answers while the run goes
    and after it, and Ctrl-C stops the server with the run recorded whole."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    config = tmp_path / "short.toml"
    config.write_text('extends = "exp3"\n[experiment]\ngenerations = 4\n[season]\nseconds = 5.0\n')
    process = subprocess.Popen(
        [sys.executable, "-m", "embevo", "run", str(config), "--out", str(tmp_path / "run"),
         "--dashboard", "--port", str(port)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 300
        summary = None
        while time.monotonic() < deadline:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/summary") as answer:
                    summary = json.loads(answer.read())
                if summary["generations_done"] == 4:
                    break
            except OSError:
                pass
            time.sleep(0.2)
        assert summary is not None and summary["generations_done"] == 4
        said = []
        for line in process.stderr:
            said.append(line)
            if "Ctrl-C stops it" in line:
                break
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/api/summary") as answer:
            assert json.loads(answer.read())["generations_done"] == 4
        process.send_signal(signal.SIGINT)
        out, err = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    err = "".join(said) + err
    assert process.returncode == 0, err
    assert f"dashboard: http://127.0.0.1:{port}/" in err and "shows the finished run" in err
    assert "records:" in out and "Traceback" not in err


QUERIES = {"/api/generations": ("replicate", "start", "stop"),
           "/api/season": ("replicate", "generation"),
           "/api/mating": ("replicate", "generation"),
           "/api/robot": ("replicate", "generation", "robot")}


def test_a_number_too_large_for_any_record_is_a_400_naming_it(server):
    """Every parameter of every endpoint, at 2^63 and beyond: a 400 naming the parameter
    and its allowed values, with the security headers, never a server error."""
    cases = 0
    for endpoint, names in QUERIES.items():
        for name in names:
            for huge in (2**63, 2**64 + 5, -(2**63) - 1, 10**30):
                query = "&".join(f"{n}={huge if n == name else 1}" for n in names)
                connection = http.client.HTTPConnection(server.host, server.port, timeout=30)
                try:
                    connection.request("GET", f"{endpoint}?{query}")
                    response = connection.getresponse()
                    body = json.loads(response.read())
                finally:
                    connection.close()
                assert response.status == 400, (endpoint, name, huge)
                assert name in body["error"] and "2147483647" in body["error"]
                assert "default-src 'self'" in response.getheader("Content-Security-Policy")
                cases += 1
    assert cases == 40


def request_as(server, host: str, path: str = "/api/summary") -> int:
    connection = http.client.HTTPConnection(server.host, server.port, timeout=30)
    try:
        connection.request("GET", path, headers={"Host": host})
        return connection.getresponse().status
    finally:
        connection.close()


def test_only_requests_addressed_to_the_servers_own_names_are_answered(server):
    """A page on another site whose name was pointed at 127.0.0.1 (DNS rebinding) sends
    its own name as the Host: it gets 400, the socket too."""
    for host in ("127.0.0.1", "localhost", f"localhost:{server.port}",
                 f"127.0.0.1:{server.port}"):
        assert request_as(server, host) == 200, host
    for host in ("evil.example", f"evil.example:{server.port}", "127.0.0.1.evil.example",
                 "localhost.evil.example", ""):
        assert request_as(server, host) == 400, host
        assert request_as(server, host, "/") == 400, host
    from websockets.exceptions import InvalidStatus

    with pytest.raises(InvalidStatus, match="400"), connect(
            f"ws://127.0.0.1:{server.port}/api/live?replicate=0",
            additional_headers={"Host": "evil.example"}) as refused:
        refused.recv(timeout=10)


def test_a_wildcard_address_answers_to_this_machines_names():
    from embevo.monitor.dashboard.serving import host_names

    names = host_names("0.0.0.0")
    assert {"127.0.0.1", "localhost", socket.gethostname()} <= set(names)
    assert "evil.example" not in names
    assert set(host_names("10.1.2.3")) == {"10.1.2.3", "127.0.0.1", "localhost", "::1",
                                           "[::1]"}


def test_a_store_with_damaged_pages_is_refused_at_start(tmp_path, run_folder):
    import shutil

    from tests.kits.damage import overwrite_pages, root_pages

    damaged = tmp_path / "damaged"
    shutil.copytree(run_folder, damaged)
    overwrite_pages(damaged / STORE_NAME, root_pages(damaged / STORE_NAME, ("robots",)))
    before = snapshot(damaged)
    with pytest.raises(DashboardError, match="damaged records"):
        create_app(damaged)
    refused = embevo("dashboard", damaged, "--port", "0")
    assert refused.code == 2 and len(refused.err_lines) == 1
    assert "damaged records" in refused.err
    assert snapshot(damaged) == before


def test_the_first_ctrl_c_stops_a_server_with_a_page_and_a_live_socket_open(run_folder):
    """One SIGINT (or SIGTERM) stops the server although a live socket and a kept-alive
    connection are open: it gives them a second, then closes them."""
    for sig in (signal.SIGINT, signal.SIGTERM):
        with socket.socket() as probe:
            probe.bind(("127.0.0.1", 0))
            port = probe.getsockname()[1]
        process = subprocess.Popen([sys.executable, "-m", "embevo", "dashboard", str(run_folder),
                                    "--port", str(port)],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            deadline = time.monotonic() + 120
            while True:
                try:
                    with urllib.request.urlopen(f"http://127.0.0.1:{port}/") as answer:
                        assert answer.status == 200
                    break
                except OSError:
                    assert time.monotonic() < deadline and process.poll() is None
                    time.sleep(0.2)
            kept = http.client.HTTPConnection("127.0.0.1", port, timeout=30)
            kept.request("GET", "/api/summary")
            kept.getresponse().read()
            with connect(f"ws://127.0.0.1:{port}/api/live?replicate=0&after=0") as live:
                live.recv(timeout=60)
                process.send_signal(sig)
                out, err = process.communicate(timeout=15)
            kept.close()
        finally:
            if process.poll() is None:
                process.kill()
                process.wait()
        assert process.returncode in (0, -sig, 128 + sig), err
        assert "Traceback" not in err
