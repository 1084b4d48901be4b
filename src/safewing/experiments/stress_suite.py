"""The discrete-time stress suite (``safewing stress``): dense traffic, converging circles, loitering.

The cases are data (:data:`STRESS_CASES`: a label, a built-in and overrides); the suite runs them
through :func:`safewing.executors.run_jobs` and writes ``stress.csv`` and ``stress.md``.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor
from pathlib import Path

from ..campaign import Job, run_job
from ..executors import run_jobs
from ..metrics import flat_summary
from ..scenarios import load_scenario
from ..tables import markdown_table, write_csv

#: The stress suite: dense random traffic, converging circles that cross and then loiter at
#: their goals, several seeds. ``quick`` is the CI subset.
STRESS_CASES = {
    "full": [
        *[
            (
                f"random-100 seed {s}",
                "random-100",
                ["formation.size=4000", "formation.min_spacing=330", "sim.duration=120", f"sim.seed={s}"],
            )
            for s in (1, 2, 3)
        ],
        # The same traffic with a nominal that does not chatter by itself (the point controller's
        # heading gain k * distance / l saturates the turn rate at long range in discrete time).
        *[
            (
                f"random-100 heading-nominal seed {s}",
                "random-100",
                [
                    "formation.size=4000",
                    "formation.min_spacing=330",
                    "sim.duration=120",
                    f"sim.seed={s}",
                    "nominal.kind=heading",
                    "nominal.gain=0.5",
                ],
            )
            for s in (1, 2)
        ],
        *[
            (
                f"circle-{n} seed {s}",
                f"circle-{n}",
                ["formation.radius=1500", "formation.heading_noise_deg=1.0", "sim.duration=150", f"sim.seed={s}"],
            )
            for n in (50, 100)
            for s in (1, 2)
        ],
        (
            "circle-200 seed 1",
            "circle-200",
            ["formation.radius=1500", "formation.heading_noise_deg=1.0", "sim.duration=150", "sim.seed=1"],
        ),
    ],
    "quick": [
        (
            "random-100 seed 1",
            "random-100",
            ["formation.size=4000", "formation.min_spacing=330", "sim.duration=40", "sim.seed=1"],
        ),
        (
            "random-100 heading-nominal seed 1",
            "random-100",
            [
                "formation.size=4000",
                "formation.min_spacing=330",
                "sim.duration=40",
                "sim.seed=1",
                "nominal.kind=heading",
                "nominal.gain=0.5",
            ],
        ),
        (
            "circle-50 seed 1",
            "circle-50",
            ["formation.radius=1500", "formation.heading_noise_deg=1.0", "sim.duration=90", "sim.seed=1"],
        ),
    ],
}
STRESS_COLUMNS = (
    "case",
    "aircraft",
    "steps",
    "min_separation_m",
    "pairs_below_d_safe",
    "min_barrier",
    "infeasible_steps",
    "fallback_steps",
    "max_command_step_v",
    "max_command_step_omega",
    "max_command_step_zeta",
    "bound_flips_omega",
    "filter_bound_flips_omega",
    "longest_flip_streak_omega",
    "longest_filter_flip_streak_omega",
    "wall_time_s",
)


def stress(
    out: Path,
    quick: bool = False,
    overrides=(),
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> list[dict]:
    """Run the stress suite; write ``stress.csv`` and ``stress.md``; return the rows."""
    cases = STRESS_CASES["quick" if quick else "full"]
    # Every case is loaded (and validated) here: bad overrides fail before anything runs.
    jobs = [
        Job(load_scenario(source, [*case_overrides, *overrides]), label=label)
        for label, source, case_overrides in cases
    ]
    summaries = run_jobs(run_job, jobs, executor, progress=progress)
    rows = [{"case": label, **flat_summary(summary)} for (label, _, _), summary in zip(cases, summaries, strict=True)]
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "stress.csv", rows, STRESS_COLUMNS)
    lines = [
        f"# safewing stress suite ({'quick' if quick else 'full'}), overrides: {' '.join(overrides) or 'none'}",
        "",
        *markdown_table(rows, STRESS_COLUMNS),
    ]
    (out / "stress.md").write_text("\n".join(lines) + "\n")
    return rows
