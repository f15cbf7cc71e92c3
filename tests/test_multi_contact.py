"""Several contacts: isolation with known contacts, forces at known points, the isolator's change test."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from diagrams.build import simulate
from diagrams.config.loading import load_scenario
from diagrams.config.scenario import ScenarioError
from messages import assert_names_field
from diagrams.systems.robot import add_orbital_plant
from diagrams.views.outputs import isolation_metrics
from observers import FreeFloatingDynamics
from observers.contacts.isolation import ContactLocator, KnownContact
from observers.contacts.isolator import CONTACT, CONTACT_SIZE
from observers.dynamics import contact_map

Q0_DEG = [0, 40, 0, 110, 0, 45, 0]
TINY = 1e-4  # N m: a noise level at which only geometry can make two contact sets fit alike


@pytest.fixture(scope="module")
def locator():
    builder = DiagramBuilder()
    plant, scene_graph, robot = add_orbital_plant(builder)
    builder.Build()
    return ContactLocator(plant, scene_graph, robot, "centroid_joints", dynamics=FreeFloatingDynamics(plant, robot))


def pushing_contact(locator, q, body, rng):
    """An exposed grid point of ``body``, a 5-20 N force pushing into it within 60 deg of the
    inward normal (in B), and its noiseless residuals."""
    surface = locator.surfaces[body]
    k = rng.choice(np.flatnonzero(locator.exposed(body, surface.points, q)))
    point, normal = surface.points[k], surface.normals[k]
    R = locator.dynamics.body_pose_in_base(q, locator.bodies[body]).rotation().matrix()
    side = rng.normal(size=3)
    side -= (side @ normal) * normal
    tilt = rng.uniform(0, np.radians(60))
    force = rng.uniform(5, 20) * (R @ (-np.cos(tilt) * normal + np.sin(tilt) * side / np.linalg.norm(side)))
    residuals = contact_map(locator.dynamics, q, locator.bodies[body], point, locator.coordinates) @ np.r_[force, 0, 0, 0]
    return point, force, residuals


def test_decoupled_rows_hold_one_known_contact(locator):
    """10 decoupled rows: a known contact takes 3 (its force), a new one 5; a second known one would
    leave the new contact underdetermined, and is refused with the count in the message."""
    assert locator.m == 10 and locator.max_known_contacts() == 1
    q = np.radians(Q0_DEG)
    residuals = np.zeros(6 + 7)
    known = (KnownContact(4, np.zeros(3)),) * 2
    with pytest.raises(ValueError, match="at most 1 known contacts"):
        locator.isolate(residuals, q, known=known)
    with pytest.raises(ValueError, match="method 'surface_fit'"):
        locator.isolate(residuals, q, method="decoupled", known=known[:1])
    with pytest.raises(ValueError, match="body index in"):
        locator.contact_forces(residuals, q, [KnownContact(99, np.zeros(3))])


def test_noiseless_second_contact_with_the_first_known(locator):
    """Pairs of exposed points on distinct bodies, at q0 and a configuration 20 deg away per joint,
    the first contact known (its point, not its force): the second is isolated on its body within
    1 mm, or within its reported point sigma, or comes back ambiguous with its body among the
    candidates. Never isolated on a wrong body. The forces of both, fitted jointly at the true
    points, are the true ones (the oracle of ``contact_forces``)."""
    rng = np.random.default_rng(11)
    covariance = TINY ** 2 * np.eye(locator.m)
    statuses = {"isolated": 0, "ambiguous": 0, "no_fit": 0}
    precise = 0
    for q in (np.radians(Q0_DEG), np.radians(Q0_DEG) + rng.normal(0, np.radians(20), 7)):
        for _ in range(20):
            first, second = rng.choice(len(locator.bodies), 2, replace=False)
            p1, f1, r1 = pushing_contact(locator, q, first, rng)
            p2, f2, r2 = pushing_contact(locator, q, second, rng)
            result = locator.isolate(r1 + r2, q, covariance, known=(KnownContact(int(first), p1),))
            statuses[result.status] += 1
            if result.status == "isolated":
                assert result.body == second, (first, second, result.body, result.margin)
                error = np.linalg.norm(result.point_in_body - p2)
                assert error < 1e-3 or error <= result.point_sigma_m * (1 + 1e-9), (first, second, error, result.point_sigma_m)
                precise += error < 1e-3
            elif result.status == "ambiguous":
                assert second in [c.body for c in result.ambiguous]
            fit = locator.contact_forces(r1 + r2, q, [KnownContact(int(first), p1), KnownContact(int(second), p2)],
                                         covariance)
            assert fit.rank == 6 and fit.dof == locator.m - 6
            np.testing.assert_allclose(fit.forces_in_base, [f1, f2], atol=1e-6 * max(1, np.abs(f1).max()))
            assert fit.chi2 < 1e-6
    assert statuses["no_fit"] == 0, statuses
    # Most pairs are identifiable: a known first contact leaves 7 rows for the second's 5 unknowns.
    assert statuses["isolated"] >= 30 and precise >= 25, (statuses, precise)


def test_contact_forces_covariance_is_the_noise_of_the_fit(locator):
    """``contact_forces``' covariance is what its forces scatter by over noise draws (the
    weighted least squares' ``(A' S^-1 A)^-1``), and the force significance of a contact with
    no force is chi-square with 3 dof (mean 3)."""
    rng = np.random.default_rng(2)
    q = np.radians(Q0_DEG)
    p1, f1, r1 = pushing_contact(locator, q, 4, rng)
    p2, _, _ = pushing_contact(locator, q, 7, rng)
    contacts = [KnownContact(4, p1), KnownContact(7, p2)]
    L = np.diag(rng.uniform(0.05, 0.5, locator.m))
    covariance = L @ L.T
    draws = [locator.contact_forces(r1 + np.r_[np.zeros(3), L @ rng.normal(size=locator.m)], q, contacts, covariance)
             for _ in range(3000)]
    forces = np.array([d.forces_in_base.ravel() for d in draws])
    C = draws[0].covariance
    np.testing.assert_allclose(np.mean(forces, axis=0), np.r_[f1, 0, 0, 0], atol=4 * np.sqrt(np.diag(C) / 3000).max())
    np.testing.assert_allclose(np.cov(forces.T), C, rtol=0.1, atol=0.1 * np.abs(C).max())
    significance = np.array([d.significance(1) for d in draws])
    assert abs(np.mean(significance) - 3.0) < 0.2, np.mean(significance)
    # What the forces leave unexplained: chi-square with the rows less the 6 forces.
    assert abs(np.mean([d.chi2 for d in draws]) - (locator.m - 6)) < 0.3


@pytest.fixture(scope="module")
def two_contacts():
    scenario = load_scenario("diagrams/scenarios/two_sustained_contacts.yaml")
    result = simulate(scenario)
    return scenario, result, isolation_metrics(result)


@pytest.mark.slow
def test_two_contacts_in_sequence_both_isolated_with_paper_noise(two_contacts):
    """``two_sustained_contacts.yaml`` (paper noise): a push on link 4, then one on the wrist while
    the first holds. The change test takes up the second within 0.15 s of its start (and not
    before), each contact is isolated on its own body with its point within three reported
    sigmas, the jointly fitted forces are within 5 % of the truth, and nothing else is reported."""
    scenario, result, metrics = two_contacts
    first, second = metrics["contacts"]
    assert metrics["count_true"] == 2 and metrics["count_reported"] == 2 and metrics["extra_isolated"] == 0
    for entry, truth in ((first, scenario.contacts[0]), (second, scenario.contacts[1])):
        assert entry["status"] == "isolated" and entry["correct_body"], entry
        assert entry["identifiable"]
        assert entry["point_error_m"] <= 3 * entry["point_sigma_m"], entry
        assert entry["force_error_relative"] < 0.05, entry
        assert entry["own_force_error_relative"] < 0.05, entry
        assert truth.start <= entry["detected_s"] < truth.start + 0.15
    # Both end when the detector's flag falls, after the forces are released at 5.0 s.
    rows = result["isolator_contacts"][-1].reshape(-1, CONTACT_SIZE + len(result.locator.body_names))
    ends = rows[:2, CONTACT["end"][0]]
    assert np.all((ends > 5.0) & (ends < 5.3)), ends
    assert result["isolator_contact_count"][-1, 0] == 2


@pytest.mark.slow
def test_listed_contacts_carry_their_point_covariance(two_contacts):
    """Each isolated contact of the list carries its point's covariance in the body frame
    (``point_covariance``: xx, xy, xz, yy, yz, zz): symmetric positive semi-definite, its largest
    standard deviation the contact's ``point_sigma``, and the true point's error within 3 of its
    standard deviations along each principal direction it spans."""
    scenario, result, _ = two_contacts
    from observers.contacts.isolation import STATUS

    rows = result["isolator_contacts"][-1].reshape(-1, CONTACT_SIZE + len(result.locator.body_names))
    for row, truth in zip(rows[:2], scenario.contacts):
        assert row[CONTACT["status"][0]] == STATUS["isolated"]
        C = np.zeros((3, 3))
        C[np.triu_indices(3)] = row[slice(*CONTACT["point_covariance"])]
        C = C + np.triu(C, 1).T
        w, V = np.linalg.eigh(C)
        assert w[0] > -1e-12 * w[-1] and np.isclose(np.sqrt(w[-1]), row[CONTACT["point_sigma"][0]])
        index, R_LB, p_LB = result.locator.isolation_body(truth.body)
        error = row[slice(*CONTACT["point_in_body"])] - (R_LB @ np.asarray(truth.point) + p_LB)
        spanned = w > 1e-6 * w[-1]
        assert np.all(np.abs(V[:, spanned].T @ error) <= 3 * np.sqrt(w[spanned])), (V.T @ error, np.sqrt(w))


@pytest.mark.slow
def test_one_contact_held_isolator_lists_one(two_contacts):
    """The same robot and noise with only the first push, held for 2.5 s (about 16 change-test
    blocks after its answer): the change test raises no new contact (its design false-alarm
    probability is 1e-4 a block), and the one contact's answer is the one-contact isolator's
    (``max_contacts: 1``) to the bit."""
    scenario = load_scenario("diagrams/scenarios/two_sustained_contacts.yaml")
    scenario.contacts = scenario.contacts[:1]
    several = simulate(scenario)
    metrics = isolation_metrics(several)
    assert metrics["count_reported"] == 1 and metrics["extra_isolated"] == 0
    scenario.isolator.max_contacts = 1
    one = simulate(scenario)
    for name in ("status", "body", "point_in_body", "force_in_world", "margin", "point_sigma"):
        np.testing.assert_array_equal(several[f"isolator_{name}"], one[f"isolator_{name}"])


def test_isolator_max_contacts_is_checked():
    base = open("diagrams/scenarios/two_sustained_contacts.yaml").read()
    for change, field, allowed in [
            ("{max_contacts: -1}", "isolator.max_contacts", [">= 0"]),
            ("{max_contacts: 2, method: decoupled}", "isolator.max_contacts", ["surface_fit"]),
            ("{max_contacts: 4}", "isolator.max_contacts", ["at most 3"]),  # the 13 rows of a 7-joint arm
            ("{change_false_alarm: 0}", "isolator.change_false_alarm", ["(0, 1)"])]:
        with pytest.raises(ScenarioError) as refused:
            load_scenario(data=base.replace("isolator: {}", f"isolator: {change}"))
        assert_names_field(refused.value, field, allowed)


def test_contact_forces_node_is_checked():
    """A ``contact_forces`` estimate names its observer, its residual rows, at most a third of
    them in points, and bodies the robot has: each refused naming the field and what is allowed."""
    base = open("diagrams/scenarios/two_sustained_contacts.yaml").read()
    node = "  - name: known_points\n    observer: centroid_joints\n"
    point = "{body: link4, point: [0, 0, 0.6]}"
    for change, field, allowed in [
            ("  - name: known_points\n    observer: nobody\n", "contact_forces[0].observer", ["centroid_joints"]),
            (node + "    residuals: some\n", "contact_forces[0].residuals", ["all", "decoupled"]),
            (node + f"    contacts: [{', '.join([point] * 4)}]\n", "contact_forces[0].contacts", ["between 1 and 3"]),
            (node + "    contacts: [{body: arm9, point: [0, 0, 0]}]\n", "contact_forces[0].contacts[0].body", ["link4"]),
            (node + "    contacts: [{body: link4, point: [0, 0]}]\n", "contact_forces[0].contacts[0].point", [])]:
        data = base.split("contact_forces:\n")[0] + "contact_forces:\n" + change + "detector:" + \
            base.split("\ndetector:")[1]
        with pytest.raises(ScenarioError) as refused:
            load_scenario(data=data)
        assert_names_field(refused.value, field, allowed)


@pytest.mark.slow
def test_change_test_false_alarms_on_a_held_contact():
    """One push held for 20 s (paper noise): about 130 change-test blocks after its first answer,
    each a false alarm with probability ``change_false_alarm`` (1e-4) by design, so none is
    expected (0.013). A noise model too small by half would raise about five (the chi-square
    with 7 dof past its 1 - 1e-4 quantile, 29.9, at twice its size: probability 0.036 a block);
    at most one is allowed. The list holds the one contact."""
    scenario = load_scenario("diagrams/scenarios/two_sustained_contacts.yaml")
    scenario.contacts = scenario.contacts[:1]
    scenario.contacts[0].end = 22.5
    scenario.duration = 23.0
    result = simulate(scenario)
    blocks, alarms = result["isolator_change_test_counts"][-1]
    assert blocks >= 120 and alarms <= 1, (blocks, alarms)
    metrics = isolation_metrics(result)
    assert metrics["count_reported"] == 1 and metrics["contacts"][0]["correct_body"]


@pytest.mark.slow
def test_false_changes_are_taken_back_and_the_real_second_contact_is_still_found():
    """``two_sustained_contacts.yaml`` with the change test's false-alarm probability raised to 0.2 a
    block: the first push raises false changes, each taken back once the held contact explains its
    window, and the list stays right through them: the first contact keeps its answer (its window
    goes on, the one taken back being data it explains), the wrist push is still found as a new
    contact, and each is isolated on its own body. Before, a taken-back change restarted the
    first contact's window (answered again from a few samples, then fitted to both pushes) and
    left the first contact's pre-change answer to a later change's restore."""
    scenario = load_scenario("diagrams/scenarios/two_sustained_contacts.yaml")
    scenario.isolator.change_false_alarm = 0.2
    result = simulate(scenario)
    blocks, alarms = result["isolator_change_test_counts"][-1]
    assert alarms >= 2, (blocks, alarms)  # false changes did happen
    metrics = isolation_metrics(result)
    assert metrics["count_reported"] == 2 and metrics["extra_isolated"] == 0, metrics
    for entry, truth in zip(metrics["contacts"], scenario.contacts):
        assert entry["status"] == "isolated" and entry["correct_body"], entry
        assert entry["point_error_m"] <= 3 * entry["point_sigma_m"], entry


def test_noiseless_third_contact_with_two_known_on_all_rows(locator):
    """Triples of exposed points on distinct bodies at q0, the first two known: 3 + 3 + 5 = 11
    unknowns, more than the 10 decoupled rows, so the fit takes all 13 (``rows="all"``). The
    third is isolated on its body within 1 mm or within its point sigma, or ambiguous with its
    body listed; never isolated on a wrong body, never no_fit. Measured over 40 triples: 25
    isolated, 15 ambiguous."""
    rng = np.random.default_rng(0)
    q = np.radians(Q0_DEG)
    covariance = TINY ** 2 * np.eye(locator.rows_count("all"))
    assert locator.max_known_contacts("all") == 2
    statuses = {"isolated": 0, "ambiguous": 0, "no_fit": 0}
    for _ in range(16):
        bodies = rng.choice(len(locator.bodies), 3, replace=False)
        contacts = [pushing_contact(locator, q, int(b), rng) for b in bodies]
        residuals = sum(c[2] for c in contacts)
        known = tuple(KnownContact(int(b), c[0]) for b, c in zip(bodies[:2], contacts[:2]))
        result = locator.isolate(residuals, q, covariance, known=known, rows="all")
        statuses[result.status] += 1
        if result.status == "isolated":
            assert result.body == bodies[2]
            error = np.linalg.norm(result.point_in_body - contacts[2][0])
            assert error < 1e-3 or error <= result.point_sigma_m * (1 + 1e-9), (error, result.point_sigma_m)
        elif result.status == "ambiguous":
            assert bodies[2] in [c.body for c in result.ambiguous]
    assert statuses["no_fit"] == 0 and statuses["isolated"] >= 8, statuses


@pytest.mark.slow
def test_noiseless_two_contacts_at_once(locator):
    """Pairs of exposed points on distinct bodies at q0, both unknown (``isolate_pair``, all 13
    rows for 10 unknowns): the pair is isolated on the true bodies, both points within 1 mm or
    within their sigmas, or ambiguous with the true pair listed; never isolated on another pair.
    The pair search is local, and checks its best pairs by holding each contact and isolating
    the other: over 180 pairs (seeds 0-17) it missed the true pair 3 times, each answered
    ambiguous without it (before that check, 7 of the first 90 missed, two of them isolated on a
    wrong pair with margins of 9 and 16). At 1.7 % a miss, 2 or more in 10 pairs has a
    probability of 1.2 %, so 1 is allowed here."""
    rng = np.random.default_rng(5)
    q = np.radians(Q0_DEG)
    covariance = TINY ** 2 * np.eye(locator.rows_count("all"))
    misses, isolated = 0, 0
    for _ in range(10):
        bodies = sorted(int(b) for b in rng.choice(len(locator.bodies), 2, replace=False))
        contacts = [pushing_contact(locator, q, b, rng) for b in bodies]
        result = locator.isolate_pair(contacts[0][2] + contacts[1][2], q, covariance)
        found = sorted(c.body for c in result.contacts)
        if result.status == "isolated" and found == bodies:
            isolated += 1
            by_body = {c.body: c for c in result.contacts}
            for b, (point, force, _) in zip(bodies, contacts):
                error = np.linalg.norm(by_body[b].point_in_body - point)
                assert error < 1e-3 or error <= by_body[b].point_sigma_m * (1 + 1e-9), (error, by_body[b].point_sigma_m)
        elif result.status == "ambiguous" and bodies in [sorted((p[1].body, p[2].body)) for p in result.ambiguous]:
            pass
        else:
            assert result.status != "isolated", (bodies, found, result.margin)
            misses += 1
    assert misses <= 1 and isolated >= 3, (misses, isolated)


def _contact_force_errors(scenario, result):
    """Per true contact, the relative error of the scenario's ``known_points`` estimate
    (``contact_forces``: ``ContactForcesEstimator`` at the true points, the decoupled
    centroid-joints rows, wired from the YAML) against the contact's force, at every log sample
    it acts, and the sample times."""
    (node,) = scenario.contact_forces
    assert [(c.body, c.point) for c in node.contacts] == [(c.body, c.point) for c in scenario.contacts]
    assert np.all(result[f"{node.name}_valid"] == 1.0)
    t, forces = result.t, result[node.name].reshape(len(result.t), -1, 3)
    errors = np.array([[np.linalg.norm(f - np.asarray(c.force)) / np.linalg.norm(c.force) if c.start <= t[k] < c.end
                        else np.nan for f, c in zip(forces[k], scenario.contacts)] for k in range(len(t))])
    return t, errors


@pytest.mark.slow
@pytest.mark.parametrize("sensors", ["ideal", "paper"])
def test_contact_forces_at_known_points(sensors, two_contacts):
    """``two_sustained_contacts.yaml``: the two forces at their known points, from the stacked maps
    of the decoupled centroid-joints rows. Noiseless, each force within 1 % of the truth from 6/K
    (0.3 s) after the last change of the contact set on (measured: at most 0.23 % and 0.43 %);
    with paper noise, within 10 % RMS over the same settled samples (measured: 5.0 % and 5.5 %)."""
    import dataclasses

    from diagrams.systems.sensors import SENSOR_PRESETS

    scenario = two_contacts[0]
    if sensors == "ideal":
        scenario = dataclasses.replace(scenario, sensors="ideal", base_velocity="truth", attitude="truth",
                                       sensor_parameters=SENSOR_PRESETS["ideal"]())
        result = simulate(scenario)
    else:
        result = two_contacts[1]
    t, errors = _contact_force_errors(scenario, result)
    changes = np.array(sorted({x for c in scenario.contacts for x in (c.start, c.end)}))
    last_change = np.array([changes[changes <= x].max(initial=-np.inf) for x in t])
    for j, c in enumerate(scenario.contacts):
        e = errors[(t - last_change >= 0.3) & (t >= c.start) & (t < c.end), j]
        assert len(e) > 100
        if sensors == "ideal":
            assert np.max(e) < 0.01, (j, np.max(e))
        else:
            assert np.sqrt(np.mean(e ** 2)) < 0.10, (j, np.sqrt(np.mean(e ** 2)))


def test_an_isolated_force_that_the_force_rows_contradict_is_demoted_to_ambiguous(locator):
    """The first three residual rows are the external force itself: an isolated answer whose force
    differs from their window mean beyond the fit quantile of a chi-square with 3 dof (in their
    calibrated noise over the window, plus the rows' own magnitude per axis) becomes ambiguous,
    with its body listed; within it, it stands. A force ten times the measured one is demoted, one
    and a half times it is not."""
    from observers.contacts.isolation import Candidate, IsolationResult
    from observers.contacts.isolator import FORCE_ROWS_RELATIVE, ContactIsolator
    from observers.contacts.residual_noise import chi2_quantile

    isolator = ContactIsolator(locator, sample_period=0.005, residual_gain=20.0)
    context = isolator.CreateDefaultContext()
    state = context.get_mutable_discrete_state()
    M = 6 + locator.dynamics.n
    S = np.diag(np.r_[np.full(3, 0.04), np.full(M - 3, 1e-4)])  # per-sample noise; the force rows' sigma 0.2 N
    state.get_mutable_vector(isolator._noise_all).SetFromVector(S.ravel())
    count = 100
    mean = np.zeros(M)
    mean[:3] = [3.0, -1.0, 2.0]
    C = isolator._window_covariance(state, count, mean, S, "all")[:3, :3] + \
        (FORCE_ROWS_RELATIVE * np.linalg.norm(mean[:3])) ** 2 * np.eye(3)
    limit = chi2_quantile(locator.fit_quantile, 3)
    u = np.array([1.0, 0.0, 0.0])
    step = np.sqrt(limit / (u @ np.linalg.solve(C, u)))  # the force difference along x at the limit

    def answer(force):
        best = Candidate(4, "link4", np.zeros(3), np.zeros(3), np.asarray(force), 2.0, 0.01)
        other = Candidate(2, "link2", np.zeros(3), np.zeros(3), np.zeros(3), 40.0, 0.01)
        return IsolationResult("isolated", body=4, body_name="link4", point_in_body=np.zeros(3),
                               point_in_base=np.zeros(3), force_in_base=np.asarray(force), chi2=2.0, margin=6.2,
                               point_sigma_m=0.01, candidates=(best, other))

    kept = isolator._force_plausible(state, answer(mean[:3] + 0.99 * step * u), count, mean)
    assert kept.status == "isolated" and kept.body == 4
    demoted = isolator._force_plausible(state, answer(mean[:3] + 1.01 * step * u), count, mean)
    assert demoted.status == "ambiguous" and [c.body for c in demoted.ambiguous] == [4]
    assert not np.isfinite(demoted.point_in_body).any()
    assert isolator._force_plausible(state, answer(10 * mean[:3]), count, mean).status == "ambiguous"
    assert isolator._force_plausible(state, answer(1.5 * mean[:3]), count, mean).status == "isolated"
    # Not calibrated yet (the force rows' noise unknown): the answer stands.
    state.get_mutable_vector(isolator._noise_all).SetFromVector(np.full(M * M, np.nan))
    assert isolator._force_plausible(state, answer(mean[:3] + 100 * u), count, mean).status == "isolated"


def impacts_scenario(sensors: str, gap: float):
    """``bounce_two_impacts.yaml`` (two 40 ms half-sine impacts, on link 4 and then on the wrist),
    the second ``gap`` s after the first ends; ``ideal`` sensors or the file's paper ones."""
    import dataclasses

    s = load_scenario("diagrams/scenarios/bounce_two_impacts.yaml")
    first, second = s.contacts
    assert (first.start, first.end, second.start - first.end) == (2.5, 2.54, pytest.approx(0.1))
    changes = dict(contacts=[first, dataclasses.replace(second, start=first.end + gap, end=first.end + gap + 0.04)])
    if sensors == "ideal":
        changes |= dict(sensors="ideal", sensor_parameters=None, base_velocity="truth", attitude="truth")
    return dataclasses.replace(s, **changes)


@pytest.mark.parametrize("gap", [0.1, 0.3])
def test_noiseless_impacts_in_sequence_are_two_events_each_isolated_on_its_own_impulse(gap):
    """A bounce: an impact on link 4, then one on the wrist 0.1 s (two blocks of the running
    impulse) or 0.3 s later, while the residuals of the first still decay. Each is its own event
    of the isolator's list, isolated on its body within 2 mm from its own impulse; nothing else
    is listed."""
    result = simulate(impacts_scenario("ideal", gap))
    metrics = isolation_metrics(result)
    assert metrics["count_reported"] == 2 and metrics["extra_isolated"] == 0, metrics
    for entry in metrics["contacts"]:
        assert entry["status"] == "isolated" and entry["correct_body"], entry
        assert entry["point_error_m"] < 2e-3, entry


def test_shipped_bounce_with_paper_noise_is_two_events_never_one_answer_fitted_to_both():
    """``bounce_two_impacts.yaml`` as shipped (paper noise): two contacts listed, each isolated on
    its own body with its point within three reported sigmas, or ambiguous with its body among
    the candidates; no answer on a body neither impact touched."""
    result = simulate(load_scenario("diagrams/scenarios/bounce_two_impacts.yaml"))
    metrics = isolation_metrics(result)
    assert metrics["count_reported"] == 2 and metrics["extra_isolated"] == 0, metrics
    for entry in metrics["contacts"]:
        assert not entry["wrong_isolated"], entry
        assert entry["correct_body"] or entry["true_body_in_candidates"], entry
        if entry["correct_body"]:
            assert entry["point_error_m"] <= 3 * entry["point_sigma_m"], entry


def two_hits_scenario(sensors: str, gap: float, body: str = "link4"):
    """``impacts_scenario`` with the second impact on ``body``: on link 4 it is at [0.06, 0, 0.55]
    of the link (15 cm from the first), pushing into the cylinder (a force in the link's frame
    rotated to the world at the scenario's joint angles)."""
    import dataclasses

    from diagrams.campaigns.surface_contacts import body_rotation_in_world

    s = impacts_scenario(sensors, gap)
    first, second = s.contacts
    if body == "link4":
        f_B = np.array([-0.9, 0.25, 0.35])
        f_W = body_rotation_in_world("link4", s.initial_joint_positions_deg) @ (37.0 * f_B / np.linalg.norm(f_B))
        second = dataclasses.replace(second, body="link4", point=[0.06, 0.0, 0.55], force=list(f_W))
    return dataclasses.replace(s, contacts=[first, second])


@pytest.mark.slow
def test_two_hits_on_one_body_within_one_burst_widen_the_point_sigma_to_both():
    """Two 40 ms impacts on link 4, 15 cm apart, 40 ms between them (one burst of the running
    impulse), paper noise: the burst's impulse is their sum, whose one-point fit lands between
    the hits (10 and 6.5 cm from them). The answer stays on link 4 and its point sigma covers
    both true points, from the burst's own blocks each fitted alone: each within 2 sigmas. The
    impulse alone gave 2.9 cm, so the first hit was 3.5 sigmas off."""
    from observers.contacts.isolation import STATUS

    scenario = two_hits_scenario("paper", 0.04)
    result = simulate(scenario)
    rows = result["isolator_contacts"][-1].reshape(-1, CONTACT_SIZE + len(result.locator.body_names))
    listed = rows[rows[:, 0] > 0]
    assert len(listed) == 1 and listed[0, 0] == STATUS["isolated"], listed
    assert result.locator.body_names[int(listed[0, CONTACT["body"][0]])] == "link4"
    point, sigma = listed[0, slice(*CONTACT["point_in_body"])], listed[0, CONTACT["point_sigma"][0]]
    for contact in scenario.contacts:
        assert np.linalg.norm(point - contact.point) <= 2 * sigma, (point, contact.point, sigma)


@pytest.mark.slow
@pytest.mark.parametrize("sensors", ["ideal", "paper"])
def test_a_bounce_within_one_burst_is_two_contacts_never_one_answer(sensors):
    """``bounce_two_impacts.yaml``'s impacts on link 4 and the wrist 40 ms apart: one burst of the
    running impulse, whose sum no one point fits (it was one ``no_fit`` answer). The pair fit on
    the burst's impulse lists two contacts, each isolated on its own body or ambiguous with it
    among the candidates; nothing is isolated on a body neither impact touched."""
    metrics = isolation_metrics(simulate(two_hits_scenario(sensors, 0.04, body="link7")))
    assert metrics["count_reported"] == 2 and metrics["extra_isolated"] == 0, metrics
    for entry in metrics["contacts"]:
        assert not entry["wrong_isolated"], entry
        assert entry["correct_body"] or entry["true_body_in_candidates"], entry



@pytest.mark.slow
def test_answers_log_the_all_rows_noise_of_their_mean(two_contacts):
    """Every answer of ``two_sustained_contacts.yaml`` logs the noise of its mean on all 13 rows
    (``noise_covariance_all``, which the identifiability labels read), positive definite: the
    second contact's, whose point was searched on them, and the first's, answered on the
    decoupled rows, whose 10 x 10 block of it is that answer's ``noise_covariance`` but for the
    floor (a share of the mean's norm over the rows counted). Its noise shrinks as its window
    grows."""
    scenario, result, metrics = two_contacts
    t, covariances = result.t, result["isolator_noise_covariance_all"]
    decoupled = result["isolator_noise_covariance"]
    first, second = (c["detected_s"] for c in metrics["contacts"])
    before = np.flatnonzero((t > first + 0.3) & (t < second))
    after = np.flatnonzero((t > second + 0.3) & (t < scenario.contacts[1].end))
    m = result.locator.m
    for k in np.r_[before[::20], after[::20]]:
        assert np.linalg.eigvalsh(covariances[k].reshape(m + 3, m + 3)).min() > 0
    for k in before[::20]:
        block, own = covariances[k].reshape(m + 3, m + 3)[3:, 3:], decoupled[k].reshape(m, m)
        off = ~np.eye(m, dtype=bool)
        np.testing.assert_allclose(block[off], own[off], rtol=1e-9, atol=1e-15)
    variances = [np.trace(covariances[k].reshape(m + 3, m + 3)) for k in (before[0], before[-1])]
    assert variances[1] < variances[0]


def _two_at_once_case(k: int, seed: int = 5) -> dict:
    """``isolation_metrics`` of case ``k`` of the two-at-once study (seed 5, paper noise)."""
    import json

    from diagrams.campaigns.isolation_study import study_campaign
    from diagrams.config.loading import scenario_from_data

    case = study_campaign(k + 1, seed, 2, "simultaneous").cases[k]
    return isolation_metrics(simulate(scenario_from_data(json.loads(case.scenario_json))))


@pytest.mark.slow
def test_a_pair_the_local_search_misses_is_searched_again_from_the_better_pair():
    """Case 143 of the two-at-once study: the pair fit's descents end on a wrong pair (base and
    link 6, margin 34, where base and link 7 fit 5 times better in chi-square). Holding each
    contact of the answer and isolating the other on what is left finds the true pair; its
    descent then starts from those points, and the pair is isolated, each point within 3 of its
    sigmas (before: ``ambiguous``, on the true pair; before that, isolated on base and link 6)."""
    metrics = _two_at_once_case(143)
    assert [e["true_body"] for e in metrics["contacts"]] == ["base", "link7"]
    for entry in metrics["contacts"]:
        assert entry["status"] == "isolated" and entry["correct_body"], entry
        assert entry["point_error_m"] <= 3 * entry["point_sigma_m"], entry
    assert metrics["count_reported"] == 2


@pytest.mark.slow
def test_two_at_once_keep_an_isolated_pair_that_the_longer_window_no_longer_fits():
    """Case 117: pushes on link 5 and the base. The pair fit isolates them 0.45 s into the
    detection; on the longer window the true pair's chi2 grows (6.7 to 43: a model error) and the
    pair fit answers ``no_fit``, though it still beats one contact by thousands. The isolated
    pair keeps its points, as a contact in sequence does (before: ``no_fit``, no contact listed)."""
    metrics = _two_at_once_case(117)
    assert [e["true_body"] for e in metrics["contacts"]] == ["link5", "base"]
    for entry in metrics["contacts"]:
        assert entry["status"] == "isolated" and entry["correct_body"], entry
        assert entry["point_error_m"] <= 3 * entry["point_sigma_m"], entry


@pytest.mark.slow
@pytest.mark.parametrize("case", [54, 182])
def test_two_at_once_stay_a_pair(case):
    """Two pushes at once are answered as a pair, listed together (the same start), never as a
    first contact with a second in sequence fitted around it. Case 182 (links 1 and 2): the single
    fit on link 2 was poor from the first samples, and a change test on its first block started a
    second contact before the pair search ran; the change test now waits for it. Case 54 (links 4
    and 5): a false change after the pair, taken back, left one contact listed (the first two's
    flag was cleared); the pair stays. Both are ``ambiguous`` at this noise, with the true bodies
    among the candidates."""
    metrics = _two_at_once_case(case)
    contacts = metrics["contacts"]
    assert metrics["count_reported"] == 2
    assert contacts[0]["detected_s"] == contacts[1]["detected_s"]
    for entry in contacts:
        assert not entry["wrong_isolated"], entry
        assert entry["correct_body"] or entry["true_body_in_candidates"], entry


@pytest.mark.slow
def test_two_at_once_are_labelled_as_a_pair_whatever_the_answer():
    """Case 7: pushes on links 3 and 2, which one contact on link 2 explains within the count test
    (one contact reported, the other never listed). Both are still labelled as the pair
    (``noiseless_pair_margin``): another pair fits their noiseless residuals as well (margin 0),
    so the case is not identifiable. A label that followed the answer (each contact's own margin,
    4.5 and 4.1, before) made it identifiable, and the identifiable sample depend on what the
    isolator said."""
    metrics = _two_at_once_case(7)
    first, second = metrics["contacts"]
    assert metrics["count_reported"] == 1 and second["status"] == "not_run"
    for entry in (first, second):
        assert entry["noiseless_margin"] < 0.01 and not entry["identifiable"], entry


def _normal_tail(x):
    from math import erfc, sqrt

    return 0.5 * erfc(x / sqrt(2.0))


@pytest.mark.parametrize("margin", [1.0, 2.0, 2.5])
def test_pair_margin_is_the_one_contact_margin_where_the_tangent_spaces_coincide(margin):
    """Two pair models with the same tangent space, their predictions ``D`` apart off it: the chi2
    difference under noise is ``-2 D z - D^2`` were the other the truth, so the probability that
    it beats the best by the observed ``D^2`` is ``Phi(-D)``, and the margin is ``D``, as for one
    contact. Within 4 binomial standard deviations of the fixed sample."""
    from observers.contacts.isolation import MODEL_MARGIN_SAMPLES, _beaten_probability, _standard_normal_sample

    m = 13
    V = np.linalg.qr(np.random.default_rng(3).standard_normal((m, 3)))[0]  # the same complement for both
    d = margin * V[:, 0]
    n = _standard_normal_sample(m)
    p = _beaten_probability(n @ V, (n + d) @ V, margin ** 2)
    expected = _normal_tail(margin)
    assert abs(p - expected) <= 4 * np.sqrt(expected * (1 - expected) / MODEL_MARGIN_SAMPLES), (p, expected)


def test_pair_margin_counts_pairs_whose_tangent_spaces_differ():
    """Two pair models that both fit the data exactly (``d = 0``) with complements in orthogonal
    3-dimensional subspaces of 13 rows: the chi2 difference is a difference of two independent
    chi-squares of 3 dof, which exceeds 4 with a probability of about 0.16, not the 0.023 of a
    margin of 2 (numerical integration of the chi-square densities as the oracle)."""
    from math import erfc, exp, pi, sqrt

    from observers.contacts.isolation import MODEL_MARGIN_SAMPLES, _beaten_probability, _standard_normal_sample

    m = 13
    basis = np.linalg.qr(np.random.default_rng(4).standard_normal((m, 6)))[0]
    V_other, V_best = basis[:, :3], basis[:, 3:]
    n = _standard_normal_sample(m)
    p = _beaten_probability(n @ V_other, n @ V_best, 4.0)

    def survival(x):  # chi-square, 3 dof
        return erfc(sqrt(x / 2.0)) + sqrt(2.0 * x / pi) * exp(-x / 2.0)

    y = np.linspace(0.0, 60.0, 60001)
    density = np.sqrt(y / (2.0 * pi)) * np.exp(-y / 2.0)
    expected = float(np.trapezoid(density * np.array([survival(4.0 + v) for v in y]), y))
    assert 0.1 < expected < 0.2
    assert abs(p - expected) <= 4 * np.sqrt(expected * (1 - expected) / MODEL_MARGIN_SAMPLES), (p, expected)


@pytest.mark.slow
def test_a_pair_that_fits_the_noise_elsewhere_is_not_isolated():
    """Case 20 of the two-at-once study at seed 11 (links 4 and 2, not identifiable: pairs on
    links 2-4, 2-5 and 3-4 fit the noiseless residuals alike): links 2 and 6 fitted the noisy
    mean better than the true pair by a chi2 of 7 (margin 2.66, link 6's point on its bottom
    face 49 cm from the true one, sigma 2 mm). Their models' tangent spaces differ, so noise
    moves their chi2 difference by that much often: the answer is ``ambiguous``, with the true
    bodies listed."""
    metrics = _two_at_once_case(20, seed=11)
    assert sorted(e["true_body"] for e in metrics["contacts"]) == ["link2", "link4"]
    for entry in metrics["contacts"]:
        assert entry["status"] == "ambiguous", entry
        assert {"link2", "link4"} <= set(entry["candidates"]), entry


def test_a_first_contact_in_sequence_is_labelled_with_the_noise_of_the_answer_kept():
    """Case 44 of the two-in-sequence study at a tenth of the paper's noise: the change test found
    the link-6 contact a block after it began, and the base contact's answer from before that
    block is the one kept (sigma 1.3 mm). The block's own updates saw the push begin, and their
    window noise was 200 times larger. The label's noiseless fit must use the kept answer's
    noise: then what it says the data fix the point to is the answer's own sigma, not 12.5 cm (a
    7 % chance of 2.25 cm, for a point found to 1.9 mm)."""
    from diagrams.campaigns.isolation_study import run_case_rows

    first, second = run_case_rows(44, 5, 2, "sequential", noise_scale=0.1)
    assert (first["true_body"], first["status"], second["true_body"]) == ("base", "isolated", "link6")
    assert first["noiseless_point_sigma_m"] == pytest.approx(first["point_sigma_m"], rel=0.1)
    assert first["point_within_probability"] > 0.99 and first["point_error_m"] < 0.0225


@pytest.mark.slow
def test_a_burst_after_the_contacts_ended_does_not_overwrite_their_answers():
    """Case 8 of the two-in-sequence study at seed 47 (paper noise): a push on link 6, then one on
    link 1, both ending at 3.6 s. One block of the running impulse was active after they ended
    (the release; the detector's flag fell 15 ms later), and at the flag's fall it was isolated
    as an impact into the newest row: the link-1 push, isolated for 0.6 s, was taken back as a
    false change, and the first contact's last isolation then fitted both pushes as a pair at
    once (both ambiguous, both listed from 2.02 s). A burst that begins after the newest
    contact's settled answers is another event: both pushes stay isolated on their bodies, each
    listed from its own start."""
    from diagrams.campaigns.isolation_study import run_case_rows

    rows = run_case_rows(8, 47, 2, "sequential")
    assert [(r["true_body"], r["status"], r["body"]) for r in rows] == [("link6", "isolated", "link6"),
                                                                     ("link1", "isolated", "link1")], rows
    assert all(r["count_reported"] == 2 and r["extra_isolated"] == 0 for r in rows)


@pytest.mark.slow
def test_a_contact_listed_a_block_before_its_push_is_that_push():
    """Case 53 of the two-in-sequence study at seed 47: the change test's block ending 25 ms before
    the link-4 push began raised a false alarm, and the new row's window then held the push,
    isolated on link 4 (margin 100). The test decides per block: scored as the push's answer
    (before: an extra isolated contact, and the push never listed)."""
    from diagrams.campaigns.isolation_study import run_case_rows

    first, second = run_case_rows(53, 47, 2, "sequential")
    assert (second["true_body"], second["status"], second["body"]) == ("link4", "isolated", "link4"), second
    assert second["point_error_m"] < 3 * second["point_sigma_m"], second
    assert first["extra_isolated"] == 0 and first["count_reported"] == 2


@pytest.mark.slow
def test_a_third_contact_that_another_model_fits_as_well_is_not_isolated():
    """Case 68 of the three-in-sequence study (seed 5, paper noise): the third contact, on link 6,
    is not identifiable (link 7 fits its noiseless residuals alike). Link 7 fitted the noisy mean
    better by a chi2 of 4.3 (margin 2.07), and was isolated. The two models' tangent spaces differ,
    so noise moves their chi2 difference by more than that margin says (``ContactLocator.
    _model_margins``, as for pairs: 1.78): the answer is ``ambiguous``, with link 6 listed."""
    from diagrams.campaigns.isolation_study import run_case_rows

    third = run_case_rows(68, 5, 3, "sequential")[2]
    assert third["true_body"] == "link6" and not third["identifiable"]
    assert third["status"] == "ambiguous" and "link6" in third["candidates"], third


@pytest.mark.slow
def test_a_held_contact_is_linearised_at_its_own_force():
    """Case 191 of the two-in-sequence study (seed 5, paper noise): 12 N on link 6, then a push on
    link 5. The two forces are not separable on these rows (the joint fit's force sigma is 7 kN),
    and the joint fit's force for link 6 had been what the next fits held it at: its point's
    uncertainty, linear in the force, grew with it (12 N, then 130, 180 and 1000 N in three
    updates), and every later answer for link 5 was ``ambiguous`` (margins 0.2-1). Held at its own
    force, from its own window (``own_force_in_world``: the force listed for it when the second
    contact was found), the second contact is isolated on link 5. The listed joint force stays
    as reported, with its sigma."""
    import json

    from diagrams.campaigns.isolation_study import study_campaign
    from diagrams.config.loading import scenario_from_data

    case = study_campaign(192, 5, 2, "sequential").cases[191]
    result = simulate(scenario_from_data(json.loads(case.scenario_json)))
    rows = result["isolator_contacts"].reshape(len(result.t), -1, CONTACT_SIZE + len(result.locator.body_names))
    listed = np.flatnonzero(np.isfinite(rows[:, 1, CONTACT["start"][0]]))[0]  # the second contact listed
    own = slice(*CONTACT["own_force_in_world"])
    np.testing.assert_array_equal(rows[-1, 0, own], rows[listed, 0, slice(*CONTACT["force_in_world"])])
    assert rows[-1, 0, CONTACT["force_sigma"][0]] > 1000.0
    metrics = isolation_metrics(result)
    assert [(e["true_body"], e["status"], e["body"]) for e in metrics["contacts"]] == [
        ("link6", "isolated", "link6"), ("link5", "isolated", "link5")]
    # What a user acts on for link 6's force: the joint fit's is undetermined, its own window's is not.
    first = metrics["contacts"][0]
    assert first["force_sigma_N"] > 1000.0 and first["force_error_relative"] > 1.0, first
    assert first["own_force_error_relative"] < 0.1, first
