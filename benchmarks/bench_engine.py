"""Aircraft-steps per second: the compiled engine, the reference pipeline and pyrvo's ORCA.

Fleets of N aircraft at a fixed density of one aircraft per 0.09 km^2 (a square of side
``300 sqrt(N)`` m; about 3 neighbours each within R = 350 m), random headings, altitudes
within +-20 m, each flying to the mirror point of the square under the point controller. The
filter is the scenario files' default: h~ of h_turn (R = 350 m, beta = 0.5, eps from
``recommended_eps`` at dt = 0.005 s), alpha = 0.1 h^3, ``weights = "range"``,
``clip_nominal = True``, decentralised. All rows are measured in this one process:

* ``compiled``: ``PointController`` + ``CompiledEngine.step`` in closed loop on one thread
  (``threads=1``; the engine's share in brackets), then ``auto``: the same with
  ``threads="auto"`` (the parallel build on every core for N >= ``PARALLEL_MIN``);
* ``reference``: ``PointController`` + ``SafetyFilter.__call__`` + ``dynamics.step``;
* ``ORCA doStep``: pyrvo's ``RVOSimulator.do_step`` alone on the same positions (2-D;
  neighbour distance 350 m, 10 neighbours, time horizon 5 s, radius 2.5 m, max speed 25 m/s,
  preferred velocities toward the goals set once);
* ``ORCA from Python``: per step, the preferred velocities set from Python (one call per
  agent), ``do_step``, and the positions read back (one call per agent), as a simulator
  driving ORCA would.

All but ``auto`` run on one thread (pyrvo's RVO2 is built without OpenMP); ``cmp/ORCA`` compares
the one-thread engine with ORCA's one thread, ``auto/ORCA`` what a user gets from this machine.

Then the product path, on the same fleets written as a scenario file (``[[aircraft]]`` with
their positions, headings and goals, every other key at its default: point nominal on altitude
layers, the product filter): ``sw.simulate`` of the loaded scenario (default recorders, record
every 100 steps), the same run's controller + engine alone (the plan's nominal controller and
the compiled engine in closed loop, nothing else), the share of it ``simulate`` keeps, and
``safewing run FILE`` as a whole process (import, load, check, fly, write the run folder).

Then batches of K two-aircraft encounters packed as K worlds in one ``step`` call (each pair
within 200-600 m of each other, converging; the worlds overlap in space), as aircraft-steps/s
and one-minute encounters (12000 steps at dt = 0.005 s) per second. Finally numba's compile
time: the first ``step`` of a fresh process with an empty cache and with the cache warm.

Run from the repository root (pyrvo is in the ``bench`` extra)::

    python benchmarks/bench_engine.py
    python benchmarks/bench_engine.py --sizes 100 1000 --seconds 1
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

import safewing as sw
from safewing.barriers.turn import recommended_eps
from safewing.controllers import PointController
from safewing.dynamics import step
from safewing.engine import PARALLEL_MIN, CompiledEngine

DT = 0.005
RANGE = 350.0
AREA_PER_AIRCRAFT = 0.09e6  # m^2
ENCOUNTER_STEPS = 12000  # one minute at dt = 0.005 s


def make_filter() -> sw.SafetyFilter:
    limits = sw.FixedWingLimits(15.0, 25.0, math.radians(13.0), 3.9)
    turn = sw.TurnBarrier(limits, d_safe=5.0, delta=0.01, margin=0.1)
    turn = sw.TurnBarrier(limits, d_safe=5.0, delta=0.01, margin=0.1, eps=recommended_eps(turn, DT, RANGE))
    safe = sw.SensorCompatible(turn, sensing_range=RANGE, beta=0.5)
    return sw.SafetyFilter(safe, alpha=sw.Cubic(0.1), limits=limits, weights="range", clip_nominal=True)


def make_fleet(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray]:
    side = math.sqrt(count * AREA_PER_AIRCRAFT)
    states = np.column_stack(
        [rng.uniform(0.0, side, (count, 2)), rng.uniform(-np.pi, np.pi, count), rng.uniform(-20.0, 20.0, count)]
    )
    goals = np.column_stack([side - states[:, :2], states[:, 3]])
    return states, goals


def make_encounters(rng: np.random.Generator, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``count`` two-aircraft encounters: states (2K, 4), goals (2K, 3), world (2K,)."""
    distance = rng.uniform(200.0, 600.0, count)
    bearing = rng.uniform(-np.pi, np.pi, count)
    centre = rng.uniform(-1000.0, 1000.0, (count, 2))
    offset = 0.5 * distance[:, None] * np.column_stack([np.cos(bearing), np.sin(bearing)])
    first, second = centre - offset, centre + offset
    positions = np.stack([first, second], axis=1).reshape(-1, 2)
    heading = np.stack([bearing, bearing + np.pi], axis=1).reshape(-1) + rng.normal(0.0, 0.3, 2 * count)
    states = np.column_stack([positions, heading, np.zeros(2 * count)])
    goals = np.column_stack([np.stack([second + offset, first - offset], axis=1).reshape(-1, 2), np.zeros(2 * count)])
    return states, goals, np.repeat(np.arange(count), 2)


def closed_loop_compiled(engine, controller, states, goals, steps, world=None):
    x = states
    inside = 0.0
    start = time.perf_counter()
    for k in range(steps):
        u_hat = controller(k * DT, x, goals)
        begin = time.perf_counter()
        x = engine.step(x, u_hat, DT, world=world).next_states
        inside += time.perf_counter() - begin
    return time.perf_counter() - start, inside


def closed_loop_reference(filt, controller, states, goals, steps):
    x = states
    start = time.perf_counter()
    for k in range(steps):
        u_hat = controller(k * DT, x, goals)
        x = step(x, filt(x, u_hat).u, DT)
    return time.perf_counter() - start


def orca(states, goals, steps, driven: bool):
    import pyrvo

    sim = pyrvo.RVOSimulator(DT, RANGE, 10, 5.0, 5.0, 2.5, 25.0)
    for p in states[:, :2]:
        sim.add_agent((float(p[0]), float(p[1])))
    count = len(states)

    def preferred(positions):
        direction = goals[:, :2] - positions
        norm = np.maximum(np.linalg.norm(direction, axis=1, keepdims=True), 1e-9)
        return 20.0 * direction / norm

    for i, v in enumerate(preferred(states[:, :2])):
        sim.set_agent_pref_velocity(i, (float(v[0]), float(v[1])))
    positions = states[:, :2].copy()
    start = time.perf_counter()
    for _ in range(steps):
        if driven:
            for i, v in enumerate(preferred(positions).tolist()):
                sim.set_agent_pref_velocity(i, (v[0], v[1]))
        sim.do_step()
        if driven:
            positions = np.array([sim.get_agent_position(i).to_tuple() for i in range(count)])
    return time.perf_counter() - start


def fleet_toml(states: np.ndarray, goals: np.ndarray, duration: float) -> str:
    """The fleet as a scenario file: its aircraft, the sensing range and dt; defaults otherwise."""
    lines = ["[sensing]", f"range = {RANGE!r}", "", "[sim]", f"dt = {DT!r}", f"duration = {duration!r}", ""]
    for (x, y, theta, z), (gx, gy, gz) in zip(states.tolist(), goals.tolist(), strict=True):
        lines += [
            "[[aircraft]]",
            f"position = [{x!r}, {y!r}, {z!r}]",
            f"heading_deg = {math.degrees(theta)!r}",
            f"goal = [{gx!r}, {gy!r}, {gz!r}]",
            "",
        ]
    return "\n".join(lines)


def product_path(states: np.ndarray, goals: np.ndarray, seconds: float, folder: str) -> tuple[float, float, float]:
    """M aircraft-steps/s of ``sw.simulate``, of the same run's controller + engine, and of
    ``safewing run`` (whole process)."""
    from safewing.scenarios.build import plan

    count = len(states)
    steps = max(20, steps_for(count, seconds, 1e6))
    path = os.path.join(folder, f"fleet-{count}.toml")
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(fleet_toml(states, goals, steps * DT))
    scenario = sw.load_scenario(path)
    sw.simulate(sw.load_scenario("head-on", ["sim.duration=0.05"]))  # the recorders' kernels (cache load)
    start = time.perf_counter()
    sw.simulate(scenario, record_every=100)
    simulate_rate = steps * count / (time.perf_counter() - start)
    run = plan(scenario)
    engine = CompiledEngine.from_filter(run.safety_filter, threads=1)
    x = run.initial_states.copy()
    goals3 = np.array([route[-1] for route in run.routes])
    start = time.perf_counter()
    for k in range(steps):
        x = engine.step(x, run.controller(k * DT, x, goals3), DT).next_states
    loop_rate = steps * count / (time.perf_counter() - start)
    out = os.path.join(folder, f"run-{count}")
    start = time.perf_counter()
    subprocess.run(
        [
            sys.executable,
            "-m",
            "safewing",
            "run",
            path,
            "--out",
            out,
            "--record-every",
            "100",
            "--force",
            "--allow-unsafe-start",
        ],
        check=True,
        capture_output=True,
    )
    run_rate = steps * count / (time.perf_counter() - start)
    return simulate_rate, loop_rate, run_rate


def steps_for(count: int, seconds: float, rate: float) -> int:
    """Steps that take about ``seconds`` at ``rate`` aircraft-steps/s (at least 2)."""
    return max(2, int(seconds * rate / count))


def compile_times() -> tuple[float, float]:
    """First-step wall time of a fresh process with an empty numba cache, then with it warm."""
    code = (
        "import time; t = time.perf_counter(); import numpy as np; import bench_engine as b; "
        "from safewing.engine import CompiledEngine; e = CompiledEngine.from_filter(b.make_filter()); "
        "s, g = b.make_fleet(np.random.default_rng(0), 20); "
        "from safewing.controllers import PointController; "
        "e.step(s, PointController()(0.0, s, g), b.DT); print(time.perf_counter() - t)"
    )
    here = os.path.dirname(os.path.abspath(__file__))
    out = []
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        for _ in range(2):
            run = subprocess.run([sys.executable, "-c", code], cwd=here, env=env, capture_output=True, text=True)
            if run.returncode:
                raise RuntimeError(run.stderr)
            out.append(float(run.stdout.strip().splitlines()[-1]))
    return out[0], out[1]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[100, 1000, 10000, 100000])
    parser.add_argument("--encounters", type=int, nargs="+", default=[100, 1000, 10000])
    parser.add_argument("--seconds", type=float, default=2.0, help="target wall time per measurement")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--product-sizes", type=int, nargs="*", default=[1000, 10000], help="fleets flown through sw.simulate"
    )
    parser.add_argument("--no-compile-time", action="store_true", help="skip the fresh-process compile timing")
    args = parser.parse_args(argv)

    import numba
    import pyrvo  # noqa: F401  (fail early when the bench extra is missing)

    rng = np.random.default_rng(args.seed)
    filt = make_filter()
    engine = CompiledEngine.from_filter(filt, threads=1)
    parallel = CompiledEngine.from_filter(filt)
    controller = PointController(gain=0.1, offset=1.0)
    warm_states, warm_goals = make_fleet(rng, 20)
    engine.step(warm_states, controller(0.0, warm_states, warm_goals), DT)  # numba (cache load)
    warm_states, warm_goals = make_fleet(rng, PARALLEL_MIN)
    parallel.step(warm_states, controller(0.0, warm_states, warm_goals), DT)
    filt(warm_states, controller(0.0, warm_states, warm_goals))

    print(f"numba {numba.__version__}, numpy {np.__version__}, {os.cpu_count()} cores; dt = {DT} s, R = {RANGE} m")
    header = (
        f"{'N':>7s} {'nbrs':>5s} {'compiled':>9s} {'(engine)':>9s} {'auto':>7s} {'(engine)':>9s} "
        f"{'reference':>9s} {'ORCA step':>9s} {'ORCA py':>8s} {'cmp/ref':>7s} {'cmp/ORCA':>8s} {'auto/ORCA':>9s} "
        f"{'cmp/ORCApy':>10s}"
    )
    print("aircraft-steps per second (M), closed loop")
    print(header)
    for count in args.sizes:
        states, goals = make_fleet(rng, count)
        first = engine.step(states, controller(0.0, states, goals), DT)
        neighbours = first.neighbours.mean()
        loop, inside = closed_loop_compiled(engine, controller, states, goals, s := steps_for(count, args.seconds, 2e6))
        compiled, engine_only = s * count / loop, s * count / inside
        loop, inside = closed_loop_compiled(parallel, controller, states, goals, s)
        auto, auto_engine = s * count / loop, s * count / inside
        s = steps_for(count, args.seconds, 2e5)
        reference = s * count / closed_loop_reference(filt, controller, states, goals, s)
        s = steps_for(count, args.seconds, 1e6)
        orca_bare = s * count / orca(states, goals, s, driven=False)
        s = steps_for(count, args.seconds, 4e5)
        orca_driven = s * count / orca(states, goals, s, driven=True)
        print(
            f"{count:7d} {neighbours:5.2f} {compiled / 1e6:9.3f} {engine_only / 1e6:9.3f} {auto / 1e6:7.3f} "
            f"{auto_engine / 1e6:9.3f} {reference / 1e6:9.3f} {orca_bare / 1e6:9.3f} {orca_driven / 1e6:8.3f} "
            f"{compiled / reference:7.1f} {compiled / orca_bare:8.2f} {auto / orca_bare:9.2f} "
            f"{compiled / orca_driven:10.2f}",
            flush=True,
        )

    print("the product path: a scenario file of the same fleet, sw.simulate and safewing run (M aircraft-steps/s)")
    print(f"{'N':>7s} {'simulate':>9s} {'ctrl+eng':>9s} {'share':>6s} {'sim/ORCA':>8s} {'run (proc)':>10s}")
    with tempfile.TemporaryDirectory() as folder:
        for count in args.product_sizes:
            states, goals = make_fleet(rng, count)
            simulate_rate, loop_rate, run_rate = product_path(states, goals, args.seconds, folder)
            s = steps_for(count, args.seconds, 1e6)
            orca_bare = s * count / orca(states, goals, s, driven=False)
            print(
                f"{count:7d} {simulate_rate / 1e6:9.3f} {loop_rate / 1e6:9.3f} {simulate_rate / loop_rate:6.2f} "
                f"{simulate_rate / orca_bare:8.2f} {run_rate / 1e6:10.3f}",
                flush=True,
            )

    print("batches of two-aircraft encounters packed as worlds (one step call per step, one thread)")
    print(f"{'K':>7s} {'M aircraft-steps/s':>19s} {'(engine)':>10s} {'1-min encounters/s':>19s}")
    for count in args.encounters:
        states, goals, world = make_encounters(rng, count)
        engine.step(states, controller(0.0, states, goals), DT, world=world)
        s = steps_for(2 * count, args.seconds, 2e6)
        loop, inside = closed_loop_compiled(engine, controller, states, goals, s, world=world)
        rate, engine_rate = s * 2 * count / loop, s * 2 * count / inside
        print(
            f"{count:7d} {rate / 1e6:19.3f} {engine_rate / 1e6:10.3f} {rate / (2 * ENCOUNTER_STEPS):19.1f}", flush=True
        )

    if not args.no_compile_time:
        cold, warm = compile_times()
        print(f"first step of a fresh process: {cold:.1f} s with an empty numba cache, {warm:.2f} s with it warm")
    return 0


if __name__ == "__main__":
    sys.exit(main())
