"""A self-contained HTML replay of a run (one file: script, style and data inline).

:func:`write_replay` writes a page that plays a :class:`~safewing.results.SimResult` in any
browser, opened from disk, offline: play/pause, speed, timeline, step, pan and zoom (a 5 m
encounter in a 15 km scene can be examined), aircraft with heading, trail, goal and status
colour, the selected aircraft's sensing circle, its sensed neighbours coloured by ``h~`` and its
active rows, losses of separation and the closest approach on the timeline and the map, strip
charts of minimum separation and barrier and of the selected aircraft's commands; with
``[[geofence]]`` tables the regions (keep-in area outlined, keep-out zones filled, names as
text).

Safety of a shared file: the page's Content-Security-Policy forbids every network request
(``default-src 'none'``, the one script and style allowed by their SHA-256 hashes); the data is
JSON in a ``<script type="application/json">`` with ``<``, ``>`` and ``&`` escaped, and every
string from the scenario is set with ``textContent``: a run folder cannot put script in the page.

Data and quantisation (little-endian typed arrays, zlib-compressed, base64, decoded in the page
with the browser's ``DecompressionStream``): positions x, y float32 (exactly
``states.astype(float32)``), altitude, heading (wrapped to [-pi, pi)), commands and ``h~``
float16, statuses int8. Frames are the run's recorded states (every ``record_every`` steps and
the final state), thinned by ``stride`` only when asked or when aircraft x frames would exceed
``max_aircraft_frames``. The strip charts use the every-step arrays, reduced to at most
``chart_points`` bins by their minimum (a short dip is never lost). The final state has no filter
call: it shows no sensed pairs, and the status and commands of the last step.

The page exposes its state on ``window.safewingReplay`` (``frame``, ``frameCount``, ``time``,
``positions()``, ``selected``, ``neighbourLines``, ``events``, ``seek``, ``select``, ...).
"""

from __future__ import annotations

import base64
import hashlib
import json
import math
import os
import re
import secrets
import zlib
from importlib import resources
from pathlib import Path
from typing import Any, NoReturn

import numpy as np

from ..errors import ParameterError
from ..filters import FilterStatus
from ..results import SimResult

__all__ = ["replay_data", "write_replay"]

#: Status labels shown in the page, by :class:`~safewing.filters.FilterStatus` code.
STATUS_LABELS = ("unconstrained", "constrained", "fallback", "infeasible", "recovery")

_DTYPES = {
    np.dtype("<f8"): "f8",
    np.dtype("<f4"): "f4",
    np.dtype("<f2"): "f2",
    np.dtype("i1"): "i1",
    np.dtype("u1"): "u1",
    np.dtype("<u2"): "u2",
    np.dtype("<u4"): "u4",
}


def _choose_stride(frames: int, count: int, stride: int | None, max_aircraft_frames: int) -> int:
    """The stride used: the one asked for (at most ``frames``: a larger one keeps the first and
    last frames, as ``frames`` does), or the smallest that fits ``max_aircraft_frames``."""
    if stride is not None:
        if not isinstance(stride, (int, np.integer)) or isinstance(stride, bool) or stride < 1:
            raise ParameterError(f"stride: expected an integer >= 1, got {stride!r}")
        return int(min(int(stride), max(frames, 1)))
    if not isinstance(max_aircraft_frames, int) or isinstance(max_aircraft_frames, bool) or max_aircraft_frames < 1:
        raise ParameterError(f"max_aircraft_frames: expected an integer >= 1, got {max_aircraft_frames!r}")
    return max(1, math.ceil(frames * max(count, 1) / max_aircraft_frames))


def _check_replay_arrays(result: SimResult) -> None:
    """Refuse replay-recorder arrays (``result.extras["replay.*"]``) that do not fit the run.

    A run folder is input: offsets must index its pairs, pair and loss indices its aircraft, so
    that the page never reads outside an array nor allocates what the file does not hold.
    """
    extras, count, recorded = result.extras, result.states.shape[1], len(result.times)

    def refuse(key: str, expected: str, got: object) -> NoReturn:
        raise ParameterError(f"replay.{key} (trajectory.npz): expected {expected}, got {got}")

    def array(key: str, kinds: str, shape: tuple) -> np.ndarray:
        value = np.asarray(extras[f"replay.{key}"]) if f"replay.{key}" in extras else None
        if value is None:
            refuse(key, "an array (the replay recorder writes it)", "none")
        if value.dtype.kind not in kinds:
            refuse(key, "integers" if kinds == "iu" else "numbers", f"dtype {value.dtype}")
        if value.ndim != len(shape) or any(
            want is not None and have != want for have, want in zip(value.shape, shape, strict=True)
        ):
            shown = ", ".join("M" if want is None else str(want) for want in shape)
            refuse(key, f"shape ({shown}{',' if len(shape) == 1 else ''})", f"shape {value.shape}")
        return value

    offsets = array("frame_offsets", "iu", (recorded,))
    pairs = array("pairs", "iu", (None, 2))
    rows = len(pairs)
    if offsets.size and (int(offsets[0]) != 0 or int(offsets[-1]) != rows or np.any(np.diff(offsets) < 0)):
        refuse(
            "frame_offsets",
            f"offsets rising from 0 to the {rows} recorded pairs",
            f"{int(offsets.min())}..{int(offsets.max())} (first {int(offsets[0])}, last {int(offsets[-1])})",
        )
    if rows and (int(pairs.min()) < 0 or int(pairs.max()) >= count):
        refuse("pairs", f"aircraft indices in [0, {count - 1}]", f"{int(pairs.min())}..{int(pairs.max())}")
    array("h", "iuf", (rows,))
    array("active", "iu", (rows,))
    losses = array("losses", "iuf", (None, 8))
    if len(losses):
        if not np.all(np.isfinite(losses)):
            refuse("losses", "finite numbers", "a non-finite value")
        if losses[:, [0, 1, 2]].min() < 0 or losses[:, [0, 1, 2]].max() > result.steps:
            refuse(
                "losses",
                f"steps in [0, {result.steps}]",
                f"{losses[:, [0, 1, 2]].min()!r}..{losses[:, [0, 1, 2]].max()!r}",
            )
        if losses[:, [3, 4]].min() < 0 or losses[:, [3, 4]].max() >= count:
            refuse(
                "losses",
                f"aircraft indices in [0, {count - 1}]",
                f"{losses[:, [3, 4]].min()!r}..{losses[:, [3, 4]].max()!r}",
            )
    array("closest", "iuf", (7,))
    if "replay.airborne" in extras:
        array("airborne", "biu", (recorded - 1, count))


def _frame_indices(frames: int, stride: int) -> np.ndarray:
    index = np.arange(0, frames, stride)
    if index[-1] != frames - 1:
        index = np.append(index, frames - 1)
    return index


def _bin_min(values: np.ndarray, times: np.ndarray, points: int) -> tuple[np.ndarray, np.ndarray]:
    """Minimum of ``values`` over at most ``points`` consecutive bins (NaN where all are non-finite)."""
    values = np.where(np.isfinite(values), values, np.nan)
    size = max(1, math.ceil(len(values) / points))
    pad = (-len(values)) % size
    padded = np.concatenate([values, np.full(pad, np.nan)]).reshape(-1, size)
    with np.errstate(all="ignore"):
        empty = np.all(np.isnan(padded), axis=1)
        low = np.where(empty, np.nan, np.nanmin(np.where(empty[:, None], 0.0, padded), axis=1))
    return times[::size][: len(low)], low


def _gather(offsets: np.ndarray, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Row indices of the chosen frames' slices of a CSR array, and the new offsets."""
    starts, ends = offsets[frames], offsets[frames + 1]
    lengths = ends - starts
    new_offsets = np.concatenate([[0], np.cumsum(lengths)]).astype(np.uint32)
    rows = np.repeat(starts - new_offsets[:-1], lengths) + np.arange(new_offsets[-1])
    return rows.astype(np.int64), new_offsets


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(first, last) index of every run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1).tolist(), (np.flatnonzero(edges == -1) - 1).tolist(), strict=True))


def _closest_pair(states: np.ndarray) -> tuple[int, int, float, float, float]:
    """Closest pair (3-D) of one recorded state: i, j, distance, midpoint x, y."""
    p = states[:, [0, 1, 3]]
    if len(p) < 2:
        return -1, -1, math.nan, math.nan, math.nan
    from scipy.spatial import cKDTree

    distance, index = cKDTree(p).query(p, k=2)
    first = int(np.argmin(distance[:, 1]))
    i, j = sorted((first, int(index[first, 1])))
    middle = 0.5 * (p[i] + p[j])
    return i, j, float(distance[first, 1]), float(middle[0]), float(middle[1])


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _events(result: SimResult, has_recorder: bool, max_events: int) -> dict[str, Any]:
    """Losses of separation (exact step intervals) and the closest approach, located on the map."""
    dt = result.scenario.sim.dt
    d_safe = result.scenario.barrier.d_safe
    separation = result.min_separation
    every = result.record_every
    recorded = len(result.times)
    losses_recorded = result.extras.get("replay.losses", np.empty((0, 8))) if has_recorder else np.empty((0, 8))

    def locate(step: int) -> dict[str, Any]:
        """The pair at ``step``: exact from the recorder when it has it, else the nearest recorded state."""
        if len(losses_recorded):
            hit = losses_recorded[(losses_recorded[:, 0] <= step) & (losses_recorded[:, 1] >= step)]
            if len(hit):
                row = hit[np.argmin(np.abs(hit[:, 2] - step) + hit[:, 5])]
                return {"i": int(row[3]), "j": int(row[4]), "x": float(row[6]), "y": float(row[7]), "exact": True}
        frame = min(int(round(step / every)), recorded - 1)
        i, j, _, x, y = _closest_pair(result.states[frame])
        return {"i": i, "j": j, "x": _finite(x), "y": _finite(y), "exact": False, "frame": frame}

    losses = []
    runs = _runs(separation < d_safe)
    for first, last in runs[:max_events]:
        step = first + int(np.argmin(separation[first : last + 1]))
        losses.append(
            {
                "start": first * dt,
                "end": last * dt,
                "time": step * dt,
                "step": step,
                "distance": float(separation[step]),
                **locate(step),
            }
        )
    closest = None
    if np.isfinite(separation).any():
        step = int(np.argmin(separation))
        distance = float(separation[step])
        where = None
        recorded_closest = result.extras.get("replay.closest") if has_recorder else None
        if recorded_closest is not None and np.isfinite(recorded_closest[3]):
            if int(recorded_closest[0]) == step and abs(recorded_closest[3] - distance) <= 1e-9 * max(1.0, distance):
                _, i, j, _, x, y, _ = recorded_closest.tolist()
                where = {"i": int(i), "j": int(j), "x": x, "y": y, "exact": True}
        if where is None:
            where = locate(step)
        closest = {"time": step * dt, "step": step, "distance": distance, **where}
    return {"losses": losses, "lossCount": len(runs), "closest": closest}


def replay_data(
    result: SimResult,
    *,
    stride: int | None = None,
    max_aircraft_frames: int = 500_000,
    chart_points: int = 4000,
    max_events: int = 500,
) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The page's data: JSON-ready metadata and the typed arrays.

    Parameters
    ----------
    result : SimResult
    stride : int, optional
        Keep every ``stride``-th recorded frame (and the final one). Default: 1 unless aircraft x
        frames exceeds ``max_aircraft_frames``.
    max_aircraft_frames : int
        Bound on aircraft x frames when ``stride`` is not given (about 25 bytes each).
    chart_points : int
        Bins of the every-step strip charts (minimum per bin).
    max_events : int
        Loss-of-separation intervals listed (all are counted).

    Returns
    -------
    meta : dict
        Scenario name and numbers, frame count, events, notes, array layout.
    arrays : dict of str to ndarray
        ``times`` (F,) f8; ``xy`` (F, N, 2) f4; ``z``, ``theta`` (F, N) f2; ``status`` (F, N) i1;
        ``u_nominal``, ``u_safe`` (F, N, 3) f2; ``goals`` (N, 2) f4; ``pair_offsets`` (F + 1,) u4;
        ``pairs`` (M, 2) u2 or u4; with the replay recorder ``h`` (M,) f2 and ``active`` (M,) u1;
        ``chart_t``, ``chart_separation``, ``chart_barrier`` (B,) f4; ``airborne`` (F, N) u1 when the
        recorder saw aircraft out of the airspace (they are not drawn).
    """
    scenario = result.scenario
    states = result.states
    recorded, count = states.shape[0], states.shape[1]
    step_count = result.steps
    every = result.record_every
    stride = _choose_stride(recorded, count, stride, max_aircraft_frames)
    frames = _frame_indices(recorded, stride)
    # The filter call each frame shows (status and commands are kept at the recorded steps; the
    # final state shows the last recorded call).
    command_frame = np.minimum(frames, recorded - 2) if recorded >= 2 else frames
    notes = []
    if stride > 1:
        notes.append(f"showing every {stride}th of the {recorded} recorded frames")

    has_recorder = "replay.frame_offsets" in result.extras
    if has_recorder:
        _check_replay_arrays(result)
    arrays: dict[str, np.ndarray] = {
        "times": result.times[frames].astype("<f8"),
        "xy": states[frames][:, :, :2].astype("<f4"),
        "z": states[frames][:, :, 3].astype("<f2"),
        "theta": (np.mod(states[frames][:, :, 2] + np.pi, 2 * np.pi) - np.pi).astype("<f2"),
        "status": result.status[command_frame].astype("i1"),  # statuses are kept at recorded steps
        "u_nominal": np.clip(result.u_nominal[command_frame], -65504, 65504).astype("<f2"),
        "u_safe": result.u_safe[command_frame].astype("<f2"),
        "goals": scenario.goals()[:, :2].astype("<f4"),
    }
    index_type = "<u2" if count <= 65536 else "<u4"
    usable = frames[frames < recorded - 1]  # the final state has no filter call
    if has_recorder:
        offsets = np.asarray(result.extras["replay.frame_offsets"], dtype=np.int64)
        rows, pair_offsets = _gather(offsets, usable)
        arrays["pairs"] = np.asarray(result.extras["replay.pairs"])[rows].astype(index_type)
        arrays["h"] = np.asarray(result.extras["replay.h"])[rows].astype("<f2")
        arrays["active"] = np.asarray(result.extras["replay.active"])[rows].astype("u1")
    else:
        sensed = np.asarray(result.sensed_pairs)
        offsets = np.searchsorted(sensed[:, 0], np.arange(recorded) * every).astype(np.int64)
        rows, pair_offsets = _gather(offsets, usable)
        arrays["pairs"] = sensed[rows, 1:].astype(index_type)
        notes.append(
            "recorded without the replay recorder (safewing run --replay adds it): sensed pairs are "
            "shown without h~ and without active rows"
        )
    if has_recorder and "replay.airborne" in result.extras:
        airborne = np.asarray(result.extras["replay.airborne"], dtype=bool)
        arrays["airborne"] = airborne[np.minimum(frames, len(airborne) - 1)].astype("u1")
    pair_offsets = np.concatenate([pair_offsets, np.full(len(frames) - len(usable), pair_offsets[-1])])
    arrays["pair_offsets"] = pair_offsets.astype("<u4")
    chart_t, chart_separation = _bin_min(result.min_separation, result.step_times, chart_points)
    _, chart_barrier = _bin_min(result.min_barrier, result.step_times[:-1], chart_points)
    arrays["chart_t"] = chart_t.astype("<f4")
    arrays["chart_separation"] = chart_separation.astype("<f4")
    arrays["chart_barrier"] = chart_barrier.astype("<f4")[: len(chart_t)]
    if len(arrays["chart_barrier"]) < len(chart_t):
        arrays["chart_barrier"] = np.append(arrays["chart_barrier"], np.float32(np.nan)).astype("<f4")

    h_scale = 1.0
    if has_recorder and len(arrays["h"]):
        positive = arrays["h"].astype(float)
        positive = positive[np.isfinite(positive) & (positive > 0)]
        if positive.size:
            h_scale = float(np.percentile(positive, 95))
    limits = scenario.vehicle
    xy = arrays["xy"].reshape(-1, 2)
    everything = np.concatenate([xy, arrays["goals"]]) if len(xy) else arrays["goals"]
    regions = [item.region for item in scenario.geofences]
    if regions:  # the view takes in the regions too (a run without geofences as before)
        everything = np.concatenate([everything, *(_region_extent(region) for region in regions)])
    separation = result.min_separation
    finite_barrier = result.min_barrier[np.isfinite(result.min_barrier)]
    meta = {
        "format": 1,
        "name": scenario.name,
        "seed": int(result.seed),
        "count": int(count),
        "frameCount": len(frames),
        "recordedFrames": int(recorded),
        "stride": int(stride),
        "frames": frames.tolist() if len(frames) <= 20000 else None,
        "dt": scenario.sim.dt,
        "steps": int(step_count),
        "recordEvery": int(every),
        "dSafe": scenario.barrier.d_safe,
        "sensingRange": _finite(scenario.sensing.range),
        "lower": limits.lower.tolist(),
        "upper": limits.upper.tolist(),
        "statusLabels": list(STATUS_LABELS),
        "statusCodes": [int(code) for code in FilterStatus],
        "hasRecorder": has_recorder,
        "hScale": h_scale,
        "bounds": [float(v) for v in (*everything.min(axis=0), *everything.max(axis=0))],
        "minSeparation": _finite(float(separation.min())) if len(separation) else None,
        "minBarrier": float(finite_barrier.min()) if finite_barrier.size else None,
        "events": _events(result, has_recorder, max_events),
        "notes": notes,
    }
    if regions:  # only with geofences: the page of every other run is as before
        meta["regions"] = [_region_meta(region) for region in regions]
    return meta, arrays


def _region_extent(region) -> np.ndarray:
    """Points whose bounding box holds a region's shape (none for altitude bounds only)."""
    if region.shape == "circle":
        (x, y), r = region.center, region.radius
        return np.array([[x - r, y - r], [x + r, y + r]], dtype="<f4")
    return np.asarray(region.vertices, dtype="<f4").reshape(-1, 2)


def _region_meta(region) -> dict[str, Any]:
    """A region for the page: kind, label (an untrusted string: the page draws it as text), the
    circle ``[x, y, r]`` or the polygon's vertices, m, and its altitude bounds."""
    item: dict[str, Any] = {
        "kind": region.kind,
        "label": region.label,
        "floor": region.floor,
        "ceiling": region.ceiling,
    }
    if region.shape == "circle":
        item["circle"] = [region.center[0], region.center[1], region.radius]
    elif region.shape == "polygon":
        item["polygon"] = [[float(x), float(y)] for x, y in region.vertices]
    return item


def _pack(arrays: dict[str, np.ndarray]) -> tuple[dict[str, Any], bytes]:
    layout: dict[str, Any] = {}
    chunks: list[bytes] = []
    offset = 0
    for name, array in arrays.items():
        array = np.ascontiguousarray(array)
        kind = _DTYPES.get(array.dtype.newbyteorder("<") if array.dtype.byteorder == ">" else array.dtype)
        if kind is None:
            raise ParameterError(f"replay array {name}: expected one of {sorted(_DTYPES.values())}, got {array.dtype}")
        data = array.astype(array.dtype.newbyteorder("<")).tobytes()
        layout[name] = {"type": kind, "offset": offset, "length": int(array.size), "shape": list(array.shape)}
        pad = (-len(data)) % 8
        chunks.append(data + b"\0" * pad)
        offset += len(data) + pad
    return layout, b"".join(chunks)


def _json_for_html(value: Any) -> str:
    """JSON safe inside a ``<script>`` element: ``<``, ``>`` and ``&`` as ``\\u003c`` etc."""
    text = json.dumps(value, allow_nan=False, ensure_ascii=True, separators=(",", ":"))
    return text.replace("<", "\\u003c").replace(">", "\\u003e").replace("&", "\\u0026")


def _asset(name: str) -> str:
    return resources.files(__package__).joinpath(name).read_text(encoding="utf-8")


def _hash(text: str) -> str:
    return "'sha256-" + base64.b64encode(hashlib.sha256(text.encode("utf-8")).digest()).decode("ascii") + "'"


def render_replay(result: SimResult, **options) -> str:
    """The page as text (see :func:`write_replay` for the options)."""
    meta, arrays = replay_data(result, **options)
    layout, blob = _pack(arrays)
    meta["arrays"] = layout
    meta["compressed"] = "deflate"
    script, style = _asset("page.js"), _asset("page.css")
    policy = (
        f"default-src 'none'; script-src {_hash(script)}; style-src {_hash(style)}; img-src data: blob:; "
        "connect-src 'none'; base-uri 'none'; form-action 'none'; object-src 'none'"
    )
    data = base64.b64encode(zlib.compress(blob, 6)).decode("ascii")
    values = {"POLICY": policy, "STYLE": style, "META": _json_for_html(meta), "DATA": data, "SCRIPT": script}
    # One pass: a value is never scanned again, so a name holding "@@DATA@@" stays text.
    page = re.sub(r"@@([A-Z]+)@@", lambda match: values[match.group(1)], _asset("page.html"))
    return page


def write_replay(
    result: SimResult,
    path: str | Path,
    *,
    stride: int | None = None,
    max_aircraft_frames: int = 500_000,
    chart_points: int = 4000,
) -> Path:
    """Write the self-contained HTML replay of a run; return its path.

    Parameters
    ----------
    result : SimResult
        A fresh result or a run folder's (:func:`safewing.runs.load_run`). With
        :class:`~safewing.replay.ReplayRecorder` among the run's recorders the page also shows
        ``h~`` and the active rows; without, the sensed pairs of the core arrays.
    path : path
        The ``.html`` file, written into a fresh hidden sibling that replaces it only when
        complete (an error or an interrupt leaves a previous file byte-identical, no partial file).
    stride, max_aircraft_frames, chart_points
        See :func:`replay_data`.
    """
    path = Path(path)
    text = render_replay(result, stride=stride, max_aircraft_frames=max_aircraft_frames, chart_points=chart_points)
    partial = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.partial")
    try:
        partial.write_text(text, encoding="utf-8")
        os.replace(partial, path)
    except BaseException:
        partial.unlink(missing_ok=True)
        raise
    return path
