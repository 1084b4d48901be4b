"""The groups of aircraft that were stuck together in a run (``safewing diagnose``'s stuck files).

:func:`stuck_groups` reads a run flown with the liveness recorder's trace
(``LivenessRecorder(trace=True)``) and joins the aircraft counted stuck with those they were
coupled to while stuck (constrained together, or close), transitively, into groups with their
intervals, closest approaches, constrained times and turn rates; :func:`write_stuck_files`
writes ``stuck.json``, ``stuck.csv`` and ``stuck.png`` (:func:`plot_stuck_group` per group). The
definitions (stuck time, coupling, groups, measures) are in ``docs/liveness.md``, section
"Stuck groups: the definitions".
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..filters import FilterStatus
from ..plots import new_figure
from ..results import SimResult
from ..sim import stuck_components

__all__ = [
    "PLOTTED_GROUPS",
    "SHARED_TURN_FRACTION",
    "STUCK_COLUMNS",
    "STUCK_FILES",
    "check_coupling",
    "plot_stuck_group",
    "stuck_groups",
    "write_stuck_files",
]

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


def check_coupling(coupling_distance_m, coupling_min_s) -> None:
    """Refuse coupling bounds :func:`stuck_groups` cannot use (before a run is flown for them).

    Parameters
    ----------
    coupling_distance_m : float or None
        m > 0, or None (the default of :func:`stuck_groups`).
    coupling_min_s : float
        s >= 0.

    Raises
    ------
    ParameterError
        ``coupling_distance_m: expected ...`` or ``coupling_min_s: expected ...``.
    """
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
    """The groups of aircraft that were stuck together (definitions in ``docs/liveness.md``).

    Parameters
    ----------
    result : SimResult
        A run with the liveness recorder's trace: ``simulate(scenario, recorders=[LivenessRecorder(trace=True)])``.
        Couplings, constrained times and turn rates are measured at its recorded steps
        (``record_every = 1``, as :func:`~safewing.experiments.closest_pair.diagnose_run` runs, measures every step).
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
    >>> from safewing.sim import LivenessRecorder
    >>> scenario = sw.load_scenario("head-on", ["sim.duration=2.0"])
    >>> result = sw.simulate(scenario, recorders=[LivenessRecorder(trace=True)])
    >>> stuck_groups(result)["groups"]
    []
    """
    check_coupling(coupling_distance_m, coupling_min_s)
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
    together = (result.status[frame, low] == FilterStatus.OPTIMAL) & (
        result.status[frame, high] == FilterStatus.OPTIMAL
    )
    edges, components = stuck_components(
        count, stuck_s, low, high, low_stuck, high_stuck, together, distance, coupling_distance_m, frame_dt,
        coupling_min_s,
    )  # fmt: skip

    heading = np.unwrap(result.states[:, :, 2], axis=0)
    turn_rate = np.diff(heading, axis=0)[:frames] / frame_dt  # (frames, N), rad/s, left positive
    t_end = result.steps * dt
    for component in components:
        seed = min((a for a in component if stuck_s[a] > 0), key=lambda a: (-stuck_s[a], a))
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
                    "constrained_while_stuck_s": float(
                        np.count_nonzero(result.status[when, a] == FilterStatus.OPTIMAL) * frame_dt
                    ),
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


def write_stuck_files(result: SimResult, stuck: dict, out: Path) -> list[Path]:
    """Write ``stuck.json``, ``stuck.csv`` and ``stuck.png`` when ``stuck`` has groups; their paths.

    Without groups nothing is written, and any stuck file left in ``out`` by an earlier diagnosis
    (``--force``) is removed, so that a folder keeps no stuck files of another run.

    Parameters
    ----------
    result : SimResult
        The run (its recorded states, for the figure).
    stuck : dict
        ``stuck_groups(result)``.
    out : Path
        The folder (created if needed).

    Returns
    -------
    list of Path
        The files written (empty without groups).
    """
    if not stuck["groups"]:
        for name in STUCK_FILES:
            (out / name).unlink(missing_ok=True)
        return []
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
