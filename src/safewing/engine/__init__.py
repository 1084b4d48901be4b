"""The compiled step engine: one numba call advances every aircraft of many worlds by one step.

:class:`CompiledEngine` reproduces the decentralised :class:`~safewing.filters.SafetyFilter`
followed by :func:`~safewing.dynamics.step` (the numpy pipeline stays the readable reference
and the oracle of the tests).
"""

from .compiled import PARALLEL_MIN, CompiledEngine, EngineStep

__all__ = ["PARALLEL_MIN", "CompiledEngine", "EngineStep"]
