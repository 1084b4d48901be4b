"""run_job_batch packs filtered and unfiltered jobs (sensor models, lag, intruders) and gives
the summaries of run_job, job by job."""

from __future__ import annotations

import dataclasses

import pytest

from safewing.campaign.jobs import Job, run_job, run_job_batch
from safewing.scenarios import load_scenario
from safewing.scenarios.build import resolve


def jobs():
    out = []
    settings = [
        ["sensing.position_noise_m=2.0"],
        ["sensing.dropout=0.2", "sensing.burst_s=0.1", "sensing.latency_s=0.02"],
        ["vehicle.autopilot_lag_s=0.2"],
        [],
    ]
    for n, setting in enumerate(settings):
        for seed in (1, 2):
            scenario = load_scenario("head-on", ["sim.duration=9", "sensing.range=350", *setting])
            if n == 3:  # an intruder: the first aircraft ignores the other
                scenario = resolve(scenario)
                first = dataclasses.replace(scenario.aircraft[0], cooperative=False)
                scenario = dataclasses.replace(scenario, aircraft=(first, *scenario.aircraft[1:]))
            for filtered in (True, False):
                out.append(Job(scenario, seed=seed, filtered=filtered, record_every=50))
    return out


def without_time(summary):
    return {key: value for key, value in summary.items() if key != "wall_time_s"}


@pytest.mark.slow  # long; CI's slow step runs it
def test_packed_batch_gives_the_summaries_of_single_jobs():
    batch = jobs()
    packed = run_job_batch(batch)
    assert len(packed) == len(batch)
    for job, summary in zip(batch, packed, strict=True):
        assert without_time(summary) == without_time(run_job(job))
    # The twins differ: the unfiltered ones come closer.
    for filtered, unfiltered in zip(packed[::2], packed[1::2], strict=True):
        assert unfiltered["min_separation_m"] < filtered["min_separation_m"]
