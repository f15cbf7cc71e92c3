"""Shared fixtures: the two shipped robots, their dynamics, and Pinocchio oracles."""

import os

import numpy as np
import pytest
from hypothesis import settings

# The suite is repeatable: the property tests draw the same examples on every machine, so a
# CI result is the result of the code, not of the day's draw. HYPOTHESIS_PROFILE=explore
# draws new ones (run it when changing the scenario loader; a failure it finds becomes a test).
settings.register_profile("repeatable", derandomize=True, database=None)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repeatable"))

from diagrams.systems.robot import make_orbital_plant
from observers import FreeFloatingDynamics

from oracle import PinocchioRobot

ROBOTS = ("paper_robot", "three_link_robot")


@pytest.fixture(scope="session", params=ROBOTS)
def robot_model(request):
    """(name, plant, robot handles, FreeFloatingDynamics, Pinocchio oracle) per robot."""
    plant, robot = make_orbital_plant(request.param)
    return request.param, plant, robot, FreeFloatingDynamics(plant, robot), PinocchioRobot(request.param)


@pytest.fixture
def rng():
    return np.random.default_rng(20210101)
