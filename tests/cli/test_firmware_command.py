"""`embevo firmware`: an export from a run's records, from a config with a bare chromosome
or the hand-designed network, checked with --check; every refusal is exit 2, one line,
and nothing written."""

from __future__ import annotations

import shutil
import sqlite3

import numpy as np
import pytest

from embevo.firmware.controller import Controller
from embevo.firmware.toolchain import HostController, build_host_library
from embevo.monitor.store import STORE_NAME
from embevo.radio.birth import bit_string
from tests.kits.commands import embevo, snapshot
from tests.kits.controllers import evolved, hand_designed, short_run

FILES = ["embevo_controller.h", "embevo_controller.c", "main.c", "Makefile"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    return short_run(tmp_path_factory.mktemp("firmware-cli") / "run", generations=3)


def exported(folder) -> HostController:
    return HostController(build_host_library(folder))


def test_a_recorded_robot_exports_as_it_ran(tmp_path, run):
    out = tmp_path / "fw"
    done = embevo("firmware", run, "--robot", 4, "--generation", 2, "--out", out)
    assert done.code == 0, done.err
    assert done.out.split() == [str(out / name) for name in FILES]
    robot = evolved(run, 1)[3]
    assert (exported(out).commands() == robot.commands()).all()
    assert "robot 4 of replicate 0, generation 2" in (out / FILES[0]).read_text()


def test_the_last_generation_is_the_default(tmp_path, run):
    out = tmp_path / "fw"
    assert embevo("firmware", run, "--robot", 2, "--out", out, "--no-firmware").code == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES[:2])
    assert (exported(out).commands() == evolved(run, 2)[1].commands()).all()


def test_a_bare_chromosome_and_the_hand_designed_network_export_from_a_preset(tmp_path):
    hand = embevo("firmware", "exp1-hand", "--hand-designed", "--out", tmp_path / "hand")
    assert hand.code == 0, hand.err
    assert (exported(tmp_path / "hand").commands() == hand_designed().commands()).all()
    want = hand_designed(replicate=2)
    bits = want.chromosome.copy()
    bits[:2] = 1  # sensor 1 off
    bare = embevo("firmware", "exp1-hand", "--replicate", 2, "--chromosome",
                  bit_string(bits), "--out", tmp_path / "bare")
    assert bare.code == 0, bare.err
    again = Controller.checked(want.spec, want.connectivity, bits, False)
    assert (exported(tmp_path / "bare").commands() == again.commands()).all()
    assert exported(tmp_path / "bare").sensor_mask == 0xFFFC


def test_check_builds_it_everywhere_and_says_what_it_measured(tmp_path, run):
    done = embevo("firmware", run, "--robot", 1, "--out", tmp_path / "fw", "--check")
    assert done.code == 0, done.err
    assert "all 65,536 codes give embevo's command" in done.err
    assert "4114 codes over the UART, all give embevo's command" in done.err
    assert "B flash" in done.err and "control period" in done.err
    assert sorted(p.name for p in (tmp_path / "fw").iterdir()) == sorted(FILES)


def damaged_copy(run, tmp_path, chromosome: bytes):
    copy = tmp_path / "damaged"
    shutil.copytree(run, copy)
    with sqlite3.connect(copy / STORE_NAME) as db:
        db.execute("UPDATE robots SET chromosome = ? WHERE robot = 3", (chromosome,))
    return copy


REFUSALS = {
    "no such robot": (["--robot", 9], "no robot 9"),
    "no such generation": (["--robot", 1, "--generation", 4], "--generation must be 1..3"),
    "generation 0": (["--robot", 1, "--generation", 0], "--generation must be 1..3"),
    "no such replicate": (["--robot", 1, "--replicate", 5], "records replicates [0]"),
    "no robot given": ([], "--robot is needed"),
    "a chromosome with a run": (["--robot", 1, "--chromosome", "01"], "for a config"),
}


@pytest.mark.parametrize("case", list(REFUSALS))
def test_a_robot_the_run_does_not_hold_is_refused(tmp_path, run, case):
    extra, message = REFUSALS[case]
    before = snapshot(run)
    refused = embevo("firmware", run, *extra, "--out", tmp_path / "fw")
    assert refused.code == 2 and len(refused.err_lines) == 1, refused.err
    assert message in refused.err
    assert not (tmp_path / "fw").exists() and snapshot(run) == before


@pytest.mark.parametrize(("chromosome", "message"), [
    (b"\x00\x01" * 5, "is damaged (10 values, the network needs 222 bits)"),
    (bytes([0, 1, 7]) * 74, "is damaged (222 values"),
])
def test_a_damaged_chromosome_in_the_records_is_refused(tmp_path, run, chromosome, message):
    copy = damaged_copy(run, tmp_path, chromosome)
    refused = embevo("firmware", copy, "--robot", 3, "--out", tmp_path / "fw")
    assert refused.code == 2 and len(refused.err_lines) == 1, refused.err
    assert message in refused.err and not (tmp_path / "fw").exists()


@pytest.mark.parametrize(("argv", "message"), [
    (["--chromosome", "01" * 111 + "2"], "a bit string holds only 0 and 1"),
    (["--chromosome", "01" * 50], "a chromosome of 100 bits, the network 7x7x2 needs 222"),
    (["--chromosome", "0" * 222, "--hand-designed"], "give --chromosome BITS or"),
    ([], "give --chromosome BITS or"),
    (["--hand-designed", "--robot", 1], "are for a run folder"),
])
def test_a_damaged_or_foreign_bare_chromosome_is_refused(tmp_path, argv, message):
    refused = embevo("firmware", "exp1-hand", *argv, "--out", tmp_path / "fw")
    assert refused.code == 2 and len(refused.err_lines) == 1, refused.err
    assert message in refused.err and not (tmp_path / "fw").exists()


def test_the_hand_designed_network_needs_its_discriminators(tmp_path):
    config = tmp_path / "two.toml"
    config.write_text('extends = "exp1"\n[network]\ngroups = 2\nneurons = 8\n')
    refused = embevo("firmware", config, "--hand-designed", "--out", tmp_path / "fw")
    assert refused.code == 2 and len(refused.err_lines) == 1, refused.err
    assert "needs 5 discriminators" in refused.err and not (tmp_path / "fw").exists()


def test_a_folder_that_cannot_be_written_is_refused(tmp_path, run):
    """/proc/self takes no new files, even from root."""
    refused = embevo("firmware", run, "--robot", 1, "--out", "/proc/self/embevo-fw")
    assert refused.code == 2 and len(refused.err_lines) == 1, refused.err
    assert "cannot write in /proc/self" in refused.err
    missing = embevo("firmware", run, "--robot", 1, "--out", tmp_path / "no" / "fw")
    assert missing.code == 2 and "does not exist" in missing.err
    assert not (tmp_path / "no").exists()


def test_an_output_path_that_is_a_file_or_holds_an_export_is_refused(tmp_path, run):
    (tmp_path / "file").write_text("x")
    refused = embevo("firmware", run, "--robot", 1, "--out", tmp_path / "file")
    assert refused.code == 2 and "is not a folder" in refused.err
    assert (tmp_path / "file").read_text() == "x"
    assert embevo("firmware", run, "--robot", 1, "--out", tmp_path / "fw").code == 0
    before = snapshot(tmp_path / "fw")
    again = embevo("firmware", run, "--robot", 2, "--out", tmp_path / "fw")
    assert again.code == 2 and "use --force" in again.err and len(again.err_lines) == 1
    assert snapshot(tmp_path / "fw") == before
    forced = embevo("firmware", run, "--robot", 2, "--out", tmp_path / "fw", "--force")
    assert forced.code == 0 and snapshot(tmp_path / "fw") != before
    assert np.array_equal(exported(tmp_path / "fw").commands(), evolved(run, 2)[1].commands())


@pytest.mark.parametrize(("argv", "message"), [
    (["--controller", "c"], "give --processes as well"),
    (["--processes", "--controller", "rust"], "must be one of python, c, got 'rust'"),
])
def test_run_refuses_a_controller_it_cannot_use(tmp_path, argv, message):
    refused = embevo("run", "exp3", *argv, "--out", tmp_path / "run")
    assert refused.code == 2 and len(refused.err_lines) == 1, refused.err
    assert message in refused.err and not (tmp_path / "run").exists()


def test_a_check_that_cannot_run_exports_nothing(tmp_path, run, monkeypatch):
    """--check without avr-gcc on the PATH: one line naming it, and no export."""
    bare = tmp_path / "bin"
    bare.mkdir()
    for tool in ("gcc", "make", "pkg-config"):
        (bare / tool).symlink_to(shutil.which(tool))
    monkeypatch.setenv("PATH", str(bare))
    refused = embevo("firmware", run, "--robot", 1, "--out", tmp_path / "fw", "--check")
    assert refused.code == 2 and len(refused.err_lines) == 1, refused.err
    assert refused.err_lines[0] == "error: avr-gcc is not installed (apt-get install " \
                                    "gcc-avr avr-libc)"
    assert not (tmp_path / "fw").exists()
