"""The replay recorder and the page's data, without a browser."""

from __future__ import annotations

import base64
import hashlib
import json
import re
import zlib

import numpy as np
import pytest

import safewing as sw
from safewing.cli import main
from safewing.replay import ReplayRecorder, replay_data, write_replay
from safewing.replay.html import _json_for_html, render_replay
from safewing.replay.recorder import ROW_OF_FIRST, ROW_OF_SECOND, active_bits
from safewing.runs import load_run

from .replay_support import HOSTILE_NAME


def _run(name: str, *overrides: str, every: int = 10, **options) -> sw.SimResult:
    scenario = sw.load_scenario(name, list(overrides))
    return sw.simulate(scenario, record_every=every, recorders=[ReplayRecorder()], **options)


def test_active_bits_mark_exactly_the_tight_rows_of_the_decentralised_qp():
    scenario = sw.resolve(sw.load_scenario("circle-20", ["formation.radius=60", "filter.weights=identity"]))
    filt = sw.build_filter(scenario)
    states = scenario.initial_states()
    out = filt(states, np.tile([25.0, 0.2, 0.0], (len(states), 1)))
    bits = active_bits(out)
    rows = out.rows
    assert out.row_active.any() and not out.row_active.all()
    # Oracle: the KKT conditions. An active row is tight at the solution; a row with slack is inactive.
    slack = np.einsum("rk,rk->r", rows.A, out.u[rows.owner]) - rows.b
    first = rows.owner == out.pairs[rows.pair_index, 0]
    bit = np.where(first, ROW_OF_FIRST, ROW_OF_SECOND)
    shown = (bits[rows.pair_index] & bit) > 0
    solved = np.isin(rows.owner, np.flatnonzero(out.status <= 1))
    assert np.all(np.abs(slack[shown & solved]) < 1e-6)
    assert not np.any(shown & (slack > 1e-6))
    np.testing.assert_array_equal(shown, out.row_active)


def test_centralised_pair_rows_set_both_bits():
    result = _run("head-on", "sim.duration=12", "filter.mode=centralized", every=20)
    active = result.extras["replay.active"]
    assert set(np.unique(active).tolist()) <= {0, ROW_OF_FIRST | ROW_OF_SECOND} and active.any()


def test_the_recorder_changes_nothing_in_the_run():
    scenario = sw.load_scenario("circle-20", ["sim.duration=1", "formation.radius=120"])
    plain = sw.simulate(scenario, record_every=10)
    recorded = sw.simulate(scenario, record_every=10, recorders=[ReplayRecorder()])
    for name in sw.SimResult.ARRAYS:
        np.testing.assert_array_equal(getattr(plain, name), getattr(recorded, name))


def test_recorded_pairs_and_h_are_those_of_the_run():
    result = _run("circle-20", "sim.duration=1", "formation.radius=120", every=25)
    extras = result.extras
    offsets = extras["replay.frame_offsets"]
    assert len(offsets) == len(result.times)  # recorded steps + 1 (the final state has no pairs)
    pairs = np.column_stack([np.repeat(np.arange(len(offsets) - 1) * 25, np.diff(offsets)), extras["replay.pairs"]])
    np.testing.assert_array_equal(pairs, result.sensed_pairs)
    barrier = sw.scenarios.build.build_barrier(result.scenario)
    for frame in (0, 3, len(offsets) - 2):
        rows = slice(offsets[frame], offsets[frame + 1])
        i, j = extras["replay.pairs"][rows].astype(int).T
        h = barrier.value(result.states[frame, i], result.states[frame, j])
        np.testing.assert_allclose(extras["replay.h"][rows].astype(float), h, rtol=1e-3, atol=1e-2)


def test_losses_and_closest_approach_match_the_every_step_separation():
    result = _run("head-on", "sim.duration=12", "barrier.sensor_compatible=false", "sensing.range=30", every=20)
    separation, d_safe = result.min_separation, result.scenario.barrier.d_safe
    below = np.flatnonzero(separation < d_safe)
    losses = result.extras["replay.losses"]
    assert below.size and losses.shape == (1, 8) and result.stats["replay.loss_intervals"] == 1
    start, end, at, i, j, distance, x, y = losses[0]
    assert (start, end) == (below[0], below[-1]) and (i, j) == (0, 1)
    assert distance == separation.min() and at == np.argmin(separation)
    np.testing.assert_allclose([x, y], result.states[:, :, :2].mean(axis=1)[int(at) // 20], atol=20 * 0.005 * 25)
    closest = result.extras["replay.closest"]
    assert closest[0] == np.argmin(separation) and closest[3] == separation.min()


def test_an_unfiltered_run_has_no_sensed_pairs_and_events_come_from_the_states():
    scenario = sw.resolve(sw.load_scenario("head-on", ["sim.duration=12"]))
    result = sw.simulate(scenario, record_every=20, safety_filter=sw.Unfiltered(scenario.vehicle),
                         recorders=[ReplayRecorder()])  # fmt: skip
    assert np.isnan(result.extras["replay.closest"]).all()
    meta, _ = replay_data(result)
    closest = meta["events"]["closest"]
    assert closest["distance"] == result.min_separation.min() and not closest["exact"]
    assert {closest["i"], closest["j"]} == {0, 1} and meta["events"]["lossCount"] == 1


def test_page_data_is_the_trajectory_quantised():
    result = _run("circle-20", "sim.duration=1", "formation.radius=120", every=10)
    meta, arrays = replay_data(result)
    assert meta["frameCount"] == len(result.times) and meta["stride"] == 1
    np.testing.assert_array_equal(arrays["xy"], result.states[:, :, :2].astype(np.float32))
    theta = arrays["theta"].astype(float)
    np.testing.assert_allclose(np.cos(theta), np.cos(result.states[:, :, 2]), atol=2e-3)
    np.testing.assert_allclose(arrays["u_safe"][:-1].astype(float), result.u_safe, rtol=1e-3, atol=1e-4)
    np.testing.assert_array_equal(arrays["status"][:-1], result.status)  # statuses are kept at the recorded steps
    # The charts keep the minimum of every bin: the run's minimum is never lost.
    _, few = replay_data(result, chart_points=7)
    assert len(few["chart_separation"]) <= 7
    assert few["chart_separation"].min() == np.float32(result.min_separation.min())
    # Thinned: every 4th recorded frame and the final one.
    meta, thin = replay_data(result, stride=4)
    frames = list(range(0, len(result.times), 4))
    frames += [len(result.times) - 1] if frames[-1] != len(result.times) - 1 else []
    assert meta["frames"] == frames
    np.testing.assert_array_equal(thin["xy"], result.states[frames, :, :2].astype(np.float32))
    with pytest.raises(sw.ParameterError, match="stride"):
        replay_data(result, stride=0)


def test_json_in_the_page_cannot_close_its_script_element():
    value = {"name": HOSTILE_NAME + " & <!-- @@DATA@@"}
    text = _json_for_html(value)
    assert not set("<>&") & set(text)
    assert json.loads(text) == value


def test_policy_hashes_are_those_of_the_inline_script_and_style_and_nothing_is_remote():
    result = _run("head-on", "sim.duration=0.5", f"name={HOSTILE_NAME} @@SCRIPT@@", every=5)
    page = render_replay(result)
    assert render_replay(result) == page  # deterministic
    policy = re.search(r'http-equiv="Content-Security-Policy" content="([^"]+)"', page).group(1)
    script = re.findall(r"<script>(.*?)</script>", page, flags=re.S)
    style = re.findall(r"<style>(.*?)</style>", page, flags=re.S)
    assert len(script) == 1 and len(style) == 1
    for text, directive in ((script[0], "script-src"), (style[0], "style-src")):
        digest = base64.b64encode(hashlib.sha256(text.encode()).digest()).decode()
        assert f"{directive} 'sha256-{digest}'" in policy
    assert "default-src 'none'" in policy and "unsafe-inline" not in policy
    assert not re.search(r"https?://", page)
    meta = json.loads(re.search(r'id="safewing-meta">(.*?)</script>', page, flags=re.S).group(1))
    assert meta["name"] == f"{HOSTILE_NAME} @@SCRIPT@@"
    blob = zlib.decompress(base64.b64decode(re.search(r'id="safewing-data">(.*?)</script>', page).group(1)))
    spec = meta["arrays"]["xy"]
    xy = np.frombuffer(blob, dtype="<f4", count=spec["length"], offset=spec["offset"])
    np.testing.assert_array_equal(xy, result.states[:, :, :2].astype(np.float32).ravel())


def test_run_with_replay_writes_the_page_into_the_run_folder(tmp_path):
    out = tmp_path / "run"
    code = main(["run", "head-on", "--set", "sim.duration=1", "--out", str(out), "--quiet", "--no-plots", "--replay"])
    assert code == 0
    assert (out / "replay.html").stat().st_size > 1000
    result = load_run(out)
    assert "replay.h" in result.extras and result.extras["replay.h"].dtype == np.float16
    other = tmp_path / "again.html"
    write_replay(result, other)
    assert other.read_text() == (out / "replay.html").read_text()  # the folder's arrays give the same page


def test_aircraft_out_of_the_airspace_are_recorded_when_the_simulator_says_so():
    from types import SimpleNamespace

    from safewing.sim import RunInfo

    scenario = sw.resolve(sw.load_scenario("circle-20", ["formation.radius=120"]))
    filt = sw.build_filter(scenario)
    states = scenario.initial_states()
    u_hat = np.tile([20.0, 0.0, 0.0], (len(states), 1))
    recorder = ReplayRecorder()
    recorder.start(RunInfo(scenario, len(states), 4, scenario.sim.dt, 2, scenario.vehicle))
    out = filt(states, u_hat)
    for k in range(4):
        active = None if k < 2 else np.arange(len(states)) != 3  # aircraft 3 removed at step 2
        recorder.record(
            SimpleNamespace(k=k, t=k * scenario.sim.dt, states=states, u_hat=u_hat, result=out, active=active)
        )
    airborne = recorder.finish(states).arrays["airborne"]
    assert airborne.shape == (2, 20) and airborne[0].all() and not airborne[1, 3] and airborne[1].sum() == 19
    # Without the simulator's mask nothing is stored.
    plain = ReplayRecorder()
    plain.start(RunInfo(scenario, len(states), 2, scenario.sim.dt, 1, scenario.vehicle))
    plain.record(SimpleNamespace(k=0, t=0.0, states=states, u_hat=u_hat, result=out))
    assert "airborne" not in plain.finish(states).arrays
