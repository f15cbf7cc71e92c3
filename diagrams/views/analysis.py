"""The truth of a run, from its logs: contact points and wrenches in any frame.

``analysis_plant(model)`` is one continuous plant of ``model`` per process
(``diagrams.systems.robot.shared_orbital_plant``), for computations on logged
states (never part of a simulated diagram). It is shared by threads: every
function here makes its own plant context.
"""

from __future__ import annotations

import numpy as np

from diagrams.config.resolve import robot_description

from diagrams.build import SimulationResult
from diagrams.systems.robot import shared_orbital_plant


def analysis_plant(model: str):
    """``(plant, robot)`` of ``model``, built once per process (``shared_orbital_plant``).

    Shared: make your own context (``plant.CreateDefaultContext()``), keep no scratch in it.
    """
    plant, _, robot = shared_orbital_plant(model)
    return plant, robot


def true_point_in_world(model: str, robot_state: np.ndarray, body: str, point) -> np.ndarray:
    """World position of ``point`` (body frame) of ``body`` at a logged robot state."""
    plant, robot = analysis_plant(model)
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, robot.instance, robot_state)
    frame = plant.GetBodyByName(body, robot.instance).body_frame()
    return plant.CalcPointsPositions(context, frame, np.asarray(point, float).reshape(3, 1),
                                     plant.world_frame()).ravel()


def true_wrench_in_frame(result: SimulationResult, frame: str = "end_effector") -> np.ndarray:
    """The logged true wrench (``true_wrench``, in W) expressed in ``frame``, per log sample.

    ``frame``: ``world``, ``base`` (B) or ``end_effector`` (the model's ee
    frame), at the true logged state: what an estimate's ``<name>_in_<frame>``
    signal is compared with. The moment keeps its reference point.
    """
    wrench = result["true_wrench"]
    if frame == "world":
        return wrench.copy()
    plant, robot = analysis_plant(robot_description(result.scenario))
    target = robot.ee_frame if frame == "end_effector" else robot.base.body_frame()
    context = plant.CreateDefaultContext()
    out = np.empty_like(wrench)
    for k, state in enumerate(result["robot_state"]):
        plant.SetPositionsAndVelocities(context, robot.instance, state)
        R = plant.CalcRelativeTransform(context, plant.world_frame(), target).rotation().matrix()
        out[k] = np.concatenate([R.T @ wrench[k, :3], R.T @ wrench[k, 3:]])
    return out


def true_wrench_about(result: SimulationResult, body: str, point) -> np.ndarray:
    """The true wrench in W per log sample, its moment about ``point`` (body frame) of ``body``.

    The sum over the scenario's contacts of ``[f_i; m_i + (p_i - p) x f_i]``
    (``contact_wrenches``, points at the logged state), plus the contact solver's wrench
    on the robot (``solver_wrench``) about the same point: what an estimate at that point
    must equal. At a prescribed contact's point it is ``true_wrench``.
    """
    contacts = result.scenario.contacts
    out = np.zeros((len(result.t), 6))
    solver = result.signals.get("solver_wrench")  # Drake's contact solver: [f; m about the W origin]
    if not contacts and solver is None:
        return out
    plant, robot = analysis_plant(robot_description(result.scenario))
    context = plant.CreateDefaultContext()
    states = result["robot_state"]

    def in_world(k, name, p):
        plant.SetPositionsAndVelocities(context, robot.instance, states[k])
        return plant.CalcPointsPositions(context, plant.GetBodyByName(name, robot.instance).body_frame(),
                                         np.asarray(p, float).reshape(3, 1), plant.world_frame()).ravel()

    if solver is not None:
        out[:, :3] += solver[:, :3]
        for k in np.flatnonzero(np.any(solver[:, :3] != 0, axis=1)):  # the moment about the point
            out[k, 3:] += solver[k, 3:] - np.cross(in_world(k, body, point), solver[k, :3])
    if not contacts:
        return out
    wrenches = result["contact_wrenches"].reshape(len(result.t), len(contacts), 6)

    for i, c in enumerate(contacts):
        f, m = wrenches[:, i, :3], wrenches[:, i, 3:]
        out[:, :3] += f
        out[:, 3:] += m
        if c.body == body and np.array_equal(c.point, point):
            continue  # the estimate's own point: no lever
        for k in np.flatnonzero(np.any(f != 0, axis=1)):
            out[k, 3:] += np.cross(in_world(k, c.body, c.point) - in_world(k, body, point), f[k])
    return out
