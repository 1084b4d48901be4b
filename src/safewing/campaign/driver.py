r"""Run a campaign: expand the jobs, skip the finished ones, spread the rest, commit each result.

:func:`expand` turns a :class:`~safewing.campaign.spec.CampaignSpec` into
:class:`CampaignJob` objects (every class x grid point x draw, the filtered job then its
unfiltered twin). :func:`run_campaign` opens (or creates) the folder's ledger, leaves out the jobs
whose key is already ``done``, packs the others into tasks of :func:`batch_size` jobs (a task is
a list of jobs, :func:`run_batch`; small encounters go many to a task so that the overhead of a
task stays small, long ones one to a task) and hands the tasks to
:func:`safewing.executors.run_jobs` on the chosen executor; the ledger commits a task's rows
when it finishes, in this process. A ``kill -9`` of the driver therefore loses at most the tasks
in flight, and a resumed run never runs a finished job again. The folder itself (spec file,
ledger, the exclusive ``flock`` on ``DIR/.campaign.lock`` a driver holds while it runs, so that a
second driver on the same folder is refused) is :mod:`safewing.campaign.folder`.

Executors (:func:`safewing.executors.open_executor`): ``serial`` (this process), ``process`` (a
local process pool, all cores by default) and ``dask`` (a local cluster, or a running one at
``scheduler="tcp://HOST:PORT"``, which must be trusted: see :mod:`safewing.executors`). A Dask
worker that dies mid-task has its task re-run elsewhere by the scheduler, and the ledger's
primary key keeps a job recorded once even if it ever ran twice.
"""

from __future__ import annotations

import math
import os
import shutil
import socket
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, cast

from ..errors import ParameterError, RunFolderError, ScenarioError
from ..executors import check_executor_options, open_executor, run_jobs
from ..methods import SCENARIO_METHOD, get_method
from ..metrics import flat_summary
from .encounters import encounter
from .folder import check_folder, exclusive_lock, is_campaign_folder, load_folder_spec, prepare_folder
from .jobs import Job, run_job, run_job_batch
from .ledger import LEDGER_NAME, Ledger, export, read_rows, utc_now
from .spec import BATCH_AUTO, CampaignSpec

__all__ = [
    "TARGET_TASK_AIRCRAFT",
    "TARGET_TASK_WORK",
    "CampaignJob",
    "CampaignOutcome",
    "batch_size",
    "estimate",
    "expand",
    "find_job",
    "rerun",
    "run_batch",
    "run_campaign",
]

#: "auto" batches pack about this many aircraft into one task's fleet: the per-step cost of a
#: step call is paid once for the whole pack (benchmarks/bench_engine.py: 1000 two-aircraft
#: encounters packed run at 3-5 M aircraft-steps/s against 0.1-0.2 M for one pair alone) ...
TARGET_TASK_AIRCRAFT = 1024
#: ... and at most this much flying (aircraft x steps), so that a task stays short: a killed
#: driver loses at most the tasks in flight.
TARGET_TASK_WORK = 2.5e7
MAX_BATCH = 512


@dataclass(frozen=True)
class CampaignJob:
    """A :class:`Job` with its place in the campaign (what the ledger records beside the results)."""

    job: Job
    encounter_class: str
    point: int
    point_label: str
    draw: int
    parameters: dict[str, Any] = field(compare=False)
    key: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "key", self.job.key)

    def row(self) -> dict[str, Any]:
        """The parameter columns of the ledger row."""
        return {
            "key": self.key,
            "class": self.encounter_class,
            "point": self.point,
            "point_label": self.point_label,
            "draw": self.draw,
            "seed": self.job.seed,
            "filtered": self.job.filtered,
            "parameters": self.parameters,
        }


def expand(spec: CampaignSpec) -> list[CampaignJob]:
    """Every job of a campaign, in order (class, grid point, draw, filtered then unfiltered).

    Raises
    ------
    ScenarioError
        A draw cannot be built, or two jobs would have the same key.
    """
    jobs: list[CampaignJob] = []
    memo: dict = {}  # a box draw is drawn once for every grid point whose barrier accepts it
    for encounter_class in spec.classes:
        for index, (point, label) in enumerate(zip(spec.points(), spec.labels(), strict=True)):
            frame = spec.frame(point)
            method = dict(point).get("method", SCENARIO_METHOD)
            drawn: dict[tuple, int] = {}  # the aircraft of each draw, when the seed changes nothing else
            for draw in range(spec.draws):
                scenario, parameters = encounter(spec, encounter_class, point, draw, frame, memo)
                if not _uses_seed(frame):
                    first = drawn.setdefault(scenario.aircraft, draw)
                    if first != draw:
                        raise ScenarioError(
                            f"classes.{encounter_class.name}: expected draws that differ (independent samples), "
                            f"got draw {draw} identical to draw {first} at {label} (no parameter of the class is "
                            "random and the sensor is exact); give a parameter a law or set draws = 1"
                        )
                flights = (True, False) if spec.baseline else (True,)
                for filtered in flights:
                    text = f"{encounter_class.name} {label} draw {draw}"
                    job = Job(scenario, filtered=filtered, label=text, method=method)
                    scenario = job.scenario  # resolved once for both flights
                    jobs.append(CampaignJob(job, encounter_class.name, index, label, draw, parameters))
    seen: dict[str, CampaignJob] = {}
    for item in jobs:
        if item.key in seen:
            other = seen[item.key]
            raise ScenarioError(
                f"classes.{item.encounter_class}: expected distinct jobs, got draw {item.draw} at {item.point_label} "
                f"identical to {other.encounter_class} draw {other.draw} at {other.point_label}"
            )
        seen[item.key] = item
    return jobs


def _uses_seed(frame: Any) -> bool:
    """Whether a run's seed changes its flight beyond the aircraft drawn: a sensor that draws noise,
    dropouts or detections at the edge of its range."""
    sensing = frame.sensing
    return bool(
        sensing.position_noise_m > 0.0
        or sensing.heading_noise > 0.0
        or sensing.dropout > 0.0
        or (sensing.falloff_m > 0.0 and sensing.edge_probability < 1.0)
    )


def batch_size(spec: CampaignSpec, jobs: Sequence[CampaignJob], workers: int) -> int:
    """Jobs per task: the spec's ``batch``, or "auto".

    "auto": as many jobs as pack :data:`TARGET_TASK_AIRCRAFT` aircraft into a task, with at
    most ``TARGET_TASK_WORK`` aircraft-steps of flying and ``MAX_BATCH`` jobs (judged
    by the largest and longest job), and at least four tasks per worker when there are enough
    jobs. One-minute pair encounters go 512 to a task; a 200-aircraft circle goes alone.
    """
    if spec.batch != BATCH_AUTO:
        return int(spec.batch)
    if not jobs:
        return 1
    aircraft = max(item.job.scenario.count for item in jobs)
    work = max(item.job.scenario.count * item.job.scenario.steps for item in jobs)
    size = min(MAX_BATCH, TARGET_TASK_AIRCRAFT // aircraft, int(TARGET_TASK_WORK // max(1, work)))
    return max(1, min(size, math.ceil(len(jobs) / (4 * max(1, workers)))))


def run_batch(jobs: Sequence[Job]) -> list[dict[str, Any]]:
    """Fly a task's jobs one after the other; one result row per job, in order.

    The filtered jobs of a batch fly together (:func:`safewing.campaign.jobs.run_job_batch`,
    packed worlds of the compiled engine). If that raises, the jobs are flown one by one so that
    the one that fails is recorded as ``failed`` with its error (type and first line) and the
    others still run; the driver counts and reports failures.
    """
    worker = f"{socket.gethostname()}:{os.getpid()}"
    started = utc_now()
    try:
        packed = run_job_batch(jobs)
    except Exception:  # find the failing job below, one at a time
        packed = None
    if packed is not None:
        finished = utc_now()
        return [
            {"status": "done", "error": None, "metrics": flat_summary(summary), "started_at": started,
             "finished_at": finished, "worker": worker}
            for summary in packed
        ]  # fmt: skip
    rows: list[dict[str, Any]] = []
    for job in jobs:
        started = utc_now()
        try:
            metrics = flat_summary(run_job(job))
        except Exception as exc:  # recorded in the ledger as a failed job, never dropped
            text = str(exc).splitlines()[0] if str(exc) else ""
            rows.append(
                {"status": "failed", "error": f"{type(exc).__name__}: {text}", "metrics": None,
                 "started_at": started, "finished_at": utc_now(), "worker": worker}
            )  # fmt: skip
            continue
        rows.append(
            {"status": "done", "error": None, "metrics": metrics, "started_at": started,
             "finished_at": utc_now(), "worker": worker}
        )  # fmt: skip
    return rows


@dataclass(frozen=True)
class CampaignOutcome:
    """What a call of :func:`run_campaign` did."""

    total: int
    skipped: int
    ran: int
    failed: int
    wall_time_s: float
    executor: str
    batch: int
    files: tuple[Path, ...] = ()

    @property
    def jobs_per_second(self) -> float:
        """Jobs run by this call per second of wall time."""
        return self.ran / self.wall_time_s if self.wall_time_s > 0 else math.inf


def run_campaign(
    spec: CampaignSpec,
    directory: str | Path,
    *,
    executor: str = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    progress: Callable[[int, int, int], None] | None = None,
    jobs: Sequence[CampaignJob] | None = None,
) -> CampaignOutcome:
    """Run (or resume) a campaign into ``directory``.

    Parameters
    ----------
    spec : CampaignSpec
    directory : path
        The campaign folder: ``spec.toml``, ``campaign.sqlite``, ``results.csv`` (and
        ``results.parquet`` with pyarrow).
    executor, workers, scheduler
        See :func:`safewing.executors.open_executor`.
    progress : callable (done, total, failed), optional
        Called in this process after the start and as each task finishes (``done`` counts
        the jobs already in the ledger).
    jobs : sequence of CampaignJob, optional
        ``expand(spec)`` when already computed.
    """
    start = time.perf_counter()
    check_executor_options(executor, workers, scheduler)
    jobs = list(expand(spec) if jobs is None else jobs)
    check_methods(spec)
    directory = Path(directory)
    check_folder(directory, spec)  # refuse, changing nothing, before the folder and its lock are made
    created = not directory.exists()
    with exclusive_lock(directory):
        try:
            ledger_path = prepare_folder(directory, spec, len(jobs))
            with Ledger(ledger_path, spec.digest) as ledger:
                outcome = _run_pending(spec, ledger, jobs, executor, workers, scheduler, progress)
        except BaseException:
            if created and _untouched(directory):  # made by this call (under its lock), nothing recorded
                shutil.rmtree(directory, ignore_errors=True)
            raise
    files = tuple(export(directory))
    return CampaignOutcome(
        total=len(jobs),
        skipped=outcome[0],
        ran=outcome[1],
        failed=outcome[2],
        wall_time_s=time.perf_counter() - start,
        executor=executor if scheduler is None else f"dask at {scheduler}",
        batch=outcome[3],
        files=files,
    )


def _untouched(directory: Path) -> bool:
    """Whether a campaign folder holds no recorded job (or no ledger at all)."""
    try:
        _, rows = read_rows(directory / LEDGER_NAME)
    except RunFolderError:
        return not (directory / LEDGER_NAME).exists()
    return not rows


def _run_pending(
    spec: CampaignSpec,
    ledger: Ledger,
    jobs: Sequence[CampaignJob],
    executor: str,
    workers: int | None,
    scheduler: str | None,
    progress: Callable[[int, int, int], None] | None,
) -> tuple[int, int, int, int]:
    """Run the jobs not yet done into an open ledger: (skipped, ran, failed, batch)."""
    finished = ledger.done_keys()
    pending = [item for item in jobs if item.key not in finished]
    skipped = len(jobs) - len(pending)
    workers_hint = 1 if executor == "serial" else (workers or os.cpu_count() or 1)
    size = batch_size(spec, pending, workers_hint)
    tasks = [pending[i : i + size] for i in range(0, len(pending), size)]
    state = {"done": skipped, "failed": 0}
    if progress is not None:
        progress(state["done"], len(jobs), 0)

    def on_result(index: int, rows: list[dict[str, Any]]) -> None:
        task = tasks[index]
        if len(rows) != len(task):  # a row matched to the wrong job would corrupt the ledger
            raise RuntimeError(f"campaign batch: {len(rows)} results for {len(task)} jobs")
        ledger.record({**item.row(), **row} for item, row in zip(task, rows, strict=True))
        state["done"] += len(rows)
        state["failed"] += sum(row["status"] == "failed" for row in rows)
        if progress is not None:
            progress(state["done"], len(jobs), state["failed"])

    if tasks:
        with open_executor(executor, workers, scheduler) as pool:
            run_jobs(run_batch, [[item.job for item in task] for task in tasks], pool, on_result=on_result)
    return skipped, len(pending), state["failed"], size


def check_methods(spec: CampaignSpec) -> None:
    """Refuse a campaign whose variants name a method whose package is not installed, or that
    cannot fly the variant's settings (a peer method and a sensor model, say:
    :meth:`~safewing.methods.base.Method.refuses`), at every grid point of the variant.

    Parameters
    ----------
    spec : CampaignSpec

    Raises
    ------
    ScenarioError
        ``variants.NAME.method: ...`` with the reason (the package to install, the setting).
    """
    for name, pairs in spec.variants:
        method = dict(pairs).get("method", SCENARIO_METHOD)
        flyer = get_method(method)
        reason = flyer.available()
        if reason is not None:
            raise ScenarioError(f"variants.{name}.method: {method!r} cannot fly here: {reason}")
        for point, label in zip(spec.points(), spec.labels(), strict=True):
            if dict(point).get("variant") == name:
                refused = flyer.refuses(spec.frame(point))
                if refused is not None:
                    raise ScenarioError(f"variants.{name}.method: {method!r} cannot fly {label}: {refused}")


# --------------------------------------------------------------------------- re-runs and estimates


def find_job(directory: str | Path, prefix: str) -> CampaignJob:
    """The job of a campaign folder whose key starts with ``prefix`` (at least 6 hex digits).

    Raises
    ------
    RunFolderError
        No job, or more than one, has that prefix.
    """
    spec = load_folder_spec(directory)
    if not isinstance(prefix, str) or len(prefix) < 6 or any(c not in "0123456789abcdef" for c in prefix):
        raise RunFolderError(f"KEY: expected at least 6 lowercase hex digits of a job key, got {prefix!r}")
    matches = [item for item in expand(spec) if item.key.startswith(prefix)]
    if len(matches) != 1:
        raise RunFolderError(
            f"KEY: expected the key (or a unique prefix) of one job of campaign {spec.name!r}, "
            f"got {prefix!r} ({len(matches)} jobs match)"
        )
    return matches[0]


def rerun(
    directory: str | Path,
    prefix: str,
    out: str | Path,
    *,
    force: bool = False,
    figures: bool = True,
    recorders: Sequence[Any] = (),
    replay: Callable[[Any, Path], None] | None = None,
) -> tuple[dict[str, Any], CampaignJob]:
    """Fly one job of a campaign again, recording every step, into an ordinary run folder.

    ``recorders`` and ``replay`` go to :func:`~safewing.sim.simulate` and
    :func:`~safewing.runs.write_run` (``safewing campaign rerun ... --replay`` writes the run's
    HTML replay this way). Returns the run's summary and the job (its ``filtered`` flag says
    which filter flew).
    """
    from ..filters import Unfiltered
    from ..runs import check_writable, write_run
    from ..sim import simulate

    item = find_job(directory, prefix)
    if is_campaign_folder(out):  # --force replaces a run folder, never a campaign (its ledger)
        raise RunFolderError(
            f"--out: {out} is a campaign folder (it holds {LEDGER_NAME}); a re-run writes a run folder, choose another"
        )
    check_writable(Path(out), force)
    job = item.job
    if job.filtered and job.method != SCENARIO_METHOD:
        if recorders:
            raise ParameterError(f"recorders: a {job.method!r} job is flown by its method, without extra recorders")
        result = get_method(job.method).run(job.scenario).result
    else:
        result = simulate(
            job.scenario, safety_filter=None if job.filtered else Unfiltered(job.scenario.vehicle), recorders=recorders
        )
    # a Summary is a TypedDict, i.e. a plain dict at run time
    return cast(dict[str, Any], write_run(result, out, figures=figures, force=force, replay=replay)), item


def estimate(
    spec: CampaignSpec, jobs: Sequence[CampaignJob], workers: int, calibration_steps: int | None = None
) -> dict[str, Any]:
    """Run-time estimate from a calibration run flown the way the campaign flies its tasks.

    Model: for each class, the first task's worth of its jobs at the first grid point
    (:func:`batch_size` of them, at most 64, filtered and unfiltered) is flown packed, as
    :func:`run_batch` flies a task, after a one-step warm-up that loads the compiled code; the
    seconds per job-step measured there, times the steps of every job of that class, make the
    serial time, divided by ``workers`` for the wall time with ideal scaling (task overhead and
    start-up not included). ``calibration_steps`` None flies the calibration jobs in full (a
    step costs more while aircraft sense each other, so the whole flight is the honest sample);
    a number flies only that many first steps (quick, but an out-of-range start underestimates).

    Returns
    -------
    dict
        ``serial_s``, ``wall_s``, ``workers``, ``per_step_s`` ({class: {"filtered": s,
        "unfiltered": s}}, seconds per job-step) and ``calibrated_on`` ({class: jobs flown packed}).
    """
    from dataclasses import replace

    size = min(64, batch_size(spec, jobs, workers))
    per_step: dict[str, dict[str, float]] = {}
    calibrated: dict[str, int] = {}
    for encounter_class in spec.classes:
        mine = [item.job for item in jobs if item.encounter_class == encounter_class.name and item.job.filtered]
        sample = []
        for job in mine[:size]:
            scenario = job.scenario
            steps = scenario.steps if calibration_steps is None else min(calibration_steps, scenario.steps)
            sample.append(
                replace(job, scenario=replace(scenario, sim=replace(scenario.sim, duration=steps * scenario.sim.dt)))
            )
        first = sample[0].scenario
        run_job(Job(replace(first, sim=replace(first.sim, duration=first.sim.dt))))  # warm-up
        per_step[encounter_class.name] = {}
        calibrated[encounter_class.name] = len(sample)
        for filtered in (True, False):
            batch = [replace(job, filtered=filtered) for job in sample]
            started = time.perf_counter()
            run_job_batch(batch)
            per_step[encounter_class.name]["filtered" if filtered else "unfiltered"] = (
                time.perf_counter() - started
            ) / sum(job.scenario.steps for job in batch)
    serial = sum(
        per_step[item.encounter_class]["filtered" if item.job.filtered else "unfiltered"] * item.job.scenario.steps
        for item in jobs
    )
    return {
        "serial_s": serial,
        "wall_s": serial / max(1, workers),
        "workers": workers,
        "per_step_s": per_step,
        "calibrated_on": calibrated,
    }
