"""``safewing diagnose``: the closest pair before a run's first separation violation.

:func:`diagnose_run` flies a scenario once, recording every step, and writes the separation
diagnosis (``diagnosis.csv``, ``diagnosis.png``, ``diagnosis.json``): the closest pair of the
first state closer than D_s (or of the closest state of the run), traced over the window before
it. From the same run it writes the stuck groups (:mod:`safewing.experiments.stuck`), when some
aircraft was counted stuck. The CLI (``safewing diagnose``) prints ``diagnosis.json`` and then
one line per stuck group, or one line saying no aircraft was counted stuck. The definitions of
the stuck groups are in ``docs/liveness.md`` (section "Stuck groups: the definitions").
"""

from __future__ import annotations

import csv
import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from ..barriers import SensorCompatible, TurnBarrier, lie_derivative
from ..errors import ParameterError
from ..plots import new_figure
from ..results import SimResult
from ..runs import load_any
from ..scenarios.build import build_barrier
from ..sensing import positions
from ..sim import LivenessRecorder, simulate
from .stuck import check_coupling, stuck_groups, write_stuck_files

__all__ = ["DIAGNOSIS_COLUMNS", "Diagnosis", "diagnose", "diagnose_run"]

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

    The separation half of :func:`diagnose_run`, which it calls: the run recorded at every step,
    the first state closer than d_safe (or the closest state of the run when there is none), and,
    for the pair involved and the ``window_s`` seconds before it, distance, barrier value, the
    amplitude ``|X + iY|`` of h_turn, heading difference, each aircraft's ``L_g h`` turn component
    and the commands (``diagnosis.csv``, ``diagnosis.png``, ``diagnosis.json``). The stuck groups'
    files are written too when some aircraft was counted stuck.

    Parameters
    ----------
    source, overrides, out, window_s, coupling_distance_m, coupling_min_s
        As for :func:`diagnose_run`.

    Returns
    -------
    dict
        The content of ``diagnosis.json`` (``diagnose_run(...).summary``).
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
        The stuck groups (:func:`~safewing.experiments.stuck.stuck_groups`; the content of ``stuck.json`` when its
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
    progress: Callable[[int, int], None] | None = None,
) -> Diagnosis:
    """Run a scenario once, recording every step; write the separation diagnosis and the stuck groups.

    The run is the one :func:`diagnose` always flew (the scenario's own engine and recorders) with
    the liveness recorder's per-sample trace beside it, which changes no state or command. The
    stuck groups are :func:`~safewing.experiments.stuck.stuck_groups` of that run, written by
    :func:`~safewing.experiments.stuck.write_stuck_files`.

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
    progress : callable (step, steps), optional
        Called as the run advances (:func:`safewing.simulate`'s ``progress``).

    Returns
    -------
    Diagnosis
    """
    if not (isinstance(window_s, (int, float)) and math.isfinite(window_s) and window_s > 0):
        raise ParameterError(f"window_s: expected a number of seconds > 0, got {window_s!r}")
    check_coupling(coupling_distance_m, coupling_min_s)
    scenario = load_any(source, overrides)
    result = simulate(scenario, recorders=[LivenessRecorder(trace=True)], progress=progress)
    out = Path(out)
    summary = _separation(result, out, window_s)
    stuck = stuck_groups(result, coupling_distance_m, coupling_min_s)
    files = [out / "diagnosis.csv", out / "diagnosis.json", out / "diagnosis.png"]
    files += write_stuck_files(result, stuck, out)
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
        f"{'violation' if violated else 'closest approach'} at t = {k_end * dt:.3f} s",
        parse_math=False,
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
