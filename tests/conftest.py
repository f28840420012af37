"""Shared fixtures: the default robots and models."""

from __future__ import annotations

import pytest

import hydrus_pivot as hp


@pytest.fixture(scope="session")
def robot() -> hp.RobotParams:
    return hp.RobotParams.hydrus()


@pytest.fixture(scope="session")
def model(robot: hp.RobotParams) -> hp.RobotModel:
    return hp.RobotModel(robot)


@pytest.fixture(scope="session")
def bare_model() -> hp.RobotModel:
    return hp.RobotModel(hp.RobotParams.hydrus(end_effectors=False))
