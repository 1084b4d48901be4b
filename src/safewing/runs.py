"""The run folder: load a source, write a run atomically, read one back with checks.

A run folder holds ``scenario.toml`` (the resolved scenario: numbers flown, no ``"auto"``),
``trajectory.npz`` (arrays only), ``summary.json`` (written last) and figures. It is written into
a temporary sibling folder and renamed into place at the end, so an interrupted run leaves the
previous folder untouched (or no folder), never a mix; an existing non-empty folder is replaced
only when asked (``force=True``). Readers check what they read: a damaged array file, or arrays
that do not match the scenario (aircraft count, steps), is a :class:`RunFolderError`.
"""

from __future__ import annotations

import json
import os
import secrets
import shutil
import zipfile
from collections.abc import Sequence
from pathlib import Path

from ._atomic import swap_into_place
from .errors import RunFolderError, ScenarioError
from .metrics import Summary, summarize
from .results import SimResult
from .scenarios import (
    Scenario,
    load_bluesky_scenario,
    load_mission,
    load_scenario,
    scenario_from_dict,
    scenario_to_dict,
    to_toml,
)
from .scenarios.build import resolve
from .scenarios.io import apply_overrides

__all__ = [
    "RUN_FILES",
    "check_writable",
    "is_unsafe",
    "load_any",
    "load_run",
    "summary_line",
    "write_run",
]

#: The files every run folder has (figures come on top).
RUN_FILES = ("scenario.toml", "trajectory.npz", "summary.json")


def load_any(
    source: str, overrides: Sequence[str] = (), authors_delta: bool = False, warn=None, origin=None
) -> Scenario:
    """A scenario from a TOML file, a built-in name, a SCRIMMAGE mission (``.xml``) or a BlueSky ``.scn``.

    Parameters
    ----------
    source : str
        A ``.toml`` path, a built-in name or a ``.xml`` mission path.
    overrides : sequence of str
        ``"dotted.key=value"`` strings (as ``--set``).
    authors_delta : bool
        For missions: the authors' ``radians(delta)`` (see :func:`~safewing.scenarios.load_mission`).
    warn : callable (str), optional
        Receives the list of ignored mission tags or BlueSky commands (default: nothing is said).
    origin : (float, float, float), optional
        For ``.scn`` files: the plane's origin (see :func:`~safewing.scenarios.load_bluesky_scenario`).
    """
    if str(source).lower().endswith(".xml"):
        scenario, ignored = load_mission(source, authors_delta=authors_delta)
        if ignored and warn is not None:
            warn(f"ignored mission tags: {', '.join(ignored)}")
        if overrides:
            data = apply_overrides(scenario_to_dict(scenario), overrides)
            scenario = scenario_from_dict(data, name=scenario.name)
        return scenario
    if str(source).lower().endswith(".scn"):
        scenario, ignored = load_bluesky_scenario(source, overrides, origin)
        if ignored and warn is not None:
            warn(f"ignored BlueSky commands: {', '.join(ignored)}")
        return scenario
    return load_scenario(source, overrides)


def is_unsafe(summary: Summary | dict) -> bool:
    """Whether a run's summary shows a separation below d_safe.

    Parameters
    ----------
    summary : Summary or dict
    """
    return summary["min_separation_m"] is not None and summary["min_separation_m"] < summary["d_safe_m"]


def summary_line(summary: Summary | dict) -> str:
    """One line that says how a run went.

    Parameters
    ----------
    summary : Summary or dict
    """
    separation = summary["min_separation_m"]
    shown = "n/a (one aircraft)" if separation is None else f"{separation:.3f} m"
    # The plant when it is not the kinematic model (summaries written before the plant keys: kinematic).
    plant = (
        ""
        if summary.get("plant", "kinematic") == "kinematic"
        else (f"plant {summary['plant']} {summary.get('plant_aircraft')} at {summary.get('plant_rate_hz') or 0:g} Hz, ")
    )
    return (
        f"{summary['scenario']}: {summary['aircraft']} aircraft, {summary['steps']} steps, "
        f"min separation {shown} (d_safe {summary['d_safe_m']}), "
        f"fallback {summary['fallback_steps']}, infeasible {summary['infeasible_steps']}, "
        + (f"recovery {summary['recovery_steps']}, " if summary.get("recovery_steps") else "")
        + f"{plant}{summary['wall_time_s']:.1f} s"
    )


def check_writable(directory: Path, force: bool = False) -> None:
    """Refuse a run folder before any work: non-empty without ``force``, or not creatable.

    Parameters
    ----------
    directory : Path
        The run folder to be written.
    force : bool
        Allow replacing a non-empty folder.

    Raises
    ------
    RunFolderError
        The folder exists and is not empty (and ``force`` is false), is a file, or its parent
        cannot be written.
    """
    directory = Path(directory)
    if str(directory) in ("", "."):
        raise RunFolderError(f"--out: expected a folder name, got {str(directory)!r}")
    if directory.exists():
        if not directory.is_dir():
            raise RunFolderError(f"--out: expected a folder, got the file {directory}")
        if any(directory.iterdir()) and not force:
            raise RunFolderError(f"--out: {directory} exists and is not empty (pass --force to replace it)")
    parent = directory.absolute().parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise RunFolderError(f"--out: cannot create {directory}: {probe} is not a folder")
    if not os.access(probe, os.W_OK):
        raise RunFolderError(f"--out: cannot create {directory}: {probe} is not writable")


def write_run(
    result: SimResult, directory: str | Path, *, figures: bool = True, force: bool = False, replay=None
) -> Summary:
    """Write a run folder atomically; return its summary.

    The files are written into a temporary sibling folder (``summary.json`` last), which then
    replaces ``directory``. If anything fails or the process is interrupted before the rename,
    ``directory`` is as it was.

    Parameters
    ----------
    result : SimResult
    directory : path
    figures : bool
        Also draw the standard figures (``safewing.plots.write_run_figures``).
    force : bool
        Replace an existing non-empty folder.
    replay : callable (result, folder) -> None, optional
        Writes extra files into the folder before the summary (e.g. an HTML replay).
    """
    directory = Path(directory)
    check_writable(directory, force)
    directory.absolute().parent.mkdir(parents=True, exist_ok=True)
    # The name is chosen before the folder exists, so an interrupt at any point can remove it.
    staging = directory.absolute().parent / f".{directory.name}.{os.getpid()}.{secrets.token_hex(4)}.partial"
    try:
        staging.mkdir()
        (staging / "scenario.toml").write_text(to_toml(resolve(result.scenario)), encoding="utf-8")
        result.save(staging / "trajectory.npz")
        if figures:
            from .plots import write_run_figures

            write_run_figures(result, staging)
        if replay is not None:
            replay(result, staging)
        summary = summarize(result)
        (staging / "summary.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
        swap_into_place(staging, directory)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return summary


def load_run(directory: str | Path) -> SimResult:
    """A run folder's result, without re-running, checked against its ``scenario.toml``.

    Parameters
    ----------
    directory : str or Path
        A folder written by ``safewing run`` (or :func:`write_run`).

    Raises
    ------
    RunFolderError
        A file is missing or damaged, an array holds values of the wrong kind (see
        :meth:`SimResult.load`: headers are checked before any allocation, nothing is unpickled),
        or the arrays do not match the scenario (aircraft count, steps, record_every).
    """
    directory = Path(directory)
    for name in ("scenario.toml", "trajectory.npz"):
        if not (directory / name).is_file():
            raise RunFolderError(f"run folder: expected {directory / name} to exist, it does not")
    try:
        scenario = load_scenario(directory / "scenario.toml")
    except ScenarioError as exc:
        raise RunFolderError(f"run folder {directory}: {exc}") from None
    path = directory / "trajectory.npz"
    try:
        result = SimResult.load(path, scenario)
    except RunFolderError:
        raise
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
        raise RunFolderError(f"{path}: damaged or not a safewing trajectory ({type(exc).__name__}: {exc})") from None
    _check_against_scenario(result, path)
    return result


def _check_against_scenario(result: SimResult, path: Path) -> None:
    scenario = result.scenario
    count, steps, every = scenario.count, scenario.steps, result.record_every
    recorded = len(range(0, steps, every)) if every >= 1 else -1
    expected = {
        "states": (recorded + 1, count, 4),
        "u_nominal": (recorded, count, 3),
        "u_safe": (recorded, count, 3),
        "status": (recorded, count),
        "neighbours": (recorded, count),
        "min_separation": (steps + 1,),
        "min_barrier": (steps,),
        "times": (recorded + 1,),
    }
    for name, shape in expected.items():
        actual = getattr(result, name).shape
        if actual != shape:
            raise RunFolderError(
                f"{path}: {name} has shape {actual}, expected {shape} for the scenario's {count} aircraft, "
                f"{steps} steps and record_every {every} (scenario.toml does not match the arrays)"
            )
    pairs = result.sensed_pairs
    if pairs.ndim != 2 or pairs.shape[1] != 3:
        raise RunFolderError(f"{path}: sensed_pairs has shape {pairs.shape}, expected (M, 3) rows of (step, i, j)")
    if len(pairs):
        if int(pairs[:, 0].max()) >= max(steps, 1):
            raise RunFolderError(f"{path}: sensed_pairs: expected steps below {steps}, got {int(pairs[:, 0].max())}")
        if int(pairs[:, 1:].max()) >= count:
            raise RunFolderError(
                f"{path}: sensed_pairs: expected aircraft indices below {count}, got {int(pairs[:, 1:].max())}"
            )
