"""Watch a run: a self-contained HTML replay and animations.

The replay is :func:`~safewing.replay.html.write_replay`, the animations
:func:`~safewing.replay.animate.write_animation`.

Both read a :class:`~safewing.results.SimResult` only (a fresh one or a run folder's, see
:func:`safewing.runs.load_run`). A run made with :class:`ReplayRecorder` among its recorders also
shows which aircraft sensed which, the barrier value of every sensed pair and the active rows.
"""

from .animate import write_animation
from .html import replay_data, write_replay
from .recorder import ReplayRecorder

__all__ = ["ReplayRecorder", "replay_data", "write_animation", "write_replay"]
