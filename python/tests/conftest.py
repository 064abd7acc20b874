"""Runs shared by the tests: one small HGB-DDPG run and one small H-DDPG run, made once."""

import pytest

import hgb

# A small run: 200 collection episodes, then 12 training episodes of 60 updates each.
SMALL = {"collect_episodes": 200, "episodes": 12, "iterations": 60, "seed": 11}


@pytest.fixture(scope="session")
def hgb_run(tmp_path_factory):
    return hgb.train("hgb", "oneline-mid", out=tmp_path_factory.mktemp("runs") / "hgb", **SMALL)


@pytest.fixture(scope="session")
def hddpg_run(tmp_path_factory):
    return hgb.train("hddpg", "empty-mid", out=tmp_path_factory.mktemp("runs") / "hddpg", **SMALL)
