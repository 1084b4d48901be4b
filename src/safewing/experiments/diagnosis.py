"""``safewing diagnose``: the closest pair before a run's first separation violation, and the stuck groups.

Separation (``diagnosis.csv``, ``diagnosis.png``, ``diagnosis.json``): the closest pair of the
first state closer than D_s (or of the closest state of the run), traced over the window before
it, see :func:`diagnose`.

Stuck groups (``stuck.json``, ``stuck.csv``, ``stuck.png``, written only when some aircraft was
counted stuck), see :func:`stuck_groups`. The definitions:

Stuck time
    The liveness recorder's own (:class:`safewing.metrics.LivenessRecorder`, run with
    ``trace=True`` beside the core one, which leaves the run and its arrays unchanged): once a
    second it counts an aircraft stuck when it has been in the airspace a whole
    ``mission.stuck_window_s``, has not arrived, and came less than ``mission.stuck_progress_m``
    closer to its waypoint over that window. A sample counted stuck covers the steps up to the
    next sample, so an aircraft's stuck steps add up to its ``stuck_s``. Its stuck interval runs
    from its first stuck sample to the end of its last one (``stuck_from_s``, ``stuck_until_s``;
    ``stuck_spells`` counts the separate runs of stuck samples inside it; the window without
    progress that led to the first one began ``stuck_window_s`` earlier). Its distances to goal
    are the recorder's distances to the current waypoint at the first and the last stuck sample.
Coupling
    At a recorded step, a sensed pair (inside sensing range, as the filter saw it) is coupled when
    both aircraft are constrained (filter status optimal: an active barrier row) -- *constrained
    together* -- or when they are closer than ``coupling_distance_m`` (default: one turning
    diameter at top speed, ``2 v_max / omega_max``, 220 m with the default limits, the scale of the
    shared evading turn). Two aircraft are coupled while ``i`` is stuck when their coupled steps
    during ``i``'s stuck time add up to at least ``coupling_min_s`` (default 10 s, a sixth of the
    default window, so that a brief encounter does not join a group). The run
    records statuses per aircraft, not which pair's row is active (that needs the replay recorder
    and the reference pipeline, which would change the run diagnosed), so with several aircraft
    in range *constrained together* may count a row that belongs to a third aircraft.
Groups
    The connected components, holding at least one stuck aircraft, of the graph that joins two
    aircraft coupled during the stuck time of either (transitive closure); built from the aircraft
    stuck longest down, numbered in that order. A group of one is an aircraft stuck without a
    partner (e.g. one orbiting its own goal). A member never counted stuck is a *partner*
    (``stuck_s = 0``, e.g. an aircraft that arrived and orbits its goal); its interval is the
    group's and its measures are taken over the group's stuck time (the union of the stuck
    members' stuck steps), while a stuck member's are taken over its own.
Measures
    ``constrained_while_stuck_s``: time with filter status optimal during the member's stuck time
    (``constrained_s`` is the recorder's figure for the whole run); ``turn_rate_mean_rad_s``: the
    mean heading rate flown (from the recorded headings, unwrapped) during that time, positive to
    the left, and ``same_sign_turn_fraction`` the share of those steps turning in that sense;
    ``closest_member_m``: the member's closest approach to another member during the group's stuck
    time. Per group: its interval, closest approach between members (pair and time), the coupled
    pairs with their coupled and constrained-together times and closest approach (during the stuck
    time of either aircraft of the pair), and ``shared_turn``: the group has two members or more,
    every member turned on average in one sense, and in that sense for at least
    ``SHARED_TURN_FRACTION`` (2/3) of its stuck time -- the signature of mutual circling, where
    the aircraft fly the barrier's shared evading turn.

The CLI (``safewing diagnose``) prints ``diagnosis.json`` and then one line per group (ids, stuck
times, distances to goal at the start and end of each stuck interval), or one line saying no
aircraft was counted stuck.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from ..barriers import SensorCompatible, TurnBarrier, lie_derivative
from ..errors import ParameterError
from ..filters import OPTIMAL
from ..metrics import LivenessRecorder
from ..plots import new_figure
from ..results import SimResult
from ..runs import load_any
from ..scenarios.build import build_barrier
from ..sensing import positions
from ..sim import simulate

__all__ = [
    "DIAGNOSIS_COLUMNS",
    "PLOTTED_GROUPS",
    "SHARED_TURN_FRACTION",
    "STUCK_COLUMNS",
    "STUCK_FILES",
    "Diagnosis",
    "diagnose",
    "diagnose_run",
    "plot_stuck_group",
    "stuck_groups",
]

DIAGNOSIS_COLUMNS = (
    "step",
    "t_s",
    "distance_m",
    "h",
    "amplitude_m2",
    "heading_difference_deg",
    "a_omega_i",
    "a_omega_j",
    "omega_i",
    "omega_j",
    "v_i",
    "v_j",
    "status_i",
    "status_j",
)


def diagnose(
    source: str,
    overrides,
    out: Path,
    window_s: float = 3.0,
    coupling_distance_m: float | None = None,
    coupling_min_s: float = 10.0,
) -> dict:
    """Trace the closest pair of a run in the steps before its first separation violation.

    Runs the scenario recording every step, takes the first state closer than d_safe (or the
    closest state of the run when there is none), and writes, for the pair involved and the
    ``window_s`` seconds before it: distance, barrier value, the amplitude ``|X + iY|`` of h_turn,
    heading difference, each aircraft's ``L_g h`` turn component and the commands
    (``diagnosis.csv``, ``diagnosis.png``, ``diagnosis.json``). When some aircraft was counted
    stuck it also writes the stuck groups (``stuck.json``, ``stuck.csv``, ``stuck.png``, see
    ``safewing.experiments.diagnose_run``).

    Parameters
    ----------
    source : str
        A scenario file, built-in name or mission (as :func:`safewing.runs.load_any`).
    overrides : sequence of str
        ``"dotted.key=value"`` strings.
    out : Path
        Folder the files are written to (created if needed).
    window_s : float
        Seconds traced before the violation, > 0.
    coupling_distance_m, coupling_min_s : float, optional
        The stuck groups' coupling, see ``safewing.experiments.stuck_groups``.

    Returns
    -------
    dict
        The content of ``diagnosis.json``.
    """
    return diagnose_run(source, overrides, out, window_s, coupling_distance_m, coupling_min_s).summary


@dataclass(frozen=True)
class Diagnosis:
    """What :func:`diagnose_run` found.

    Attributes
    ----------
    summary : dict
        The separation diagnosis (the content of ``diagnosis.json``).
    stuck : dict
        The stuck groups (:func:`stuck_groups`; the content of ``stuck.json`` when its
        ``groups`` is not empty, else no stuck file is written and any left in the folder by an
        earlier diagnosis is removed).
    files : tuple of Path
        The files written.
    """

    summary: dict
    stuck: dict
    files: tuple[Path, ...]


def diagnose_run(
    source: str,
    overrides,
    out: Path,
    window_s: float = 3.0,
    coupling_distance_m: float | None = None,
    coupling_min_s: float = 10.0,
) -> Diagnosis:
    """Run a scenario once, recording every step; write the separation diagnosis and the stuck groups.

    The run is the one :func:`diagnose` always flew (the scenario's own engine and recorders) with
    the liveness recorder's per-sample trace beside it, which changes no state or command.

    Parameters
    ----------
    source : str
        A scenario file, built-in name or mission (as :func:`safewing.runs.load_any`).
    overrides : sequence of str
        ``"dotted.key=value"`` strings.
    out : Path
        Folder the files are written to (created if needed).
    window_s : float
        Seconds traced before the violation, > 0.
    coupling_distance_m : float, optional
        Distance below which a sensed pair counts as coupled, m > 0 (default ``2 v_max / omega_max``).
    coupling_min_s : float
        Coupled time that makes two aircraft partners, s >= 0.

    Returns
    -------
    Diagnosis
    """
    if not (isinstance(window_s, (int, float)) and math.isfinite(window_s) and window_s > 0):
        raise ParameterError(f"window_s: expected a number of seconds > 0, got {window_s!r}")
    _check_coupling(coupling_distance_m, coupling_min_s)
    scenario = load_any(source, overrides)
    result = simulate(scenario, recorders=[LivenessRecorder(trace=True)])
    out = Path(out)
    summary = _separation(result, out, window_s)
    stuck = stuck_groups(result, coupling_distance_m, coupling_min_s)
    files = [out / "diagnosis.csv", out / "diagnosis.json", out / "diagnosis.png"]
    if stuck["groups"]:
        files += _write_stuck(result, stuck, out)
    else:  # a folder diagnosed before (--force) keeps no stuck files of another run
        for name in STUCK_FILES:
            (out / name).unlink(missing_ok=True)
    return Diagnosis(summary, stuck, tuple(files))


def _separation(result: SimResult, out: Path, window_s: float) -> dict:
    """The separation diagnosis of a run recorded at every step (the files and ``diagnosis.json``)."""
    scenario = result.scenario
    d_safe, dt = scenario.barrier.d_safe, scenario.sim.dt
    below = np.flatnonzero(result.min_separation < d_safe)
    violated = bool(below.size)
    k_end = int(below[0]) if violated else int(np.argmin(result.min_separation))
    k_end = min(k_end, result.u_safe.shape[0] - 1)
    p = positions(result.states[k_end])
    distance, index = cKDTree(p).query(p, k=2)
    first = int(np.argmin(distance[:, 1]))
    i, j = sorted((first, int(index[first, 1])))
    barrier = build_barrier(scenario).for_pairs(np.array([i]), np.array([j]))
    turn = barrier.barrier if isinstance(barrier, SensorCompatible) else barrier
    steps = np.arange(max(0, k_end - int(round(window_s / dt))), k_end + 1)
    x1, x2 = result.states[steps, i], result.states[steps, j]
    h, grad = barrier.value_and_grad(x1, x2)
    a1, a2 = lie_derivative(grad, x1, x2)
    if isinstance(turn, TurnBarrier):
        _, big_x, big_y = turn.sinusoid(x1, x2)
        amplitude = np.hypot(big_x, big_y)
    else:
        amplitude = np.full(len(steps), np.nan)
    heading = np.degrees(np.arctan2(np.sin(x1[:, 2] - x2[:, 2]), np.cos(x1[:, 2] - x2[:, 2])))
    u = result.u_safe[steps]
    status = result.status[steps]
    table = np.column_stack(
        [
            steps,
            steps * dt,
            np.linalg.norm(positions(x1) - positions(x2), axis=1),
            h,
            amplitude,
            heading,
            a1[:, 1],
            a2[:, 1],
            u[:, i, 1],
            u[:, j, 1],
            u[:, i, 0],
            u[:, j, 0],
            status[:, i],
            status[:, j],
        ]
    )
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "diagnosis.csv", "w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(DIAGNOSIS_COLUMNS)
        writer.writerows(table.tolist())
    sign_flips = int(np.count_nonzero(np.diff(np.sign(a1[:, 1])) != 0))
    omega_span = 2.0 * scenario.vehicle.omega_max
    summary = {
        "scenario": scenario.name,
        "violated": violated,
        "step": k_end,
        "t_s": k_end * dt,
        "pair": [i, j],
        "separation_m": float(result.min_separation[k_end]),
        "h_at_window_start": float(h[0]),
        "h_at_end": float(h[-1]),
        "a_omega_sign_flips": sign_flips,
        "omega_bound_flips_i": int(np.count_nonzero(np.abs(np.diff(u[:, i, 1])) >= 0.98 * omega_span)),
        "omega_bound_flips_j": int(np.count_nonzero(np.abs(np.diff(u[:, j, 1])) >= 0.98 * omega_span)),
        "min_amplitude_m2": float(np.nanmin(amplitude)) if np.isfinite(amplitude).any() else None,
        "eps_m2": getattr(turn, "eps", None),
    }
    (out / "diagnosis.json").write_text(json.dumps(summary, indent=2) + "\n")
    fig = new_figure(figsize=(8, 9), layout="constrained")
    axes = fig.subplots(4, 1, sharex=True)
    t = steps * dt
    axes[0].plot(t, table[:, 2], label="distance")
    axes[0].plot(t, h, label="h")
    axes[0].axhline(d_safe, color="red", ls="--", lw=0.8, label="D_s")
    axes[0].axhline(0.0, color="k", lw=0.5)
    axes[0].legend(fontsize=7)
    axes[0].set_title(
        f"{scenario.name}: aircraft {i} and {j}, "
        f"{'violation' if violated else 'closest approach'} at t = {k_end * dt:.3f} s"
    )
    axes[1].semilogy(t, np.maximum(amplitude, 1e-6))
    axes[1].set_ylabel("|X + iY| [m^2]")
    axes[2].plot(t, a1[:, 1], lw=0.8, label=f"dh/dtheta, aircraft {i}")
    axes[2].plot(t, a2[:, 1], lw=0.8, label=f"dh/dtheta, aircraft {j}")
    axes[2].legend(fontsize=7)
    axes[3].plot(t, u[:, i, 1], lw=0.8, label=f"omega {i}")
    axes[3].plot(t, u[:, j, 1], lw=0.8, label=f"omega {j}")
    axes[3].set_ylabel("omega [rad/s]")
    axes[3].set_xlabel("t [s]")
    axes[3].legend(fontsize=7)
    fig.savefig(out / "diagnosis.png", dpi=110)
    return summary


# --------------------------------------------------------------------------- stuck groups

#: A group shows a shared turn when every member turned, on average, in one sense, and in that
#: sense for at least this share of its stuck time.
SHARED_TURN_FRACTION = 2.0 / 3.0

#: Columns of ``stuck.csv``: one row per member of each group (empty cells where a value is None).
STUCK_COLUMNS = (
    "group",
    "aircraft",
    "stuck",
    "stuck_s",
    "stuck_from_s",
    "stuck_until_s",
    "stuck_spells",
    "goal_distance_start_m",
    "goal_distance_end_m",
    "constrained_s",
    "constrained_while_stuck_s",
    "turn_rate_mean_rad_s",
    "same_sign_turn_fraction",
    "closest_member_m",
)

#: The files of the stuck groups, written only when some aircraft was counted stuck.
STUCK_FILES = ("stuck.json", "stuck.csv", "stuck.png")

#: Groups drawn in ``stuck.png`` (the longest stuck first); ``stuck.json`` and ``stuck.csv`` hold all.
PLOTTED_GROUPS = 6


def _check_coupling(coupling_distance_m, coupling_min_s) -> None:
    if coupling_distance_m is not None and not (
        isinstance(coupling_distance_m, (int, float))
        and not isinstance(coupling_distance_m, bool)
        and math.isfinite(coupling_distance_m)
        and coupling_distance_m > 0
    ):
        raise ParameterError(f"coupling_distance_m: expected a distance in m > 0, got {coupling_distance_m!r}")
    if not (
        isinstance(coupling_min_s, (int, float))
        and not isinstance(coupling_min_s, bool)
        and math.isfinite(coupling_min_s)
        and coupling_min_s >= 0
    ):
        raise ParameterError(f"coupling_min_s: expected a number of seconds >= 0, got {coupling_min_s!r}")


def _trace(result: SimResult) -> tuple[np.ndarray, np.ndarray, np.ndarray, float]:
    """The liveness recorder's per-sample trace: sample steps (S,), distances (S, N), flags (S, N), period."""
    keys = ("liveness.sample_steps", "liveness.goal_distance_m", "liveness.stuck")
    if not all(key in result.extras for key in keys) or "liveness.sample_period_s" not in result.stats:
        raise ParameterError(
            "result: expected a run with the liveness trace (simulate(..., recorders=[LivenessRecorder(trace=True)])), "
            f"got extras {sorted(result.extras)}"
        )
    steps, distance, stuck = (np.asarray(result.extras[key]) for key in keys)
    return (
        steps.astype(np.int64),
        distance.astype(float),
        stuck.astype(bool),
        float(result.stats["liveness.sample_period_s"]),
    )


def _spells(flags: np.ndarray) -> int:
    """Number of runs of consecutive True in a 1-D boolean array."""
    padded = np.concatenate([[False], flags])
    return int(np.count_nonzero(padded[1:] & ~padded[:-1]))


def stuck_groups(result: SimResult, coupling_distance_m: float | None = None, coupling_min_s: float = 10.0) -> dict:
    """The groups of aircraft that were stuck together (definitions in the module docstring).

    Parameters
    ----------
    result : SimResult
        A run with the liveness recorder's trace: ``simulate(scenario, recorders=[LivenessRecorder(trace=True)])``.
        Couplings, constrained times and turn rates are measured at its recorded steps
        (``record_every = 1``, as :func:`diagnose_run` runs, measures every step).
    coupling_distance_m : float, optional
        A sensed pair closer than this is coupled, m > 0. Default: one turning diameter at top
        speed, ``2 v_max / omega_max``.
    coupling_min_s : float
        Coupled time, during the stuck time of either aircraft, that joins two aircraft, s >= 0.

    Returns
    -------
    dict
        JSON-ready: ``scenario``, ``stuck_window_s``, ``stuck_progress_m``, ``sample_period_s``,
        ``coupling_distance_m``, ``coupling_min_s``, ``stuck_aircraft`` (ids counted stuck), and
        ``groups``: a list (longest stuck first) of dicts with ``group`` (from 1), ``members``
        (ids, stuck longest first, then partners), ``seed`` (the member stuck longest),
        ``stuck_from_s``, ``stuck_until_s``, ``stuck_s_total``, ``closest_approach_m``,
        ``closest_pair``, ``closest_t_s`` (None for a group of one), ``shared_turn``, ``pairs``
        (``pair``, ``coupled_s``, ``constrained_together_s``, ``closest_m``) and ``aircraft``: one
        dict per member with the :data:`STUCK_COLUMNS` keys but ``group``.

    Examples
    --------
    >>> import safewing as sw
    >>> from safewing.metrics import LivenessRecorder
    >>> scenario = sw.load_scenario("head-on", ["sim.duration=2.0"])
    >>> result = sw.simulate(scenario, recorders=[LivenessRecorder(trace=True)])
    >>> stuck_groups(result)["groups"]
    []
    """
    _check_coupling(coupling_distance_m, coupling_min_s)
    scenario = result.scenario
    limits = scenario.vehicle
    if coupling_distance_m is None:
        coupling_distance_m = 2.0 * limits.v_max / limits.omega_max
    sample_steps, goal_distance, flags, period = _trace(result)
    stuck_s = np.asarray(result.stats["stuck_s"], dtype=float)
    constrained_s = np.asarray(result.stats["constrained_s"], dtype=float)
    count = result.states.shape[1]
    dt, every = scenario.sim.dt, result.record_every
    frame_dt = every * dt
    frames = result.status.shape[0]
    frame_steps = np.arange(frames) * every
    # Stuck at a recorded step: the last sample at or before it counted the aircraft stuck.
    sample_of = np.searchsorted(sample_steps, frame_steps, side="right") - 1
    stuck_at = np.zeros((frames, count), dtype=bool)
    if sample_steps.size:
        stuck_at = np.where((sample_of >= 0)[:, None], flags[np.maximum(sample_of, 0)], False)
    report: dict[str, Any] = {
        "scenario": scenario.name,
        "stuck_window_s": scenario.mission.stuck_window_s,
        "stuck_progress_m": scenario.mission.stuck_progress_m,
        "sample_period_s": period,
        "coupling_distance_m": float(coupling_distance_m),
        "coupling_min_s": float(coupling_min_s),
        "stuck_aircraft": [int(i) for i in np.flatnonzero(stuck_s > 0)],
        "groups": [],
    }
    if not report["stuck_aircraft"]:
        return report

    # Every sensed pair at a recorded step while one of its aircraft was stuck: coupled (constrained
    # together or close)? Joined when coupled for coupling_min_s during the stuck time of either.
    pairs = np.asarray(result.sensed_pairs, dtype=np.int64).reshape(-1, 3)
    pairs = pairs[(pairs[:, 0] % every == 0) & (pairs[:, 0] // every < frames)]
    frame = pairs[:, 0] // every
    low, high = np.minimum(pairs[:, 1], pairs[:, 2]), np.maximum(pairs[:, 1], pairs[:, 2])
    low_stuck, high_stuck = stuck_at[frame, low], stuck_at[frame, high]
    keep = low_stuck | high_stuck
    frame, low, high, low_stuck, high_stuck = frame[keep], low[keep], high[keep], low_stuck[keep], high_stuck[keep]
    xyz = result.states[:, :, [0, 1, 3]]
    distance = np.linalg.norm(xyz[frame, low] - xyz[frame, high], axis=1)
    together = (result.status[frame, low] == OPTIMAL) & (result.status[frame, high] == OPTIMAL)
    coupled = together | (distance < coupling_distance_m)
    codes, which = np.unique(low * count + high, return_inverse=True)
    size = len(codes)
    during_low = np.bincount(which, weights=coupled & low_stuck, minlength=size) * frame_dt
    during_high = np.bincount(which, weights=coupled & high_stuck, minlength=size) * frame_dt
    coupled_s = np.bincount(which, weights=coupled, minlength=size) * frame_dt
    together_s = np.bincount(which, weights=together, minlength=size) * frame_dt
    nearest = np.full(size, np.inf)
    np.minimum.at(nearest, which, distance)
    edges: dict[tuple[int, int], dict] = {}
    for n in np.flatnonzero(np.maximum(during_low, during_high) + 1e-9 >= coupling_min_s).tolist():
        if coupled_s[n] <= 0:
            continue  # coupling_min_s = 0 joins pairs coupled at least once, not every sensed pair
        i, j = divmod(int(codes[n]), count)
        edges[(i, j)] = {
            "coupled_s": float(coupled_s[n]),
            "constrained_together_s": float(together_s[n]),
            "closest_m": float(nearest[n]),
        }
    neighbours: dict[int, set[int]] = {}
    for i, j in edges:
        neighbours.setdefault(i, set()).add(j)
        neighbours.setdefault(j, set()).add(i)

    heading = np.unwrap(result.states[:, :, 2], axis=0)
    turn_rate = np.diff(heading, axis=0)[:frames] / frame_dt  # (frames, N), rad/s, left positive
    order = sorted(report["stuck_aircraft"], key=lambda a: (-stuck_s[a], a))
    placed: set[int] = set()
    t_end = result.steps * dt
    for seed in order:
        if seed in placed:
            continue
        component, todo = {seed}, [seed]
        while todo:
            for other in neighbours.get(todo.pop(), ()):
                if other not in component:
                    component.add(other)
                    todo.append(other)
        placed |= component
        stuck_members = sorted((a for a in component if stuck_s[a] > 0), key=lambda a: (-stuck_s[a], a))
        partners = sorted(a for a in component if stuck_s[a] <= 0)
        members = stuck_members + partners
        group_time = np.asarray(stuck_at[:, stuck_members].any(axis=1))
        group_samples = np.asarray(flags[:, stuck_members].any(axis=1))
        stuck_samples = np.flatnonzero(group_samples)
        group_from = float(sample_steps[stuck_samples[0]] * dt)
        group_until = float(min(sample_steps[stuck_samples[-1]] * dt + period, t_end))
        group_frames = np.flatnonzero(group_time)
        closest: dict[str, Any] = {"closest_approach_m": None, "closest_pair": None, "closest_t_s": None}
        nearest_member: dict[int, float | None] = {a: None for a in members}
        if len(members) > 1 and group_frames.size:
            best = math.inf
            for n, a in enumerate(members):  # pair by pair: memory of one pair's track at a time
                for b in members[n + 1 :]:
                    gap = np.linalg.norm(xyz[group_frames, a] - xyz[group_frames, b], axis=1)
                    f = int(np.argmin(gap))
                    for m in (a, b):
                        held = nearest_member[m]
                        nearest_member[m] = float(gap[f]) if held is None else min(held, float(gap[f]))
                    if gap[f] < best:
                        best = float(gap[f])
                        closest = {
                            "closest_approach_m": best,
                            "closest_pair": sorted([int(a), int(b)]),
                            "closest_t_s": float(group_frames[f] * frame_dt),
                        }
        rows_out: list[dict[str, Any]] = []
        for a in members:
            own = stuck_s[a] > 0
            when = stuck_at[:, a] if own else group_time
            samples = np.flatnonzero(flags[:, a] if own else group_samples)
            start, last = int(samples[0]), int(samples[-1])
            rate = turn_rate[when, a]
            mean_rate = float(rate.mean()) if rate.size else 0.0
            sense = np.sign(mean_rate)
            rows_out.append(
                {
                    "aircraft": int(a),
                    "stuck": bool(own),
                    "stuck_s": float(stuck_s[a]),
                    "stuck_from_s": float(sample_steps[start] * dt) if own else group_from,
                    "stuck_until_s": float(min(sample_steps[last] * dt + period, t_end)) if own else group_until,
                    "stuck_spells": _spells(flags[:, a]) if own else 0,
                    "goal_distance_start_m": float(goal_distance[start, a]),
                    "goal_distance_end_m": float(goal_distance[last, a]),
                    "constrained_s": float(constrained_s[a]),
                    "constrained_while_stuck_s": float(np.count_nonzero(result.status[when, a] == OPTIMAL) * frame_dt),
                    "turn_rate_mean_rad_s": mean_rate,
                    "same_sign_turn_fraction": float(np.mean(np.sign(rate) == sense)) if rate.size and sense else 0.0,
                    "closest_member_m": nearest_member[a],
                }
            )
        senses = {np.sign(r["turn_rate_mean_rad_s"]) for r in rows_out}
        shared = len(members) > 1 and len(senses) == 1 and 0 not in senses
        shared = shared and all(r["same_sign_turn_fraction"] >= SHARED_TURN_FRACTION for r in rows_out)
        group_pairs = [{"pair": [i, j], **values} for (i, j), values in sorted(edges.items()) if i in component]
        report["groups"].append(
            {
                "group": len(report["groups"]) + 1,
                "members": [int(a) for a in members],
                "seed": int(seed),
                "stuck_from_s": group_from,
                "stuck_until_s": group_until,
                "stuck_s_total": float(stuck_s[stuck_members].sum()),
                **closest,
                "shared_turn": bool(shared),
                "pairs": group_pairs,
                "aircraft": rows_out,
            }
        )
    return report


def _write_stuck(result: SimResult, stuck: dict, out: Path) -> list[Path]:
    """Write ``stuck.json``, ``stuck.csv`` and ``stuck.png``; return their paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "stuck.json", out / "stuck.csv", out / "stuck.png"]
    paths[0].write_text(json.dumps(stuck, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    with open(paths[1], "w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        writer.writerow(STUCK_COLUMNS)
        for group in stuck["groups"]:
            for row in group["aircraft"]:
                values = {"group": group["group"], **row}
                writer.writerow(["" if values[key] is None else values[key] for key in STUCK_COLUMNS])
    groups = stuck["groups"][:PLOTTED_GROUPS]
    columns = min(3, len(groups))
    lines = -(-len(groups) // columns)
    fig = new_figure(figsize=(4.5 * columns, 4.2 * lines), layout="constrained")
    axes = np.atleast_1d(fig.subplots(lines, columns, squeeze=False)).ravel()
    for ax, group in zip(axes, groups, strict=False):  # the grid may have more panels than groups
        plot_stuck_group(ax, result, group)
    for ax in axes[len(groups) :]:
        ax.set_visible(False)
    fig.savefig(paths[2], dpi=110)
    return paths


def plot_stuck_group(ax, result: SimResult, group: dict) -> None:
    """Tracks of a stuck group's members in the plane, the stuck interval drawn thick, goals starred.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    result : SimResult
        The run (its recorded states).
    group : dict
        One entry of ``stuck_groups(result)["groups"]``.
    """
    times = result.times
    aircraft = result.scenario.aircraft
    for row in group["aircraft"]:
        a = row["aircraft"]
        x, y = result.states[:, a, 0], result.states[:, a, 1]
        (line,) = ax.plot(x, y, lw=0.6, alpha=0.6)
        color = line.get_color()
        inside = (times >= row["stuck_from_s"]) & (times <= row["stuck_until_s"])
        label = f"{a}: stuck {row['stuck_s']:.0f} s" if row["stuck"] else f"{a}: partner"
        ax.plot(np.where(inside, x, np.nan), np.where(inside, y, np.nan), lw=2.0, color=color, label=label)
        ax.plot(x[0], y[0], "o", ms=3, color=color)
        route = np.array(aircraft[a].route)
        ax.plot(route[:-1, 0], route[:-1, 1], "x", ms=4, color=color)
        ax.plot(route[-1, 0], route[-1, 1], "*", ms=10, color=color, markeredgecolor="k", markeredgewidth=0.5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(
        f"group {group['group']}: stuck {group['stuck_from_s']:.0f}-{group['stuck_until_s']:.0f} s (thick), goal *",
        fontsize=9,
        parse_math=False,
    )
    ax.legend(loc="best", fontsize=7)
