"""Jobs: a resolved scenario plus how to fly it, and the functions that fly them.

A :class:`Job` is a resolved scenario plus how to fly it (seed, filtered or not, who avoids,
how often to record); :func:`run_job` flies one and returns its summary, :func:`run_job_batch`
flies several packed. Many jobs are spread over processes by
:func:`safewing.executors.run_jobs` (``run_jobs(run_job, jobs, executor)``): sweeps, the paper's
experiments, the stress suite and campaigns all go through it. A job's :attr:`Job.key` is a hash
of what determines its result (the resolved scenario's TOML, the seed, the options, the engine
version), so a ledger can tell a finished job from a new one.
"""

from __future__ import annotations

import hashlib
import itertools
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from .._version import __version__
from ..errors import ParameterError
from ..filters import Unfiltered
from ..methods import METHODS, SCENARIO_METHOD, get_method
from ..metrics import Summary, summarize
from ..runs import load_any
from ..scenarios import Scenario, to_toml
from ..scenarios.build import reseed, resolve
from ..sim import simulate

__all__ = ["ENGINE_VERSION", "Job", "grid", "run_job", "run_job_batch"]

#: Part of every job key: results of another safewing version are other results.
ENGINE_VERSION = f"safewing {__version__}"


@dataclass(frozen=True)
class Job:
    """One run to do.

    Parameters
    ----------
    scenario : Scenario
        Resolved on construction (``"auto"`` becomes numbers) and re-seeded when ``seed`` is
        given, so the job carries exactly what it will fly.
    seed : int, optional
        Overrides ``scenario.sim.seed`` (a formation is re-expanded with it).
    filtered : bool
        False: fly the nominal commands clipped to the box (the unfiltered baseline).
    record_every : int
        Passed to :func:`safewing.sim.simulate` (metrics see every step regardless).
    label : str
        Free text carried along (a grid point, a case name).
    method : str
        Who avoids, a name of :data:`safewing.methods.registry.METHODS`: ``"scenario"`` (the default),
        the scenario's own filter, or another method of the registry (``"mvp"``: BlueSky's MVP;
        ``"orca"``, ``"orca-native"``: RVO2; ``"safewing"``: the product defaults forced over the
        scenario; ...) flying the same aircraft, nominal guidance, missions and flows. The
        unfiltered twin (``filtered=False``) flies the clipped nominal whatever the method.
    """

    scenario: Scenario
    seed: int | None = None
    filtered: bool = True
    record_every: int = 1000
    label: str = ""
    method: str = SCENARIO_METHOD

    def __post_init__(self) -> None:
        if not isinstance(self.scenario, Scenario):
            raise ParameterError(f"scenario: expected a Scenario, got {type(self.scenario).__name__}")
        if not isinstance(self.method, str) or self.method not in METHODS:
            raise ParameterError(f"method: expected one of {', '.join(map(repr, METHODS))}, got {self.method!r}")
        scenario = self.scenario
        if self.seed is not None and self.seed != scenario.sim.seed:
            scenario = reseed(scenario, self.seed)
        object.__setattr__(self, "scenario", resolve(scenario))
        object.__setattr__(self, "seed", self.scenario.sim.seed)

    @property
    def key(self) -> str:
        """Hex SHA-256 of the resolved scenario, seed, options and :data:`ENGINE_VERSION` (the
        method only when it is not the scenario's own filter, so that those keys stay what they
        were before methods existed)."""
        lines = [ENGINE_VERSION, _scenario_text(self.scenario), f"seed={self.seed}", f"filtered={self.filtered}",
                 f"record_every={self.record_every}"]  # fmt: skip
        if self.method != SCENARIO_METHOD:
            lines.append(f"method={self.method}")
        text = "\n".join(lines)
        return hashlib.sha256(text.encode("utf-8")).hexdigest()


#: The last scenario written for a key and its text: a campaign's filtered and unfiltered twins
#: share one resolved scenario, written once (held here, so the identity test stays valid).
_last_text: tuple[Scenario, str] | None = None


def _scenario_text(scenario: Scenario) -> str:
    global _last_text
    last = _last_text
    if last is not None and last[0] is scenario:
        return last[1]
    text = to_toml(scenario)
    _last_text = (scenario, text)
    return text


def run_job(job: Job) -> Summary:
    """Fly one job; its summary (:func:`safewing.metrics.summarize`).

    The scenario's own filter and the unfiltered twin are flown by :func:`safewing.simulate`
    with the job's ``record_every``; another method by its :meth:`~safewing.methods.base.Method.run`.
    """
    if job.filtered and job.method != SCENARIO_METHOD:
        return get_method(job.method).run(job.scenario).summary
    limits = job.scenario.vehicle
    result = simulate(
        job.scenario, safety_filter=None if job.filtered else Unfiltered(limits), record_every=job.record_every
    )
    return summarize(result)


def run_job_batch(jobs: Sequence[Job]) -> list[Summary]:
    """Fly several jobs at once, packed with :func:`safewing.simulate_many` (one call per step
    for all of them: the compiled engine, with or without autopilot lag, or the numpy pipeline
    for sensor models, intruders and the unfiltered twins); a peer method's jobs fly one by one
    (:func:`run_job`). Same summaries as :func:`run_job` of each."""
    from ..sim import simulate_many

    summaries: list[Summary | None] = [None] * len(jobs)
    by_record: dict[int, list[int]] = {}
    for index, job in enumerate(jobs):
        if job.filtered and job.method != SCENARIO_METHOD:
            summaries[index] = run_job(job)
            continue
        by_record.setdefault(job.record_every, []).append(index)
    for every, members in by_record.items():
        results = simulate_many(
            [jobs[i].scenario for i in members], record_every=every, filtered=[jobs[i].filtered for i in members]
        )
        for index, result in zip(members, results, strict=True):
            summaries[index] = summarize(result)
    missing = [index for index, summary in enumerate(summaries) if summary is None]
    if missing:  # a gap would shift every later summary onto another job's ledger row
        raise RuntimeError(f"run_job_batch: no summary for jobs {missing}")
    return [summary for summary in summaries if summary is not None]


def grid(
    source: str,
    axes: Sequence[tuple[str, Sequence[Any]]],
    fixed: Iterable[str] = (),
    *,
    authors_delta: bool = False,
    **options: Any,
) -> list[Job]:
    """Jobs for every point of a grid of overrides, e.g. ``[("sensing.range", [330.0, 340.0])]``.

    ``source`` is a built-in name, a TOML path or a mission ``.xml`` (:func:`safewing.runs.load_any`);
    each point is loaded with ``fixed`` then its own overrides, so every key is validated here,
    before any job runs. ``options`` go to every :class:`Job`; a job's label is its overrides.
    """
    jobs = []
    for point in itertools.product(*(values for _, values in axes)):
        overrides = [*fixed, *(f"{key}={value!r}" for (key, _), value in zip(axes, point, strict=True))]
        scenario = load_any(source, overrides, authors_delta)
        jobs.append(Job(scenario, label=" ".join(overrides), **options))
    return jobs
