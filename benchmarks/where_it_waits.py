"""Where a working season's time goes, instruction by instruction: `perf` samples a season
of N robots, and the samples are named by the compiled season's own functions.

The season is numba code loaded from embevo's numba cache, which `perf` cannot name by
itself. A worker process builds the world (as `populations.py` does), steps one short
season so that every kernel is loaded, and writes `/tmp/perf-PID.map` (the file `perf`
reads for code it has no symbols for): the address of each function of each compiled
season kernel, from the kernel's object code in the cache. `perf record` then samples the
worker's seasons on the cpu-clock (a software event, so it works in virtual machines
without hardware counters) at a cost too small to change the step.

Prints ns per robot-step per function (libm's functions by name) and the instructions
where most samples fall, with the disassembly before each: a sample lands on the
instruction after the one that waits, so a hot instruction right after a load (or a
prefetch) marks that load's miss. Run it at two sizes to see what grows (docs/
performance.md, "Where a step among 10,086 robots waits").

Needs `perf` (apt: linux-perf) and permission to sample (root, or
kernel.perf_event_paranoid at most 1) and binutils (`nm`, `objdump`). It reads numba's
private cache layout (numba 0.6x): a diagnostic, not part of embevo.

Run: .venv/bin/python benchmarks/where_it_waits.py [--robots N] [--season S] [--rounds K]
     [--threads T] [--top M]
"""

from __future__ import annotations

import argparse
import collections
import glob
import os
import pickle
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve()
STEP = 0.01
OBJECTS = Path(tempfile.gettempdir()) / "embevo-where-it-waits"


def _elf(item):
    """The first ELF object file inside a numba cache entry (nested tuples)."""
    if isinstance(item, bytes | bytearray) and item[:4] == b"\x7fELF":
        return item
    if isinstance(item, tuple | list):
        for part in item:
            if (found := _elf(part)) is not None:
                return found
    return None


def _text_symbols(obj: Path) -> dict[str, tuple[int, int]]:
    out = subprocess.run(["nm", "-S", "--defined-only", str(obj)], capture_output=True,
                         text=True, check=True).stdout
    return {p[3]: (int(p[0], 16), int(p[1], 16)) for p in map(str.split, out.splitlines())
            if len(p) == 4 and p[2] in "tTwW"}


def write_perf_map() -> list[tuple[int, int, str, Path, int]]:
    """Write /tmp/perf-PID.map for every compiled kernel loaded from the cache; return
    (address, size, name, object file, offset in it) per function. The object code is
    read from embevo's own numba cache files, unpickled as numba itself loads them."""
    import gc

    from numba.core.dispatcher import Dispatcher

    OBJECTS.mkdir(exist_ok=True)
    rows = []
    for dispatcher in [o for o in gc.get_objects() if isinstance(o, Dispatcher)]:
        cache_path = getattr(getattr(dispatcher, "_cache", None), "_cache_path", None)
        if not dispatcher.overloads or not cache_path:
            continue
        stem = f"{dispatcher.py_func.__module__.rsplit('.', 1)[-1]}." \
               f"{dispatcher.py_func.__qualname__}"
        entries = sorted(glob.glob(os.path.join(cache_path, f"{stem}-*.nbc")),
                         key=os.path.getmtime)
        for result in dispatcher.overloads.values():
            name = result.fndesc.llvm_func_name
            try:
                address = result.library.get_pointer_to_function(name)
            except Exception:
                continue
            for entry in reversed(entries):
                elf = _elf(pickle.loads(Path(entry).read_bytes()))
                if elf is None:
                    continue
                obj = OBJECTS / (Path(entry).name + ".o")
                obj.write_bytes(elf)
                symbols = _text_symbols(obj)
                if name not in symbols:
                    continue
                base = address - symbols[name][0]
                rows += [(base + value, size, symbol, obj, value)
                         for symbol, (value, size) in symbols.items() if size]
                break
    rows = sorted(set(rows))
    with open(f"/tmp/perf-{os.getpid()}.map", "w") as out:
        out.writelines(f"{a:x} {size:x} {name}\n" for a, size, name, _, _ in rows)
    return rows


def worker(robots: int, threads: int, season: float, rounds: int) -> None:
    """Build the world, load every kernel, write the perf map and its table, say "ready",
    then step `rounds` seasons one after the other on "go" (the robots carry on, so that
    nothing but seasons is sampled) and print their ns per robot-step."""
    import numba

    sys.path.insert(0, str(HERE.parent))
    from populations import random_networks, tiled_world

    numba.set_num_threads(threads)
    networks, world = random_networks(robots), tiled_world(robots)
    world.configure(networks=networks)
    world.working_season(0.1)
    rows = write_perf_map()
    table = OBJECTS / f"functions-{os.getpid()}.txt"
    table.write_text("".join(f"{a:x} {s:x} {obj} {off:x} {n}\n" for a, s, n, obj, off in rows))
    world.configure(networks=networks)
    print("ready", table, flush=True)
    sys.stdin.readline()
    start = time.perf_counter()
    for _ in range(rounds):
        world.working_season(season)
    wall = time.perf_counter() - start
    print(f"{wall / (rounds * robots * season / STEP) * 1e9:.3f}", flush=True)


def _short(symbol: str) -> str:
    """A numba symbol's module and function (`contacts.resolve_contacts`)."""
    if not symbol.startswith("_ZN"):
        return symbol
    parts, i = [], 3
    while i < len(symbol) and symbol[i].isdigit():
        j = i
        while symbol[j].isdigit():
            j += 1
        n = int(symbol[i:j])
        parts.append(symbol[j:j + n])
        i = j + n
    return ".".join(parts[-2:])


def _outside(fields: list[str]) -> str:
    """How a sample outside the kernels is shown: its library and, for libm, the
    function (`perf script` fields after the address: symbol, then (library))."""
    library = fields[-1].strip("()").rsplit("/", 1)[-1] if fields else "?"
    symbol = fields[0] if len(fields) > 1 else ""
    return f"{library} {symbol}" if library.startswith("libm") else library


def _disassembly(obj: Path, offset: int, before: int = 8) -> list[str]:
    """The instructions of `obj` up to the one at `offset`, `before` of them before it."""
    out = subprocess.run(["objdump", "-d", "--no-show-raw-insn", "--start-address",
                          str(max(0, offset - 96)), "--stop-address", str(offset + 16),
                          str(obj)], capture_output=True, text=True).stdout
    lines = [line.split("<")[0].rstrip() for line in out.splitlines() if ":\t" in line]
    at = next((i for i, line in enumerate(lines)
               if int(line.split(":")[0], 16) == offset), len(lines) - 1)
    return lines[max(0, at - before):at + 1]


def report(samples: list[tuple[int, str]], functions: Path, ns: float, top: int) -> None:
    """Print ns per robot-step per function and at the hottest instructions."""
    rows = []
    for line in functions.read_text().splitlines():
        a, size, obj, off, name = line.split()
        rows.append((int(a, 16), int(size, 16), Path(obj), int(off, 16), name))
    by_function, by_place = collections.Counter(), collections.Counter()
    for ip, dso in samples:
        for a, size, obj, off, name in rows:
            if a <= ip < a + size:
                by_function[_short(name)] += 1
                by_place[(_short(name), obj, off + ip - a)] += 1
                break
        else:
            by_function[dso] += 1
    total = len(samples)
    print(f"{total} samples, {ns:.1f} ns a robot-step; ns a robot-step by function:")
    for name, count in by_function.most_common(12):
        print(f"  {count / total * ns:7.1f}  {name}")
    print(f"the {top} instructions most sampled (the sample falls after the one that waits):")
    for (name, obj, offset), count in by_place.most_common(top):
        print(f"  {count / total * ns:7.1f}  {name} +{offset:x}")
        for line in _disassembly(obj, offset):
            print(f"             {line}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robots", type=int, default=10086)
    parser.add_argument("--season", type=float, default=5.0, help="simulated seconds")
    parser.add_argument("--rounds", type=int, default=5, help="seasons sampled")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--top", type=int, default=8, help="instructions to show")
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.robots < 1 or args.season <= 0 or args.rounds < 1 or args.threads < 1:
        parser.error("robots, rounds and threads must be at least 1, the season above 0")
    if args.worker:
        worker(args.robots, args.threads, args.season, args.rounds)
        return
    for tool in ("perf", "nm", "objdump"):
        if shutil.which(tool) is None:
            sys.exit(f"{tool} is not installed (perf: apt-get install linux-perf; "
                     "nm, objdump: binutils)")
    process = subprocess.Popen(
        [sys.executable, str(HERE), "--worker", "--robots", str(args.robots), "--season",
         str(args.season), "--rounds", str(args.rounds), "--threads", str(args.threads)],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    ready = process.stdout.readline().split()
    if not ready or ready[0] != "ready":
        sys.exit("the worker did not start (see its error above)")
    data = OBJECTS / f"perf-{process.pid}.data"
    perf = subprocess.Popen(["perf", "record", "-q", "-e", "cpu-clock", "-F", "4000", "-p",
                             str(process.pid), "-o", str(data)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(1.0)
    if perf.poll() is not None:
        process.kill()
        sys.exit(f"perf record failed (permission to sample?): {perf.stderr.read().strip()}")
    process.stdin.write("go\n")
    process.stdin.flush()
    ns = float(process.stdout.readline())
    perf.send_signal(signal.SIGINT)
    perf.wait()
    process.wait()
    script = subprocess.run(["perf", "script", "-i", str(data), "-F", "ip,sym,dso"],
                            capture_output=True, text=True).stdout
    samples = [(int(p[0], 16), _outside(p[1:])) for p in map(str.split, script.splitlines())
               if p]
    report(samples, Path(ready[1]), ns, args.top)
    for done in (data, Path(ready[1]), Path(f"/tmp/perf-{process.pid}.map")):
        done.unlink(missing_ok=True)


if __name__ == "__main__":
    main()
