"""What lanes wait with (`world.waiting`, `lanes.meet`): atomics that lose no update
between threads, a sleep that ends when the word changes and is woken, and a lane that
comes to a gate long before the others sleeping there instead of keeping its core."""

import threading
import time

import numba
import numpy as np
import pytest

from embevo.world.lanes import MEETINGS, SLEEPERS, meet, new_gates
from embevo.world.waiting import FUTEX, atomic_add, atomic_read, sleep_while, wake_all

LONG = 60.0
"""Seconds a test waits for a thread before it calls it hung (a busy machine may keep a
thread from a core for a while, never for this long)."""


@numba.njit(nogil=True)
def _add_many(word, times):
    for _ in range(times):
        atomic_add(word, 0, 1)


@numba.njit(nogil=True)
def _sleep_until_changed(word, value):
    """Sleep at word[0] while it holds `value`; how many times the sleep ended."""
    wakings = 0
    while atomic_read(word, 0) == value:
        sleep_while(word, 0, value)
        wakings += 1
    return wakings


@numba.njit(nogil=True)
def _sleep_once(word, value):
    sleep_while(word, 0, value)
    return atomic_read(word, 0)


@numba.njit(nogil=True)
def _change_and_wake(word):
    atomic_add(word, 0, 1)
    wake_all(word, 0)


@numba.njit(nogil=True)
def _meet(gate, lanes):
    meet(gate, lanes)


def _in_thread(target, *args) -> tuple[threading.Thread, dict]:
    """`target(*args)` started on a thread; its result and thread CPU time land in the
    dict once it ends."""
    out: dict = {}

    def run():
        start = time.thread_time()
        out["result"] = target(*args)
        out["cpu"] = time.thread_time() - start

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, out


def test_atomic_adds_from_three_threads_lose_no_update():
    word = np.zeros(1, dtype=np.int64)
    threads = [_in_thread(_add_many, word, 200_000)[0] for _ in range(3)]
    for thread in threads:
        thread.join(LONG)
    assert word[0] == 600_000


def test_a_sleep_at_a_word_that_no_longer_holds_the_value_returns_at_once():
    word = np.array([7], dtype=np.int64)
    thread, out = _in_thread(_sleep_until_changed, word, 6)
    thread.join(LONG)
    assert not thread.is_alive()
    assert out["result"] == 0


def test_a_thread_sleeping_at_a_word_is_woken_when_it_changes():
    word = np.zeros(1, dtype=np.int64)
    thread, out = _in_thread(_sleep_until_changed, word, 0)
    time.sleep(0.3)
    assert thread.is_alive()
    _change_and_wake(word)
    thread.join(LONG)
    assert not thread.is_alive()
    assert out["result"] >= 1


def test_a_sleep_no_one_ends_ends_by_itself():
    """A wake-up lost by any mistake would cost SLEEP_NS, not a hang: a thread sleeping at
    a word that keeps its value and that no one wakes comes back on its own."""
    word = np.array([3], dtype=np.int64)
    thread, out = _in_thread(_sleep_once, word, 3)
    thread.join(LONG)
    assert not thread.is_alive()
    assert out["result"] == 3


@pytest.mark.skipif(FUTEX is None, reason="a lane sleeps on a futex on Linux only; "
                                          "elsewhere it yields between looks")
def test_a_lane_long_first_at_the_gate_sleeps_there_and_is_woken():
    """The first lane waits 1 s of wall time for the second, but spends little of it on
    a core (a lane that kept looking would spend nearly all of it); when the second
    comes, the first goes on, and no lane is left counted as sleeping."""
    gate = new_gates(1, 2)[0]
    _meet(new_gates(1, 1)[0], 1)
    thread, out = _in_thread(_meet, gate, 2)
    time.sleep(1.0)
    assert thread.is_alive()
    _meet(gate, 2)
    thread.join(LONG)
    assert not thread.is_alive()
    assert out["cpu"] < 0.2
    assert gate[MEETINGS] == 1 and gate[SLEEPERS] == 0
