"""Run methods on scenarios and write the comparison: ``comparison.md``, ``comparison.csv``, figures.

:func:`load_specs` turns a SPEC (a scenario file, a built-in, a shipped comparison scenario or
group, several comma separated) into scenarios; :func:`compare` flies every available method on
every scenario through :func:`safewing.executors.run_jobs` (serially, or on any executor) and
returns one row per method x scenario; :func:`write_comparison` writes the table and figures.

The folder is written whole or not at all (``safewing._atomic.staged_folder``): it is
built beside ``out`` and replaces it when complete, and a folder holding anything but a
comparison's own files (:data:`COMPARISON_FILES`) is refused. Printed lines and the Markdown
table show numbers with the fixed decimals of :data:`DECIMALS` (:func:`format_value`); the CSV
keeps every digit.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Callable, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

from .._atomic import check_replaceable, staged_folder
from ..errors import ParameterError, ScenarioError
from ..executors import run_jobs
from ..methods import ARRIVAL_RADIUS, METHODS, MethodRun, get_method
from ..metrics import flat_summary
from ..runs import load_any
from ..scenarios import Scenario
from ..tables import markdown_table, write_csv

__all__ = [
    "COLUMNS",
    "COMPARISON_FILES",
    "DECIMALS",
    "GEOFENCE_COLUMNS",
    "GEOFENCE_SUPPORT",
    "GROUPS",
    "SPEC_FOLDER",
    "Comparison",
    "check_comparison_folder",
    "compare",
    "format_value",
    "geofence_support",
    "load_specs",
    "shipped_specs",
    "write_comparison",
]

#: The shipped comparison scenarios.
SPEC_FOLDER = Path(__file__).with_name("specs")

#: Groups of shipped scenarios by name.
GROUPS = {
    "circles": ("cmp-circle-20", "cmp-circle-50", "cmp-circle-100", "cmp-circle-200"),
    "boxes": ("cmp-box-1", "cmp-box-2", "cmp-box-3"),
}
GROUPS["table"] = GROUPS["circles"] + GROUPS["boxes"]

#: Columns of ``comparison.csv`` (and of the Markdown table).
COLUMNS = (
    "scenario",
    "method",
    "aircraft",
    "min_separation_m",
    "pairs_below_d_safe",
    "arrival_fraction",
    "mean_delay_s",
    "max_delay_s",
    "mean_turn_accel",
    "max_command_step_omega",
    "actuator_violations",
    "throughput",
    "wall_time_s",
)
#: Columns added to the table when a scenario has ``[[geofence]]`` tables (a comparison without
#: geofences writes exactly the columns above).
GEOFENCE_COLUMNS = ("geofence_violations", "min_geofence_distance_m")
#: What each peer is given of the geofences (a method named ``safewing*`` flies the scenario's
#: filter: every region's rows in its QP; any other method not listed: not given them).
GEOFENCE_SUPPORT = {
    "orca": "keep-out zones and the keep-in area as RVO2 static obstacles (planar: no altitude bounds)",
    "orca-native": "keep-out zones and the keep-in area as RVO2 static obstacles (planar: no altitude bounds)",
    "mvp": "not given them: BlueSky's MVP has no geofences in its resolution (the regions are only measured)",
    "unfiltered": "not given them (no avoidance; the regions are only measured)",
}


def geofence_support(method: str) -> str:
    """One line: what ``method`` is given of a scenario's geofences (:data:`GEOFENCE_SUPPORT`)."""
    if method in GEOFENCE_SUPPORT:
        return GEOFENCE_SUPPORT[method]
    if method.startswith("safewing"):
        return "every region's rows in the filter's QP, with the pair rows"
    return "not given them (the regions are only measured)"


#: The files a comparison folder holds (glob patterns): ``--force`` replaces nothing else.
COMPARISON_FILES = ("comparison.csv", "comparison.md", "separation-*.png")
#: Decimals of each number shown in printed lines and in ``comparison.md`` (m, s, fractions).
DECIMALS = {
    "min_separation_m": 3,
    "arrival_fraction": 3,
    "mean_delay_s": 2,
    "max_delay_s": 2,
    "mean_turn_accel": 4,
    "max_command_step_omega": 4,
    "throughput": 0,
    "wall_time_s": 2,
}


def format_value(key: str, value: Any) -> str:
    """``value`` as shown in a printed line or the Markdown table: ``"-"`` for None, a float
    with the fixed decimals of :data:`DECIMALS` (3 for other keys), anything else as ``str``.

    >>> format_value("mean_delay_s", 4.004999999999999), format_value("min_separation_m", 6.2539)
    ('4.00', '6.254')
    """
    if value is None:
        return "-"
    if isinstance(value, float):
        if not math.isfinite(value):
            return str(value)
        return f"{value:.{DECIMALS.get(key, 3)}f}"
    return str(value)


def check_comparison_folder(out: str | Path) -> None:
    """Refuse, before any work, an ``out`` holding files a comparison does not write."""
    check_replaceable(out, COMPARISON_FILES, "safewing compare")


def shipped_specs() -> list[str]:
    """Names of the shipped comparison scenarios (``safewing compare NAME``)."""
    return sorted(path.stem for path in SPEC_FOLDER.glob("*.toml"))


def load_specs(spec: str, overrides: Sequence[str] = ()) -> list[Scenario]:
    """The scenarios of a SPEC: comma-separated names of groups (:data:`GROUPS`), shipped
    comparison scenarios (:func:`shipped_specs`), scenario files or built-ins, in that order of
    lookup. ``overrides`` (``key=value``) apply to each."""
    tokens = [token.strip() for token in str(spec).split(",") if token.strip()]
    if not tokens:
        raise ScenarioError(f"SPEC: expected one or more scenarios, got {spec!r}")
    names: list[str] = []
    for token in tokens:
        names.extend(GROUPS.get(token, (token,)))
    scenarios = []
    for name in names:
        shipped = SPEC_FOLDER / f"{name}.toml"
        source = str(shipped) if shipped.is_file() and not Path(name).exists() else name
        scenarios.append(load_any(source, overrides))
    seen = [s.name for s in scenarios]
    if len(set(seen)) != len(seen):
        raise ScenarioError(f"SPEC: expected distinct scenario names, got {', '.join(seen)}")
    return scenarios


class Comparison:
    """Rows (one per method x scenario), the runs behind them and the skipped methods."""

    def __init__(self, runs: list[tuple[str, MethodRun]], skipped: dict[str, str]):
        self.runs = runs
        self.skipped = skipped

    @property
    def rows(self) -> list[dict[str, Any]]:
        """Flat rows with at least :data:`COLUMNS`."""
        rows = []
        for scenario_name, run in self.runs:
            row = {**flat_summary(run.summary), **run.extra}
            row.update(scenario=scenario_name, method=run.method, notes=run.notes)
            rows.append(row)
        return rows


def _fly(job: tuple[str, Scenario]) -> tuple[str, MethodRun]:
    name, scenario = job
    return scenario.name, get_method(name).run(scenario)


def compare(
    scenarios: Sequence[Scenario],
    methods: Sequence[str],
    executor: Executor | None = None,
    on_result: Callable[[int, Any], None] | None = None,
) -> Comparison:
    """Fly every available method on every scenario.

    Parameters
    ----------
    scenarios : sequence of Scenario
    methods : sequence of str
        Names from :data:`safewing.methods.METHODS`; unknown names raise, methods whose
        package is missing are skipped (``Comparison.skipped`` says why).
    executor : concurrent.futures.Executor, optional
        Passed to :func:`safewing.executors.run_jobs` (None: serially in this process).
    on_result : callable (index, (scenario name, MethodRun)), optional
    """
    unknown = [name for name in methods if name not in METHODS]
    if unknown or not methods:
        raise ParameterError(f"--methods: expected names from {', '.join(METHODS)}, got {', '.join(methods) or 'none'}")
    skipped: dict[str, str] = {}
    usable = []
    for name in dict.fromkeys(methods):
        reason = get_method(name).available()
        if reason is None:
            usable.append(name)
        else:
            skipped[name] = reason
    jobs = [(name, scenario) for scenario in scenarios for name in usable]
    runs = run_jobs(_fly, jobs, executor, on_result=on_result)
    return Comparison(runs, skipped)


def _definitions(d_safe: float) -> list[str]:
    return [
        "## Definitions",
        "",
        f"- `min_separation_m`: smallest 3-D distance between any two aircraft over every step; "
        f"`pairs_below_d_safe`: distinct pairs that were ever closer than D_s = {d_safe:g} m.",
        f"- `arrival_fraction`: aircraft that came within {ARRIVAL_RADIUS:g} m of their goal; "
        "`mean_delay_s`, `max_delay_s`: arrival time minus the direct flight time "
        f"(straight line less {ARRIVAL_RADIUS:g} m at the nominal cruise speed), over the arrived aircraft.",
        "- `mean_turn_accel`: mean |change of the applied turn rate| per second, rad/s^2 (smoothness); "
        "`max_command_step_omega`: largest one-step change of the turn rate, rad/s.",
        "- `actuator_violations`: aircraft-steps with a command outside the fixed-wing box "
        "(native ORCA is holonomic; BlueSky turns faster than omega_max below the cruise speed).",
        "- `throughput`: aircraft-steps per second of wall time of the run's loop (one process).",
        "",
        "Method settings and caveats: `safewing.methods.registry`, `safewing.methods.orca`, "
        "`safewing.methods.mvp` (MVP's formula at UAV scale, BlueSky's performance model).",
    ]


def write_comparison(comparison: Comparison, out: str | Path, command: str = "") -> list[Path]:
    """Write ``comparison.csv``, ``comparison.md`` and one separation figure per scenario.

    The folder is built beside ``out`` and replaces it when complete: an interrupt or an error
    leaves the previous ``out`` as it was. A folder holding other files is refused.

    Raises
    ------
    RunFolderError
        ``out`` holds files that are not a comparison's (:data:`COMPARISON_FILES`).
    """
    out = Path(out)
    with staged_folder(out, COMPARISON_FILES, "safewing compare") as staging:
        names = _write_comparison(comparison, staging, command)
    return [out / name for name in names]


def _write_comparison(comparison: Comparison, out: Path, command: str) -> list[str]:
    from matplotlib.figure import Figure

    rows = comparison.rows
    fenced = any("geofence_violations" in row for row in rows)
    columns = (*COLUMNS, *GEOFENCE_COLUMNS) if fenced else COLUMNS
    written = [out / "comparison.csv", out / "comparison.md"]
    write_csv(written[0], rows, [*columns, "notes"])
    display = [{key: format_value(key, row.get(key)) for key in columns} for row in rows]
    lines = ["# Comparison", ""]
    if command:
        lines += ["Made with:", "", "```bash", command, "```", ""]
    lines += markdown_table(display, columns)
    lines += [""]
    for name, reason in comparison.skipped.items():
        lines.append(f"- skipped `{name}`: {reason}")
    if fenced:
        methods = dict.fromkeys(run.method for _, run in comparison.runs)
        lines += ["", "## Geofences", ""] + [f"- `{m}`: {geofence_support(m)}" for m in methods]
        lines += [
            "",
            "`geofence_violations`: aircraft-steps inside a keep-out zone or outside the keep-in area; "
            "`min_geofence_distance_m`: the smallest clearance to any region (negative: inside a zone).",
        ]
    notes = {run.method: run.notes for _, run in comparison.runs if run.notes}
    if notes:
        lines += ["", "## Method settings", ""] + [f"- `{m}`: {text}" for m, text in notes.items()]
    d_safe = comparison.runs[0][1].summary["d_safe_m"] if comparison.runs else 5.0
    lines += ["", *_definitions(d_safe), ""]
    written[1].write_text("\n".join(lines), encoding="utf-8")
    by_scenario: dict[str, list[MethodRun]] = {}
    for scenario_name, run in comparison.runs:
        by_scenario.setdefault(scenario_name, []).append(run)
    for scenario_name, runs in by_scenario.items():
        fig = Figure(figsize=(7, 4), layout="constrained")
        ax = fig.subplots()
        for run in runs:
            result = run.result
            separation = result.min_separation
            stride = max(1, len(separation) // 4000)
            times = result.step_times[::stride]
            values = [max(v, 1e-3) if math.isfinite(v) else math.nan for v in separation[::stride]]
            ax.plot(times, values, lw=1.0, label=run.method)
        ax.axhline(runs[0].summary["d_safe_m"], color="black", ls=":", lw=1.0, label="D_s")
        ax.set_yscale("log")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("minimum separation [m]")
        ax.set_title(scenario_name, parse_math=False)  # a name is untrusted text
        ax.legend(fontsize=8)
        path = out / f"separation-{_file_stem(scenario_name)}.png"
        fig.savefig(path, dpi=110, format="png")
        written.append(path)
    return [path.name for path in written]


def _file_stem(name: str) -> str:
    """A scenario name as part of a file name: itself when it has only letters, digits, ``.``,
    ``_`` and ``-`` (what the built-ins use), else those kept, the rest ``_``, and 8 hex digits of
    its hash (a name from someone else's file never names a folder or another file)."""
    stem = re.sub(r"[^A-Za-z0-9._-]", "_", name)[:80].strip(".")
    if stem == name:
        return stem
    return f"{stem or 'scenario'}-{hashlib.sha256(name.encode('utf-8')).hexdigest()[:8]}"
