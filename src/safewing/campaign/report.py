r"""The campaign report: ``report.md`` and figures from a campaign folder's ledger.

Per encounter class and grid point (:func:`cell_statistics`):

- **loss of separation** (LoS): a run whose minimum separation is below ``d_safe``; its rate
  among the filtered runs with a 95% Wilson interval, the same for the unfiltered twins, and the
  risk ratio filtered / unfiltered with its Katz log interval (zero counts: 0.5 added to each
  cell, see :mod:`safewing.campaign.stats`);
- the minimum-separation distribution (CDF figure per class, log-scale axis so the region near
  ``d_safe`` is readable);
- infeasible and fallback rates: the share of runs with at least one such aircraft-step, and
  such aircraft-steps per aircraft-step flown;
- command smoothness: the median and largest per-step turn-rate change
  (``max_command_step_omega``, rad/s), and the runs with bound-to-bound turn flips made by the
  filter (``filter_bound_flips_omega > 0``);
- arrival and delay when the summaries hold them (keys with ``arrival`` or ``delay``), and a
  liveness table (:func:`liveness_statistics`) for classes whose aircraft have goals within
  the run: aircraft on time, runs with every aircraft on time (95% Wilson interval: the runs
  are independent, the aircraft of one run are not), arrivals, delays, held entries, stuck
  aircraft, beside the runs with a loss of separation;
- failed jobs;
- **kinematic and JSBSim twins** (:func:`twin_points`, :func:`twin_statistics`): when two grid
  points differ only in the plant (``vehicle.model``, ``vehicle.jsbsim.*`` and the variant's
  name), every draw was flown on both; per class, the draws done on both side by side (LoS, the
  smallest and median minimum separation, the draws where JSBSim came closer, arrivals,
  infeasible aircraft-steps), and ``twins.csv`` with one line per draw.

The worst filtered draws (smallest minimum separation) are listed with the command that re-runs
each one as an ordinary run folder (``safewing campaign rerun DIR KEY --out RUN``); their
resolved scenarios are written to ``DIR/worst/KEY.toml`` (``safewing run`` flies those). The
latest filtered draws (the smallest on-time fraction, then the most stuck aircraft; runs with
every due aircraft on time and none stuck are not listed) are listed the same way, their
scenarios in ``DIR/late/KEY.toml``, with the ``safewing diagnose`` command that shows their stuck
groups (for the jobs of the scenario's own filter; another method's job is re-run with
``campaign rerun``).
"""

from __future__ import annotations

import math
import os
import shutil
import statistics
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..methods import SCENARIO_METHOD
from ..plots import new_figure
from ..scenarios import to_toml
from ..tables import markdown_table, write_csv
from .folder import load_folder_spec, partial_name
from .jobs import ENGINE_VERSION
from .ledger import LEDGER_NAME, export, read_rows
from .stats import risk_ratio, wilson_interval

__all__ = ["TWIN_COLUMNS", "cell_statistics", "liveness_statistics", "twin_points", "twin_statistics", "write_report"]

WORST = 10


def _is_los(row: dict[str, Any]) -> bool:
    separation = row["min_separation_m"]
    return separation is not None and separation < row["d_safe_m"]


def _rate(count: int, total: int) -> str:
    if total == 0:
        return "n/a"
    low, high = wilson_interval(count, total)
    return f"{count}/{total} = {count / total:.4f} [{low:.4f}, {high:.4f}]"


def cell_statistics(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Statistics of one class at one grid point (rows of :func:`safewing.campaign.ledger.read_rows`).

    Returns
    -------
    dict
        ``filtered`` / ``unfiltered`` (runs, los, wilson), ``risk_ratio``, ``failed``,
        ``any_fallback``, ``any_infeasible``, ``fallback_per_step``, ``infeasible_per_step``,
        ``any_recovery``, ``recovery_per_step`` (from each run's ``recovery_steps`` metric),
        ``omega_step_median``, ``omega_step_max``, ``filter_flip_runs``, ``extras`` (means of
        arrival / delay metrics), ``min_separation`` (filtered values, sorted).
    """
    done = [r for r in rows if r["status"] == "done"]
    filtered = [r for r in done if r["filtered"]]
    unfiltered = [r for r in done if not r["filtered"]]
    out: dict[str, Any] = {"failed": sum(r["status"] == "failed" for r in rows)}
    for name, group in (("filtered", filtered), ("unfiltered", unfiltered)):
        los = sum(_is_los(r) for r in group)
        out[name] = {"runs": len(group), "los": los, "wilson": wilson_interval(los, len(group))}
    out["risk_ratio"] = (
        risk_ratio(out["filtered"]["los"], len(filtered), out["unfiltered"]["los"], len(unfiltered))
        if unfiltered
        else None
    )
    aircraft_steps = sum(r["aircraft"] * r["steps"] for r in filtered) or 1
    out["any_fallback"] = sum(r["fallback_steps"] > 0 for r in filtered)
    out["any_infeasible"] = sum(r["infeasible_steps"] > 0 for r in filtered)
    out["fallback_per_step"] = sum(r["fallback_steps"] for r in filtered) / aircraft_steps
    # recovery steps (filter.fallback = "recover") are in each run's metrics, not a ledger column
    recovery = [int(r["metrics"].get("recovery_steps") or 0) for r in filtered]
    out["any_recovery"] = sum(steps > 0 for steps in recovery)
    out["recovery_per_step"] = sum(recovery) / aircraft_steps
    out["infeasible_per_step"] = sum(r["infeasible_steps"] for r in filtered) / aircraft_steps
    steps = [r["max_command_step_omega"] for r in filtered if r["max_command_step_omega"] is not None]
    out["omega_step_median"] = statistics.median(steps) if steps else None
    out["omega_step_max"] = max(steps) if steps else None
    out["filter_flip_runs"] = sum((r["filter_bound_flips_omega"] or 0) > 0 for r in filtered)
    extras: dict[str, float] = {}
    names = sorted({k for r in filtered for k in r["metrics"] if "arrival" in k or "delay" in k})
    for name in names:
        values = [r["metrics"][name] for r in filtered if isinstance(r["metrics"].get(name), (int, float))]
        if values:
            extras[name] = float(np.mean(values))
    out["extras"] = extras
    out["min_separation"] = sorted(r["min_separation_m"] for r in filtered if r["min_separation_m"] is not None)
    out["min_separation_unfiltered"] = sorted(
        r["min_separation_m"] for r in unfiltered if r["min_separation_m"] is not None
    )
    return out


def liveness_statistics(rows: Sequence[dict[str, Any]]) -> dict[str, Any] | None:
    """Liveness of one class at one grid point, summed over its filtered runs.

    On time: arrived within 1.5 x the direct flight time + 60 s of the requested entry (the
    summary's ``on_time_fraction`` of its ``due_aircraft``, the aircraft whose deadline falls
    within the run).

    Returns
    -------
    dict or None
        None when no run has an aircraft due or arrived (goals beyond the run). Else:
        ``runs``; ``aircraft``, ``due``, ``on_time``, ``arrivals`` (sums); ``runs_all_on_time``
        and its ``wilson`` interval; ``runs_with_los`` (runs with a pair below D_s);
        ``min_separation`` (smallest, m); ``delay_mean`` (mean over the arrived aircraft, s);
        ``delay_p95`` (the largest per-run 95th percentile: the ledger keeps each run's, not
        every aircraft's), ``delay_max``, ``held_entry_max`` (longest departure delay), s;
        ``stuck`` (aircraft ever counted stuck); ``stuck_groups`` and ``stuck_group_aircraft``
        (groups of two or more aircraft stuck together, and their aircraft: the summary's);
        ``ended_near_goal`` (aircraft that did not arrive
        and ended within 200 m of their goal); ``aircraft_hours``, ``blocking_episodes`` and
        ``blocking_per_aircraft_hour`` (episodes over aircraft-hours, docs/liveness.md "Blocking");
        these three, the stuck groups and ``ended_near_goal`` are None when a run's ledger row
        predates them.
    """
    filtered = [r for r in rows if r["status"] == "done" and r["filtered"]]
    metrics = [r["metrics"] for r in filtered]
    due = [int(m.get("due_aircraft") or 0) for m in metrics]
    arrivals = [int(m.get("arrivals") or 0) for m in metrics]
    if not filtered or (sum(due) == 0 and sum(arrivals) == 0):
        return None
    on_time = [round(float(m.get("on_time_fraction") or 0.0) * d) for m, d in zip(metrics, due, strict=True)]
    all_on_time = sum(o == d for o, d in zip(on_time, due, strict=True))

    def largest(key: str) -> float | None:
        values = [float(m[key]) for m in metrics if isinstance(m.get(key), (int, float))]
        return max(values) if values else None

    weighted = sum(float(m.get("delay_mean_s") or 0.0) * a for m, a in zip(metrics, arrivals, strict=True))
    separations = [r["min_separation_m"] for r in filtered if r["min_separation_m"] is not None]
    return {
        "runs": len(filtered),
        "aircraft": sum(int(r["aircraft"] or 0) for r in filtered),
        "due": sum(due),
        "on_time": sum(on_time),
        "arrivals": sum(arrivals),
        "runs_all_on_time": all_on_time,
        "wilson": wilson_interval(all_on_time, len(filtered)),
        "runs_with_los": sum(_is_los(r) for r in filtered),
        "min_separation": min(separations) if separations else None,
        "delay_mean": weighted / sum(arrivals) if sum(arrivals) else None,
        "delay_p95": largest("delay_p95_s"),
        "delay_max": largest("delay_max_s"),
        "held_entry_max": largest("departure_delay_max_s"),
        "stuck": sum(int(m.get("stuck_aircraft") or 0) for m in metrics),
        "stuck_groups": _total(metrics, "stuck_groups"),
        "stuck_group_aircraft": _total(metrics, "stuck_group_aircraft"),
        "ended_near_goal": _total(metrics, "ended_near_goal"),
        **_blocking(metrics),
    }


def _total(metrics: Sequence[dict[str, Any]], key: str) -> int | None:
    """The sum of an integer metric over runs, None when a run lacks it (recorded before it existed)."""
    values = [m.get(key) for m in metrics]
    if any(v is None for v in values):
        return None
    return sum(int(v) for v in values if v is not None)


def _blocking(metrics: Sequence[dict[str, Any]]) -> dict[str, Any]:
    episodes = _total(metrics, "blocking_episodes")
    hours = [m.get("aircraft_hours") for m in metrics]
    if episodes is None or any(h is None for h in hours):
        return {"aircraft_hours": None, "blocking_episodes": None, "blocking_per_aircraft_hour": None}
    total = sum(float(h) for h in hours if h is not None)
    return {
        "aircraft_hours": total,
        "blocking_episodes": episodes,
        "blocking_per_aircraft_hour": episodes / total if total > 0 else None,
    }


#: Columns of ``twins.csv`` (one line per draw flown on both plants).
TWIN_COLUMNS = (
    "class",
    "draw",
    "filtered",
    "kinematic",
    "jsbsim",
    "min_separation_kinematic_m",
    "min_separation_jsbsim_m",
    "los_kinematic",
    "los_jsbsim",
    "arrivals_kinematic",
    "arrivals_jsbsim",
    "aircraft",
    "infeasible_steps_kinematic",
    "infeasible_steps_jsbsim",
)


def _is_plant_key(key: str) -> bool:
    return key in ("variant", "vehicle.model") or key.startswith("vehicle.jsbsim.")


def twin_points(spec) -> list[tuple[int, int]]:
    """Pairs ``(kinematic point, JSBSim point)`` of grid points that differ only in the plant.

    Two points are twins when their keys are the same once ``variant``, ``vehicle.model`` and
    the ``vehicle.jsbsim.*`` keys are left out, and one flies the kinematic model and the other
    JSBSim (``spec.frame(point).plant.model``); they fly the same draws (seeds and geometries).

    Parameters
    ----------
    spec : safewing.campaign.spec.CampaignSpec
    """
    points = spec.points()
    models = [spec.frame(point).plant.model for point in points]
    rest = [tuple((k, repr(v)) for k, v in point if not _is_plant_key(k)) for point in points]
    return [
        (i, j)
        for i in range(len(points))
        for j in range(len(points))
        if models[i] == "kinematic" and models[j] == "jsbsim" and rest[i] == rest[j]
    ]


def twin_statistics(kinematic: Sequence[dict[str, Any]], jsbsim: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The draws of one class done on both plants, side by side.

    Parameters
    ----------
    kinematic, jsbsim : sequence of dict
        Report rows (``draw``, ``filtered``, ``status``, ``min_separation_m``, ``d_safe_m``,
        ``infeasible_steps``, ``aircraft``, ``metrics``) of the twin points, one flight kind
        (filtered or not).

    Returns
    -------
    dict
        ``draws`` (done on both, with the same parameters drawn); for ``"kinematic"`` and
        ``"jsbsim"``: ``los`` (runs below D_s), ``min`` and ``median`` (of the runs' minimum
        separations, m; None without a pair), ``arrivals``, ``aircraft``, ``infeasible_steps``
        (sums), ``runs_infeasible``; ``closer`` (draws where JSBSim's minimum separation is
        below the kinematic one), ``rows`` (one per
        draw, the columns of :data:`TWIN_COLUMNS` but the labels).
    """
    done = {r["draw"]: r for r in kinematic if r["status"] == "done"}
    # the same draw: its index and the parameters drawn (the twins' geometry)
    pairs = [
        (done[r["draw"]], r)
        for r in jsbsim
        if r["status"] == "done" and r["draw"] in done and r["parameters"] == done[r["draw"]]["parameters"]
    ]
    pairs.sort(key=lambda pair: pair[0]["draw"])
    out: dict[str, Any] = {"draws": len(pairs)}
    for side, index in (("kinematic", 0), ("jsbsim", 1)):
        runs = [pair[index] for pair in pairs]
        separations = [r["min_separation_m"] for r in runs if r["min_separation_m"] is not None]
        out[side] = {
            "los": sum(_is_los(r) for r in runs),
            "min": min(separations) if separations else None,
            "median": statistics.median(separations) if separations else None,
            "arrivals": sum(int((r["metrics"] or {}).get("arrivals") or 0) for r in runs),
            "aircraft": sum(int(r["aircraft"] or 0) for r in runs),
            "infeasible_steps": sum(int(r["infeasible_steps"] or 0) for r in runs),
            "runs_infeasible": sum(int(r["infeasible_steps"] or 0) > 0 for r in runs),
        }
    out["closer"] = sum(
        a["min_separation_m"] is not None and b["min_separation_m"] is not None
        and b["min_separation_m"] < a["min_separation_m"]
        for a, b in pairs
    )  # fmt: skip
    out["rows"] = [
        {
            "draw": a["draw"],
            "filtered": a["filtered"],
            "min_separation_kinematic_m": a["min_separation_m"],
            "min_separation_jsbsim_m": b["min_separation_m"],
            "los_kinematic": _is_los(a),
            "los_jsbsim": _is_los(b),
            "arrivals_kinematic": int((a["metrics"] or {}).get("arrivals") or 0),
            "arrivals_jsbsim": int((b["metrics"] or {}).get("arrivals") or 0),
            "aircraft": a["aircraft"],
            "infeasible_steps_kinematic": a["infeasible_steps"],
            "infeasible_steps_jsbsim": b["infeasible_steps"],
        }
        for a, b in pairs
    ]
    return out


def _twins_section(spec, rows: Sequence[dict[str, Any]], labels: Sequence[str], staging: Path) -> list[str]:
    """The report's twin table and ``twins.csv`` (nothing without twin points)."""
    twins = twin_points(spec)
    if not twins:
        return []
    table, lines_csv = [], []
    for encounter_class in spec.classes:
        name = encounter_class.name
        for i, j in twins:
            for filtered in (True, False) if spec.baseline else (True,):
                pick = [r for r in rows if r["class"] == name and r["filtered"] == filtered]
                stats = twin_statistics([r for r in pick if r["point"] == i], [r for r in pick if r["point"] == j])
                kin, jsb = stats["kinematic"], stats["jsbsim"]
                draws = stats["draws"]
                table.append(
                    {
                        "class": name,
                        "twins (kinematic / JSBSim)": f"{labels[i]} / {labels[j]}"
                        + ("" if filtered else " (unfiltered)"),
                        "draws": draws,
                        "LoS kinematic / JSBSim": f"{kin['los']} / {jsb['los']}",
                        "min sep kinematic: min / median [m]": f"{_fmt(kin['min'], 4)} / {_fmt(kin['median'], 4)}",
                        "min sep JSBSim: min / median [m]": f"{_fmt(jsb['min'], 4)} / {_fmt(jsb['median'], 4)}",
                        "JSBSim closer": f"{stats['closer']}/{draws}",
                        "arrived kinematic / JSBSim": (
                            f"{kin['arrivals']}/{kin['aircraft']} / {jsb['arrivals']}/{jsb['aircraft']}"
                        ),
                        "infeasible aircraft-steps kinematic / JSBSim (runs)": (
                            f"{kin['infeasible_steps']} ({kin['runs_infeasible']}) / "
                            f"{jsb['infeasible_steps']} ({jsb['runs_infeasible']})"
                        ),
                    }
                )
                lines_csv += [
                    {"class": name, "kinematic": labels[i], "jsbsim": labels[j], **row} for row in stats["rows"]
                ]
    write_csv(staging / "twins.csv", lines_csv, TWIN_COLUMNS)
    return [
        "## Kinematic and JSBSim twins",
        "",
        "The same draws (geometry and seed) flown on safewing's kinematic model and on JSBSim, paired by draw;",
        "only draws done on both count. One line per draw in `twins.csv`.",
        "",
        *markdown_table(table, list(table[0])),
        "",
    ]


def _liveness_table(cells: list[tuple[str, dict[str, Any] | None]]) -> list[str]:
    table = []
    for label, live in cells:
        if live is None:
            continue
        due = live["due"]
        table.append(
            {
                "grid point": label,
                "runs": live["runs"],
                "on time": f"{live['on_time']}/{due} ({100 * live['on_time'] / due:.1f} %)" if due else "n/a",
                "runs all on time": _rate(live["runs_all_on_time"], live["runs"]),
                "arrived": f"{live['arrivals']}/{live['aircraft']}",
                "runs with LoS": f"{live['runs_with_los']}/{live['runs']}",
                "min sep [m]": _fmt(live["min_separation"], 4),
                "delay mean / p95 / max [s]": (
                    f"{_fmt(live['delay_mean'], 3)} / {_fmt(live['delay_p95'], 3)} / {_fmt(live['delay_max'], 4)}"
                ),
                "longest held entry [s]": _fmt(live["held_entry_max"], 3),
                "stuck aircraft": live["stuck"],
                "stuck groups (aircraft)": (
                    "n/a"
                    if live["stuck_groups"] is None or live["stuck_group_aircraft"] is None
                    else f"{live['stuck_groups']} ({live['stuck_group_aircraft']})"
                ),
                "ended near goal": "n/a" if live["ended_near_goal"] is None else live["ended_near_goal"],
                "blocking [1/aircraft-h]": (
                    "n/a"
                    if live["blocking_episodes"] is None
                    else f"{live['blocking_episodes']} / {live['aircraft_hours']:.2f} h = "
                    f"{_fmt(live['blocking_per_aircraft_hour'], 3)}"
                ),
            }
        )
    if not table:
        return []
    return ["", "Liveness (filtered runs; on time: within 1.5 x direct flight + 60 s of the requested entry):", "",
            *markdown_table(table, list(table[0]))]  # fmt: skip


def _cdf_figure(path: Path, encounter_class: str, cells: list[tuple[str, dict[str, Any]]], d_safe: float) -> None:

    fig = new_figure(figsize=(6.5, 4.2), layout="constrained")
    ax = fig.subplots()
    for index, (label, stats) in enumerate(cells):
        colour = f"C{index % 10}"
        for key, style, suffix in (("min_separation", "-", ""), ("min_separation_unfiltered", "--", " (unfiltered)")):
            values = np.maximum(np.asarray(stats[key], dtype=float), 1e-3)
            if values.size:
                ax.step(values, np.arange(1, values.size + 1) / values.size, where="post", ls=style, color=colour,
                        label=f"{label}{suffix}")  # fmt: skip
    ax.axvline(d_safe, color="red", lw=0.8, ls=":", label="d_safe")
    ax.set_xscale("log")
    ax.set_xlabel("minimum separation of a run [m] (log scale)")
    ax.set_ylabel("fraction of runs")
    ax.set_title(f"{encounter_class}: minimum separation CDF")
    ax.legend(fontsize=7)
    fig.savefig(path, dpi=110)


def _late_draws(directory: Path, rows, labels, worst: int, by_key, staging: Path | None = None) -> list[str]:
    """The table of the latest filtered draws (see the module docstring); writes ``late/KEY.toml``.

    ``by_key()`` returns the campaign's jobs by key (expanded once for the whole report).
    """

    def lateness(row):
        m = row["metrics"] or {}
        due = int(m.get("due_aircraft") or 0)
        on_time = float(m.get("on_time_fraction") or 0.0) if due else 1.0
        return on_time, -int(m.get("stuck_aircraft") or 0)

    late = [
        r for r in rows if r["status"] == "done" and r["filtered"] and r["metrics"]
        and lateness(r) < (1.0, 0)
    ]  # fmt: skip
    if not late:
        return []
    late.sort(key=lambda r: (*lateness(r), r["key"]))
    chosen = late[:worst]
    jobs = by_key()
    staging = directory if staging is None else staging
    (staging / "late").mkdir(exist_ok=True)
    table = []
    for row in chosen:
        short = row["key"][:12]
        item = jobs.get(row["key"])
        m = row["metrics"]
        if item is not None:
            (staging / "late" / f"{short}.toml").write_text(to_toml(item.job.scenario), encoding="utf-8")
        if item is None:  # a ledger row this version's expansion of the spec does not make
            command = "n/a (not a job of this spec with this safewing version)"
        elif item.job.method != SCENARIO_METHOD:
            command = f"`safewing campaign rerun {directory} {short} --out runs/{short}`"
        else:
            command = f"`safewing diagnose {directory / 'late' / short}.toml --out runs/{short}`"
        table.append(
            {
                "key": short,
                "class": row["class"],
                "grid point": labels[row["point"]] if row["point"] < len(labels) else row["point"],
                "draw": row["draw"],
                "on time": f"{round(float(m.get('on_time_fraction') or 0.0) * int(m.get('due_aircraft') or 0))}"
                f"/{int(m.get('due_aircraft') or 0)}",
                "stuck": int(m.get("stuck_aircraft") or 0),
                "arrived": f"{int(m.get('arrivals') or 0)}/{row['aircraft']}",
                "stuck groups": command,
            }
        )
    return [
        "",
        f"## The {len(chosen)} latest filtered draws (of {len(late)} with an aircraft late or stuck)",
        "",
        *markdown_table(table, list(table[0])),
        "",
        f"Their resolved scenarios are in `{directory / 'late'}/KEY.toml`.",
    ]


def _fmt(value: Any, digits: int = 4) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float):
        return f"{value:.{digits}g}" if math.isfinite(value) else str(value)
    return str(value)


def write_report(directory: str | Path, worst: int = WORST) -> Path:
    """Write ``report.md``, ``cdf_CLASS.png``, ``worst/KEY.toml`` and the exports; the report's path.

    Everything is written into a temporary folder first and moved in at the end, each file
    replacing its previous version by a rename, so that an interrupted report leaves the
    previous one whole (and no half-written file).
    """
    directory = Path(directory)
    meta, rows = read_rows(directory / LEDGER_NAME)
    spec = load_folder_spec(directory)
    staging = partial_name(directory / "report")
    staging.mkdir()
    try:
        path = _write_report(directory, staging, meta, rows, spec, worst)
        _commit(staging, directory)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return path


def _write_report(directory: Path, staging: Path, meta, rows, spec, worst: int) -> Path:
    """The report's files, written into ``staging`` (named as they will be in ``directory``)."""
    from .driver import expand

    labels = spec.labels()
    jobs: dict[str, Any] = {item.key: item for item in expand(spec)}
    # Only the rows of this spec's jobs count, each key once (the ledger's primary key), placed
    # where the spec puts the job: a row of another safewing version (its keys differ) or
    # written by hand is left out, and the report says so.
    foreign = [row for row in rows if row["key"] not in jobs]
    rows = [
        {**row, "class": item.encounter_class, "point": item.point, "draw": item.draw, "filtered": item.job.filtered}
        for row in rows
        if (item := jobs.get(row["key"])) is not None
    ]
    groups: dict[tuple[str, int], list[dict[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[(row["class"], row["point"])].append(row)
    total = len(jobs)
    done = sum(r["status"] == "done" for r in rows)
    failed = sum(r["status"] == "failed" for r in rows)
    lines = [
        f"# Campaign {spec.name}",
        "",
        f"{done} of {total} jobs done, {failed} failed ({meta.get('engine')}, spec digest {spec.digest[:12]}); "
        f"{spec.draws} draws per class and grid point, seed {spec.seed}, "
        f"{'with' if spec.baseline else 'without'} unfiltered twins.",
        "",
    ]
    if foreign:
        lines += [
            f"{len(foreign)} rows of the ledger are no job of this spec with {ENGINE_VERSION} (rows of another "
            "version, or not written by safewing): left out of every number here.",
            "",
        ]
    lines += [
        "LoS = a run whose minimum separation is below d_safe. Rates are `events/runs = rate [95% Wilson interval]`;",
        "the risk ratio (filtered / unfiltered twins) has a 95% Katz log interval, with 0.5 added to every cell",
        "when a count is zero (marked *), and treats the paired twins as independent groups.",
        "",
    ]
    figures = []
    for encounter_class in spec.classes:
        name = encounter_class.name
        cells = []
        table = []
        for index, label in enumerate(labels):
            stats = cell_statistics(groups.get((name, index), []))
            cells.append((label, stats))
            ratio = stats["risk_ratio"]
            if ratio is None or ratio.ratio is None:
                ratio_text = "n/a"
            else:
                ratio_text = f"{ratio.ratio:.3g} [{ratio.low:.3g}, {ratio.high:.3g}]{'*' if ratio.corrected else ''}"
            table.append(
                {
                    "grid point": label,
                    "LoS filtered": _rate(stats["filtered"]["los"], stats["filtered"]["runs"]),
                    "LoS unfiltered": _rate(stats["unfiltered"]["los"], stats["unfiltered"]["runs"]),
                    "risk ratio": ratio_text,
                    "runs with fallback": _rate(stats["any_fallback"], stats["filtered"]["runs"]),
                    "runs infeasible": _rate(stats["any_infeasible"], stats["filtered"]["runs"]),
                    "runs with recovery": _rate(stats["any_recovery"], stats["filtered"]["runs"]),
                    "fallback / infeasible / recovery per aircraft-step": (
                        f"{stats['fallback_per_step']:.3g} / {stats['infeasible_per_step']:.3g} / "
                        f"{stats['recovery_per_step']:.3g}"
                    ),
                    "turn-rate step median / max [rad/s]": (
                        f"{_fmt(stats['omega_step_median'], 3)} / {_fmt(stats['omega_step_max'], 3)}"
                    ),
                    "runs with filter flips": stats["filter_flip_runs"],
                    "failed": stats["failed"],
                }
            )
        lines += [f"## Class {name} (generator {encounter_class.generator})", ""]
        lines += markdown_table(table, list(table[0])) if table else []
        lines += _liveness_table(
            [(label, liveness_statistics(groups.get((name, index), []))) for index, label in enumerate(labels)]
        )
        extras = {label: stats["extras"] for label, stats in cells if stats["extras"]}
        lines.append("")
        late = [
            r for r in rows
            if r["class"] == name and r["filtered"] and r["steps"]
            and r["parameters"].get("time_to_cpa_flown", 0.0) > r["steps"] * r["dt"]
        ]  # fmt: skip
        if late:
            lines.append(
                f"- {len(late)} filtered draws have their nominal closest point after the end of the run "
                "(slow closing speed with an out-of-range start); they count as runs without LoS"
            )
        if extras:
            for label, values in extras.items():
                lines.append(f"- {label}: " + ", ".join(f"mean {k} = {v:.4g}" for k, v in values.items()))
        else:
            lines.append("- arrival / delay: none in these summaries")
        d_safe = next((r["d_safe_m"] for r in rows if r["class"] == name and r["d_safe_m"]), 5.0)
        figure = directory / f"cdf_{name}.png"
        _cdf_figure(staging / figure.name, name, cells, d_safe)
        figures.append(figure)
        lines += ["", f"![minimum separation CDF]({figure.name})", ""]

    lines += _twins_section(spec, rows, labels, staging)
    filtered = [r for r in rows if r["status"] == "done" and r["filtered"] and r["min_separation_m"] is not None]
    filtered.sort(key=lambda r: (r["min_separation_m"], r["key"]))
    chosen = filtered[:worst]

    def by_key() -> dict[str, Any]:
        return jobs

    if chosen:
        (staging / "worst").mkdir(exist_ok=True)
        lines += [f"## The {len(chosen)} worst filtered draws", ""]
        table = []
        for row in chosen:
            short = row["key"][:12]
            item = by_key().get(row["key"])
            if item is not None:
                (staging / "worst" / f"{short}.toml").write_text(to_toml(item.job.scenario), encoding="utf-8")
            table.append(
                {
                    "key": short,
                    "class": row["class"],
                    "grid point": labels[row["point"]] if row["point"] < len(labels) else row["point"],
                    "draw": row["draw"],
                    "min separation [m]": row["min_separation_m"],
                    "re-run": f"`safewing campaign rerun {directory} {short} --out runs/{short} --replay`",
                }
            )
        lines += markdown_table(table, list(table[0]))
        lines += [
            "",
            f"Each draw's resolved scenario is also in `{directory / 'worst'}/KEY.toml` (`safewing run` flies it).",
        ]
    lines += _late_draws(directory, rows, labels, worst, by_key, staging)
    failures = [r for r in rows if r["status"] == "failed"]
    if failures:
        lines += ["", "## Failed jobs", ""]
        lines += [f"- {r['key'][:12]} {r['class']} draw {r['draw']}: {r['error']}" for r in failures[:20]]
    export(directory, into=staging)
    (staging / "report.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return directory / "report.md"


def _commit(staging: Path, directory: Path) -> None:
    """Move every staged output into the folder, each replacing the previous one by a rename (a
    folder: renamed aside, then removed), with Ctrl-C and SIGTERM held until the last is in."""
    import signal
    import threading

    held = threading.current_thread() is threading.main_thread() and hasattr(signal, "pthread_sigmask")
    if held:
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    try:
        for name in ("worst", "late"):
            old = directory / name
            if old.is_dir() and not old.is_symlink():
                aside = partial_name(old)
                old.rename(aside)
                shutil.rmtree(aside, ignore_errors=True)
        for item in sorted(staging.iterdir(), key=lambda p: p.name == "report.md"):  # the report last
            os.replace(item, directory / item.name)
    finally:
        if held:
            signal.pthread_sigmask(signal.SIG_SETMASK, previous)
