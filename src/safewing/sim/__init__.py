"""The simulator: one spine for a run (plan, step, loop, record).

* :func:`simulate` (one run) and :func:`simulate_many` (many runs packed as worlds of one fleet),
  the user entry points (:mod:`.api`): they build each run's
  :class:`~safewing.scenarios.build.Plan` once and fly it;
* :func:`fly` (:mod:`.loop`), the one loop over W worlds;
* :class:`Stepper` and its implementations (:mod:`.step`): :class:`ReferenceStepper` (the numpy
  pipeline, :func:`advance`), :class:`CompiledStepper` (the compiled engine), :class:`ExternalStepper`
  (a method with its own dynamics), :class:`WindStepper` (either of the first two in a moving
  air mass); :func:`stepper_for` is the one rule choosing between them;
* the recorders (:mod:`.recorders`): what a run measures, written once for one world or many.

``simulate(scenario, seed)`` is a pure function of its arguments: the same scenario and seed
give identical arrays. It writes no files and draws nothing (see :mod:`safewing.runs` and
:mod:`safewing.plots`). Data flow of one step: states -> nominal commands -> sensed pairs ->
barrier values and rows (vectorised over pairs) -> one small QP per aircraft (batched) ->
exact zero-order-hold integration -> recorders. Metrics that must see every step (minimum
separation, barrier, command steps, bound-to-bound flips, statuses) are kept every step even
when the trajectory itself is only recorded every ``record_every`` steps.

This package and the plan are the extension tier for new steppers and recorders: a new stepper is
one class meeting :class:`Stepper` (plus one line in :func:`stepper_for` when it should be chosen
by itself), a new per-step statistic one recorder in :func:`default_recorders` and one field of
:class:`safewing.metrics.Summary`.
"""

from .api import MAX_PACKED_AIRCRAFT, simulate, simulate_many
from .loop import fly, safe_spawn_check
from .recorders import (
    COMPONENTS,
    STUCK_COUPLING_MIN_S,
    CommandRecorder,
    FilterRecorder,
    LivenessRecorder,
    NeighbourRecorder,
    Recorder,
    RecorderOutput,
    RunInfo,
    SeparationRecorder,
    StepData,
    StepResult,
    TrajectoryRecorder,
    WorldsRecorder,
    default_recorders,
    stuck_components,
)
from .step import (
    CompiledStepper,
    ExternalStepper,
    ReferenceStepper,
    StepOutcome,
    Stepper,
    WindStepper,
    advance,
    stepper_for,
)

__all__ = [
    "COMPONENTS",
    "MAX_PACKED_AIRCRAFT",
    "STUCK_COUPLING_MIN_S",
    "CommandRecorder",
    "CompiledStepper",
    "ExternalStepper",
    "FilterRecorder",
    "LivenessRecorder",
    "NeighbourRecorder",
    "Recorder",
    "RecorderOutput",
    "ReferenceStepper",
    "RunInfo",
    "SeparationRecorder",
    "StepData",
    "StepOutcome",
    "StepResult",
    "Stepper",
    "TrajectoryRecorder",
    "WindStepper",
    "WorldsRecorder",
    "advance",
    "default_recorders",
    "fly",
    "safe_spawn_check",
    "simulate",
    "simulate_many",
    "stepper_for",
    "stuck_components",
]
