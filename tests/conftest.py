"""Shared fixtures: the two shipped robots, their dynamics, and Pinocchio oracles."""

import numpy as np
import pytest

from diagrams.robot import make_orbital_plant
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
