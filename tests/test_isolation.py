"""Contact isolation (Sect. 5): accuracy, ambiguity between links, ill-conditioning."""

import numpy as np
import pytest
from pydrake.common.eigen_geometry import Quaternion
from pydrake.math import RotationMatrix
from pydrake.systems.framework import DiagramBuilder

from diagrams.build import simulate
from diagrams.isolation_study import LINKS, link_rotation_in_world, surface_contact
from diagrams.robot import add_orbital_plant
from diagrams.scenario import ContactConfig, ObserverConfig, Scenario, load_scenario
from observers import FreeFloatingDynamics, ObserverGains
from observers.contact_isolation import ContactLocator
from observers.dynamics import contact_map
from observers.geometry import entry_point

Q0_DEG = [0, 40, 0, 110, 0, 45, 0]
WINDOW, GAP = 0.4, 0.1  # each contact lasts 0.4 s (8 time constants at 20 1/s), 0.1 s apart


@pytest.fixture(scope="module")
def paper_geometry():
    builder = DiagramBuilder()
    plant, scene_graph, robot = add_orbital_plant(builder)
    return plant, scene_graph, robot, FreeFloatingDynamics(plant, robot)


@pytest.fixture(scope="module")
def sequential_contacts(paper_geometry):
    """Two contacts on every link 2-7, one after the other, ideal sensors and true velocity."""
    plant, scene_graph, robot, _ = paper_geometry
    rng = np.random.default_rng(4)
    contacts = []
    for k, link_name in enumerate([name for name in LINKS for _ in range(2)]):
        point, direction = surface_contact(rng, plant, scene_graph, plant.GetBodyByName(link_name))
        force = rng.uniform(5, 20) * (link_rotation_in_world(link_name, Q0_DEG) @ direction)
        start = 0.3 + k * (WINDOW + GAP)
        contacts.append(ContactConfig(link_name, point.tolist(), force.tolist(), [0, 0, 0], start, start + WINDOW))
    gains = ObserverGains(20, 20, 20)
    s = Scenario(duration=contacts[-1].end + 0.05, initial_joint_positions_deg=Q0_DEG, contacts=contacts,
                 observers=[ObserverConfig("cj", "centroid_joints", gains), ObserverConfig("bj", "base_joints", gains)])
    return simulate(s)


@pytest.mark.parametrize("observer, method", [("cj", "decoupled"), ("cj", "all_residuals"), ("bj", "all_residuals"),
                                              ("bj", "decoupled")])
def test_isolation_on_every_link_is_exact_without_noise(paper_geometry, sequential_contacts, method, observer):
    """Both methods on the centroid-joints observer, Sect. 5.1 on the base-joints one.

    Base-joints decoupled rows cannot place a contact on link 2: joint 1's
    axis passes through the base origin, so its torque repeats the z moment
    about the base, leaving 4 equations for the line's 5 parameters. Link 2
    then cannot be ruled out either whenever a wrench on it fits the
    residuals (here for the contacts on links 2 and 3): those come out
    ill_conditioned, never as a wrong point."""
    plant, scene_graph, robot, dyn = paper_geometry
    r = sequential_contacts
    locator = ContactLocator(plant, scene_graph, robot, {"cj": "centroid_joints", "bj": "base_joints"}[observer],
                             dynamics=dyn)
    q_index = [plant.GetPositionsFromArray(robot.instance, np.arange(plant.num_positions())).tolist().index(
        j.position_start()) for j in robot.joints]
    for c in r.scenario.contacts:
        i = np.searchsorted(r.t, c.end - 0.01)
        result = locator.isolate(r[f"{observer}_residuals"][i], r["robot_state"][i][q_index], method)
        if (observer, method) == ("bj", "decoupled") and c.body in ("link2", "link3"):
            assert result.status == "ill_conditioned", result
            assert "link2" in result.ill_conditioned_links and np.all(np.isnan(result.point_in_link))
            continue
        assert result.status == "isolated", (c.body, result)
        assert result.link_name == c.body
        assert np.linalg.norm(result.point_in_link - c.point) < 5e-3, (c.body, result.point_in_link, c.point)
        quat = r["robot_state"][i][:4]  # the force is compared in the world frame
        R = RotationMatrix(Quaternion(quat / np.linalg.norm(quat))).matrix()
        error = np.linalg.norm(R @ result.force_in_base - c.force) / np.linalg.norm(c.force)
        assert error < 0.02, (c.body, error)


def test_mismatch_picks_the_right_one_of_two_crossed_links(paper_geometry):
    """A line of action through link 2 and then link 4; the contact is on link 4."""
    plant, scene_graph, robot, dyn = paper_geometry
    q = np.radians(Q0_DEG)
    pose = {name: dyn.body_pose_in_base(q, plant.GetBodyByName(name)) for name in ("link2", "link4")}
    through = pose["link2"].multiply(np.array([0, 0, 0.65]))  # on link 2's axis, mid-length
    axis4, origin4 = pose["link4"].rotation().matrix()[:, 2], pose["link4"].translation()
    centre4 = origin4 + 0.65 * axis4
    towards = through - centre4
    normal = towards - (towards @ axis4) * axis4
    point_B = centre4 + 0.06 * normal / np.linalg.norm(normal)  # link 4's surface, facing link 2
    direction = (point_B - through) / np.linalg.norm(point_B - through)
    force = 12.0 * direction
    point_L = pose["link4"].inverse().multiply(point_B)
    for coordinates in ("centroid_joints", "base_joints"):
        locator = ContactLocator(plant, scene_graph, robot, coordinates, dynamics=dyn)
        residuals = contact_map(dyn, q, plant.GetBodyByName("link4"), point_L, coordinates) @ np.r_[force, 0, 0, 0]
        # The line does cross link 2 before link 4.
        R2, p2 = pose["link2"].rotation().matrix(), pose["link2"].translation()
        assert entry_point(R2.T @ (point_B - p2), R2.T @ direction, locator.shapes[1]) is not None
        for method in ("all_residuals", "decoupled"):
            result = locator.isolate(residuals, q, method)
            assert result.status == "isolated" and result.link_name == "link4", (coordinates, method, result)
            assert np.linalg.norm(result.point_in_link - point_L) < 1e-6


def test_rank_deficient_eq32_gives_ill_conditioned_not_a_point(paper_geometry):
    """Search configurations for a small singular value of eq. 32 for the true link."""
    plant, scene_graph, robot, dyn = paper_geometry
    locator = ContactLocator(plant, scene_graph, robot, "centroid_joints", dynamics=dyn)
    link = plant.GetBodyByName("link3")
    rng = np.random.default_rng(11)

    def rank5_ratio(q):  # sigma_5 / sigma_1 of eq. 32's matrix for link 3
        s = np.linalg.svd(contact_map(dyn, q, link, np.zeros(3), "centroid_joints")[3:], compute_uv=False)
        return s[4] / s[0]

    # Joint 2 at zero puts the axes of joints 1 and 3 on one line; search the rest at random, then locally.
    candidates = [np.r_[rng.uniform(-np.pi, np.pi), 0.0, rng.uniform(-np.pi, np.pi, 5)] for _ in range(100)]
    q = min(candidates, key=rank5_ratio)
    step = 0.3
    for k in range(600):
        trial = q + rng.normal(scale=step, size=7)
        trial[1] = 0.0
        if rank5_ratio(trial) < rank5_ratio(q):
            q = trial
        elif k % 50 == 49:
            step *= 0.6
    best = (rank5_ratio(q), q)
    ratio, q = best
    assert ratio < 1 / locator.max_condition  # the search found a rank-deficient configuration
    point, direction = surface_contact(np.random.default_rng(2), plant, scene_graph, link)
    R_BL = dyn.body_pose_in_base(q, link).rotation().matrix()
    residuals = contact_map(dyn, q, link, point, "centroid_joints") @ np.r_[10.0 * R_BL @ direction, 0, 0, 0]
    result = locator.isolate(residuals, q, "decoupled")
    assert result.status == "ill_conditioned", result
    assert "link3" in result.ill_conditioned_links
    assert np.all(np.isnan(result.point_in_link)) and result.link == -1


def test_paper_fig5_detects_isolates_and_estimates(tmp_path):
    """Sect. 6.4 with paper noise: correct link, point within the paper's 4 cm, detection within 50 ms."""
    from diagrams.outputs import compute_metrics

    m = compute_metrics(simulate(load_scenario("diagrams/scenarios/paper_fig5.yaml")))
    (detection,) = m["detection"]["contacts"]
    assert detection["delay_s"] is not None and detection["delay_s"] < 0.05
    assert m["detection"]["false_alarms"] == 0
    (iso,) = m["isolation"]["contacts"]
    assert iso["status"] == "isolated" and iso["correct_link"]
    assert iso["max_point_error_m"] < 0.04
    assert iso["force_error_relative"] < 0.05
