"""Shared campaign fixtures: a small campaign of short pair encounters and its serial ledger."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from safewing.campaign.driver import run_campaign
from safewing.campaign.spec import spec_from_dict

from .campaign_helpers import SMALL_SPEC, comparable_rows


@pytest.fixture(scope="session")
def small_spec_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("spec") / "small.toml"
    path.write_text(SMALL_SPEC, encoding="utf-8")
    return path


@pytest.fixture(scope="session")
def small_spec():
    return spec_from_dict(tomllib.loads(SMALL_SPEC))


@pytest.fixture(scope="session")
def serial_campaign(tmp_path_factory, small_spec) -> Path:
    """The small campaign run serially: the reference ledger."""
    directory = tmp_path_factory.mktemp("serial") / "campaign"
    outcome = run_campaign(small_spec, directory, executor="serial")
    assert outcome.ran == outcome.total == 200 and outcome.failed == 0
    return directory


@pytest.fixture(scope="session")
def serial_rows(serial_campaign) -> list[tuple]:
    return comparable_rows(serial_campaign)
