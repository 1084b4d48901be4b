"""Set-up time of a large fleet: from ``load_scenario`` of a scenario file to the first step.

The fleet is ``bench_engine``'s (N aircraft at one per 0.09 km^2, random headings, altitudes
within +-20 m, each flying to the mirror point of the square), written as a scenario file of
``[[aircraft]]`` tables with every other key at its default (point nominal on altitude layers,
the product filter). Measured in this one process, seconds:

* ``load``: ``sw.load_scenario(path)`` (parse, validate, build the scenario);
* ``first step``: ``sw.simulate`` of the loaded scenario shortened to one step (plan, initial
  states, missions, the recorders, one compiled step and the run's result);
* ``load -> first step``: the sum, in wall time and in this process's CPU time (steadier on a
  shared machine);
* ``ordinary load``: the same file through ``tomllib`` and ``scenario_from_dict`` (table by
  table: the path every file took before, and still takes when it is not of the plain shape),
  CPU time;
* beside them one compiled engine step of the same fleet alone (the peer: what the flight
  itself costs per step on this machine now);

then ``safewing run FILE`` of the one-step file as a whole process (``--no-plots``): the wall
time from the process's start to its first step flown (import, load, the start check, the
run's set-up; ``run: 1st step``), and to its end (the run folder written; ``run``).

Run from the repository root::

    python benchmarks/bench_setup.py
    python benchmarks/bench_setup.py --sizes 1000 100000
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import subprocess
import sys
import tempfile
import time
import tomllib

import numpy as np

import bench_engine  # beside this script
import safewing as sw
from safewing.engine import CompiledEngine
from safewing.scenarios import scenario_from_dict


def one_step(scenario: sw.Scenario) -> sw.Scenario:
    """The scenario flown for one step only."""
    return dataclasses.replace(scenario, sim=dataclasses.replace(scenario.sim, duration=scenario.sim.dt))


def measure(count: int, seed: int, folder: str, peer: bool) -> dict[str, float]:
    states, goals = bench_engine.make_fleet(np.random.default_rng(seed), count)
    path = os.path.join(folder, f"fleet-{count}.toml")
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(bench_engine.fleet_toml(states, goals, bench_engine.DT))
    start, cpu = time.perf_counter(), time.process_time()
    scenario = sw.load_scenario(path)
    load = time.perf_counter() - start
    start = time.perf_counter()
    sw.simulate(one_step(scenario), record_every=1)
    first = time.perf_counter() - start
    cpu = time.process_time() - cpu
    ordinary = math.nan
    if peer:
        start = time.process_time()
        with open(path, "rb") as handle:
            data = tomllib.load(handle)
        assert scenario_from_dict(data, name=scenario.name) == scenario
        ordinary = time.process_time() - start
    engine = CompiledEngine.from_filter(bench_engine.make_filter(), threads=1)
    u_hat = sw.PointController()(0.0, states, goals)
    start = time.perf_counter()
    engine.step(states, u_hat, bench_engine.DT)
    kernel = time.perf_counter() - start
    # The command line as a whole process; the child notes the wall clock of its first step (its
    # progress callback, called once the first step is flown, --quiet or not).
    code = (
        "import sys, time, safewing.cli._common as c\n"
        "call = c.Progress.__call__\n"
        "def first(self, done, total, _seen=[]):\n"
        "    if not _seen: _seen.append(print(f'first step at {time.time()!r}', file=sys.stderr))\n"
        "    call(self, done, total)\n"
        "c.Progress.__call__ = first\n"
        "from safewing.cli import main\n"
        "sys.exit(main(sys.argv[1:]))\n"
    )
    start, wall = time.perf_counter(), time.time()
    done = subprocess.run(
        [sys.executable, "-c", code, "run", path, "--out", os.path.join(folder, f"run-{count}")]
        + ["--record-every", "1", "--force", "--no-plots", "--allow-unsafe-start", "--quiet"],
        capture_output=True,
        text=True,
    )
    cli = time.perf_counter() - start
    if done.returncode not in (0, 1):  # 1: the run flew and found a pair below D_s
        raise RuntimeError(done.stderr)
    flying = float(done.stderr.split("first step at ")[1].split()[0]) - wall
    return {
        "load": load,
        "first": first,
        "cpu": cpu,
        "ordinary": ordinary,
        "kernel": kernel,
        "flying": flying,
        "cli": cli,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 10000, 100000])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-peer", action="store_true", help="skip the ordinary-path load (tomllib, table by table)")
    args = parser.parse_args(argv)
    sw.simulate(sw.load_scenario("head-on", ["sim.duration=0.05"]))  # numba's cache loaded once
    print(
        f"{'N':>8} {'load s':>8} {'first step s':>13} {'load->step s':>13} {'(CPU s)':>8} {'ordinary load CPU s':>20} "
        f"{'engine step s':>14} "
        f"{'run: 1st step s':>16} {'run s':>7}"
    )
    with tempfile.TemporaryDirectory() as folder:
        for count in args.sizes:
            row = measure(count, args.seed, folder, not args.no_peer)
            total = row["load"] + row["first"]
            print(
                f"{count:>8} {row['load']:>8.3f} {row['first']:>13.3f} {total:>13.3f} {row['cpu']:>8.3f} "
                f"{row['ordinary']:>20.3f} "
                f"{row['kernel']:>14.4f} {row['flying']:>16.2f} {row['cli']:>7.2f}",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
