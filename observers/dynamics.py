"""Free-floating robot dynamics in the paper's coordinates.

Cavenago et al. (2021) write the dynamics (eq. 2) with generalized
velocities ``nu = [v_b; w_b; qdot]``: the base linear and angular velocity
expressed in the base frame B, then the joint rates. Drake's floating joint
uses ``[w_WB; v_WB; qdot]`` in the world frame. Both describe the same
motion; with ``R = R_WB`` the map is ``v_drake = T nu`` and
``M_paper = T^T M_drake T``. The paper-frame mass matrix depends on the
joint angles only, so we evaluate Drake with the base at the identity
pose, where ``T`` is a permutation and every world quantity is a B
quantity.

``FreeFloatingDynamics`` wraps one robot of a plant and computes, from
measured joint angles, joint rates and base velocities:

- ``M(q)`` and its exact partial derivatives ``dM/dq_k`` (Drake AutoDiff),
- the bias ``c`` of eq. 2 and ``C^T nu = Mdot nu - c`` (eq. 5 integrand),
- the momentum ``h_b`` of eq. 4,
- the point Jacobian that maps ``nu`` to the velocity of a point on any
  body, whose transpose is the contact map of eq. 3; ``contact_map`` gives
  it in either observer's coordinates (eqs. 3, 22-23).

``centroidal_terms`` turns ``M`` and ``dM/dq`` into the centroid-joints
quantities of Sect. 3.2 (eqs. 7-18, 54) and their partial derivatives.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Body, JacobianWrtVariable

from models import RobotHandles, robot_handles


def skew(v: np.ndarray) -> np.ndarray:
    """The matrix ``[v]^`` with ``[v]^ u = v x u``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for 3-vectors (``np.cross`` costs ~40 us a call in numpy 2)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def vee(S: np.ndarray) -> np.ndarray:
    """Inverse of ``skew`` (uses the skew-symmetric part of ``S``)."""
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


class FreeFloatingDynamics:
    """Dynamics of one free-floating revolute tree of a ``MultibodyPlant``.

    The plant must be finalized and have zero gravity (orbit). This object
    owns its own plant contexts, so it never disturbs a simulation, and it
    allocates them once: calls do not allocate Drake objects.
    """

    def __init__(self, plant: MultibodyPlant, robot: RobotHandles | None = None):
        if not plant.is_finalized():
            raise ValueError("FreeFloatingDynamics needs a finalized plant")
        gravity = np.asarray(plant.gravity_field().gravity_vector())
        if np.any(gravity != 0.0):
            raise ValueError(
                f"plant gravity is {gravity.tolist()}; orbital dynamics need it off: "
                "plant.mutable_gravity_field().set_gravity_vector([0, 0, 0])")
        if robot is None:
            instances = {plant.GetBodyByName("base").model_instance()}
            robot = robot_handles(plant, instances.pop())
        self.plant = plant
        self.robot = robot
        self.n = len(robot.joints)
        floating = [plant.get_joint(j) for j in plant.GetJointIndices(robot.instance)
                    if plant.get_joint(j).type_name() == "quaternion_floating"]
        if len(floating) != 1 or floating[0].child_body().index() != robot.base.index():
            raise ValueError(
                f"body {robot.base.name()!r} must be the free base of its model "
                "(a quaternion floating joint to the world)")
        fj = floating[0]
        vs, ps = fj.velocity_start(), fj.position_start()
        # Paper order [v_b; w_b; qdot] as indices into Drake's v.
        self.v_index = np.array(
            [vs + 3, vs + 4, vs + 5, vs, vs + 1, vs + 2]
            + [j.velocity_start() for j in robot.joints])
        self.q_index = np.array([j.position_start() for j in robot.joints])
        self._base_q_start = ps

        self._context = plant.CreateDefaultContext()
        self._q0 = plant.GetPositions(self._context).copy()
        self._q0[ps:ps + 7] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._v0 = np.zeros(plant.num_velocities())

        self._plant_ad = plant.ToAutoDiffXd()
        self._context_ad = self._plant_ad.CreateDefaultContext()
        seed = np.zeros((plant.num_positions(), self.n))
        seed[self.q_index, np.arange(self.n)] = 1.0
        self._seed = seed
        self._world = plant.world_frame()
        self._last_q, self._last_M_dM = None, None
        self._last_M_q, self._last_M, self._last_terms = None, None, None

    # -- configuration -----------------------------------------------------
    def _set_q(self, q: np.ndarray) -> None:
        positions = self._q0.copy()
        positions[self.q_index] = q
        self.plant.SetPositions(self._context, positions)

    def _set_q_nu(self, q: np.ndarray, nu: np.ndarray) -> None:
        self._set_q(q)
        v = self._v0.copy()
        v[self.v_index] = nu
        self.plant.SetVelocities(self._context, v)

    # -- inertia -------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """``M(q)`` of eq. 2, paper order, (6+n) x (6+n). Read-only; the last one is kept."""
        if self._last_M_q is not None and np.array_equal(q, self._last_M_q):
            return self._last_M
        self._set_q(q)
        M = self.plant.CalcMassMatrix(self._context)[np.ix_(self.v_index, self.v_index)]
        M.flags.writeable = False
        self._last_M_q, self._last_M, self._last_terms = np.array(q, dtype=float), M, None
        return M

    def centroidal(self, q: np.ndarray) -> "CentroidalTerms":
        """``centroidal_terms(M(q))`` (no derivatives), kept for the last configuration."""
        M = self.mass_matrix(q)
        if self._last_terms is None:
            self._last_terms = centroidal_terms(M)
        return self._last_terms

    def mass_matrix_and_derivatives(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``M(q)`` and ``dM/dq`` as an (n, 6+n, 6+n) array, exact (AutoDiff).

        The last result is kept: every block sharing this object (both
        observers of a diagram, say) pays for one AutoDiff evaluation per
        configuration. The returned arrays are read-only.
        """
        if self._last_q is not None and np.array_equal(q, self._last_q):
            return self._last_M_dM
        positions = self._q0.copy()
        positions[self.q_index] = q
        self._plant_ad.SetPositions(self._context_ad, InitializeAutoDiff(positions, self._seed))
        M_ad = self._plant_ad.CalcMassMatrix(self._context_ad)[np.ix_(self.v_index, self.v_index)]
        size = 6 + self.n
        dM = ExtractGradient(M_ad.reshape(-1)).reshape(size, size, self.n)
        M, dM = ExtractValue(M_ad), np.ascontiguousarray(dM.transpose(2, 0, 1))
        M.flags.writeable = dM.flags.writeable = False
        self._last_q, self._last_M_dM = np.array(q, dtype=float), (M, dM)
        return M, dM

    # -- velocity-dependent terms -------------------------------------------------
    def bias(self, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """Coriolis/centrifugal vector ``c = C(q, nu) nu`` of eq. 2, paper order.

        At the identity base pose ``c_paper = c_drake + M_drake Tdot nu`` where
        ``Tdot nu`` is ``w_b x v_b`` in the linear rows (conventions.md).
        """
        self._set_q_nu(q, nu)
        c = self.plant.CalcBiasTerm(self._context)
        M = self.plant.CalcMassMatrix(self._context)
        tdot_nu = np.zeros(self.plant.num_velocities())
        tdot_nu[self.v_index[:3]] = cross(nu[3:6], nu[0:3])
        return (c + M @ tdot_nu)[self.v_index]

    # -- contact maps ------------------------------------------------------------
    def point_jacobian(self, q: np.ndarray, body: Body, p_BoP_B: np.ndarray) -> np.ndarray:
        """6 x (6+n) map from ``nu`` to ``[v_P; w_body]`` in the base frame B.

        Its transpose is the contact map of eq. 3: a wrench ``[f; m]`` in B,
        with the moment about P, produces the generalized force
        ``[f; m + p_BP x f; J_vp^T f + J_wp^T m]``.
        """
        self._set_q(q)
        J = self.plant.CalcJacobianSpatialVelocity(
            self._context, JacobianWrtVariable.kV, body.body_frame(),
            np.asarray(p_BoP_B, dtype=float), self._world, self._world)
        return np.vstack([J[3:6], J[0:3]])[:, self.v_index]

    def base_momentum(self, q: np.ndarray, nu: np.ndarray) -> np.ndarray:
        """``h_b = [h_b^t; h_b^r]`` of eq. 4: momentum about the base origin, in B."""
        return self.mass_matrix(q)[:6] @ nu

    def body_pose_in_base(self, q: np.ndarray, body: Body):
        """``X_B,body`` (a ``RigidTransform``): the body frame in the base frame B."""
        self._set_q(q)
        return self.plant.EvalBodyPoseInWorld(self._context, body)

    def point_position(self, q: np.ndarray, body: Body, p_BoP_B: np.ndarray) -> np.ndarray:
        """Position of point P of ``body`` from the base origin, in B."""
        self._set_q(q)
        return self.plant.CalcPointsPositions(
            self._context, body.body_frame(), np.asarray(p_BoP_B, float).reshape(3, 1),
            self._world).ravel()


@dataclasses.dataclass
class CentroidalTerms:
    """Centroid-joints quantities of Sect. 3.2 at one configuration.

    Frames: every vector and matrix is in B (the frame C of the paper is
    parallel to B and placed at the system CM).
    """

    m: float  # total mass, kg
    p_bc: np.ndarray  # base origin to system CM, in B (from M_tr = -m [p_bc]^)
    I_c: np.ndarray  # system inertia about the CM, eq. 54
    I_c_inv: np.ndarray
    J_v: np.ndarray  # J_v_bar, eq. 10, 3 x n
    J_w: np.ndarray  # J_w_bar, eq. 11, 3 x n
    M_star: np.ndarray  # reduced manipulator inertia, eq. 16, n x n
    # Partial derivatives with respect to q_k, stacked along axis 0.
    dI_c_inv: np.ndarray | None = None  # (n, 3, 3)
    dJ_w: np.ndarray | None = None  # (n, 3, n)
    dM_star: np.ndarray | None = None  # (n, n, n)

    @property
    def Gamma(self) -> np.ndarray:
        """Velocity transformation of eq. 12: ``[v_c; h_c^r; qdot] = Gamma nu``."""
        n = self.J_v.shape[1]
        G = np.eye(6 + n)
        G[0:3, 3:6] = -skew(self.p_bc)
        G[0:3, 6:] = self.J_v
        G[3:6, 3:6] = self.I_c
        G[3:6, 6:] = self.I_c @ self.J_w
        return G

    def force_map(self) -> np.ndarray:
        """Map ``W`` from paper generalized forces to the centroid observer's.

        ``[f_c; m_c; tau_bar] = W [f_b; m_b; tau]`` with ``f_c = f_b``,
        ``m_c = m_b - p_bc x f_b`` (moment about the system CM) and
        ``tau_bar = tau - J_v^T f_b - J_w^T m_c`` (eqs. 13-14, with
        ``m_c = I_c a_c``).
        """
        n = self.J_v.shape[1]
        W = np.eye(6 + n)
        P = skew(self.p_bc)
        W[3:6, 0:3] = -P
        W[6:, 0:3] = -self.J_v.T + self.J_w.T @ P
        W[6:, 3:6] = -self.J_w.T
        return W

    def transform_forces(self, f_b: np.ndarray, m_b: np.ndarray, tau: np.ndarray):
        """``(f_c, m_c, tau_bar)`` from base force, base moment about B, joint torques."""
        m_c = m_b - cross(self.p_bc, f_b)
        return f_b, m_c, tau - self.J_v.T @ f_b - self.J_w.T @ m_c


def centroidal_terms(M: np.ndarray, dM: np.ndarray | None = None) -> CentroidalTerms:
    """Centroid-joints quantities from ``M(q)`` and, if given, ``dM/dq``.

    Uses the inertia-model forms of the paper (eqs. 10, 11, 16, 54), and
    their exact derivatives by the product rule and
    ``d(A^-1) = -A^-1 dA A^-1``.
    """
    M_t, M_tr, M_r = M[0:3, 0:3], M[0:3, 3:6], M[3:6, 3:6]
    M_tm, M_rm, M_m = M[0:3, 6:], M[3:6, 6:], M[6:, 6:]
    m = M_t[0, 0]
    p_bc = vee(-M_tr / m)
    I_c = M_r - M_tr.T @ M_tr / m
    I_c_inv = np.linalg.inv(I_c)
    N = M_rm - M_tr.T @ M_tm / m
    J_v = M_tm / m
    J_w = I_c_inv @ N
    M_star = M_m - m * J_v.T @ J_v - N.T @ J_w
    terms = CentroidalTerms(m=m, p_bc=p_bc, I_c=I_c, I_c_inv=I_c_inv, J_v=J_v, J_w=J_w,
                            M_star=M_star)
    if dM is None:
        return terms
    dM_tr, dM_r = dM[:, 0:3, 3:6], dM[:, 3:6, 3:6]
    dM_tm, dM_rm, dM_m = dM[:, 0:3, 6:], dM[:, 3:6, 6:], dM[:, 6:, 6:]
    sym = lambda A: A + A.transpose(0, 2, 1)  # noqa: E731
    dI_c = dM_r - sym(np.einsum("kji,jl->kil", dM_tr, M_tr)) / m
    dI_c_inv = -np.einsum("ij,kjl,lm->kim", I_c_inv, dI_c, I_c_inv)
    dN = dM_rm - (np.einsum("kji,jl->kil", dM_tr, M_tm) + np.einsum("ji,kjl->kil", M_tr, dM_tm)) / m
    dJ_w = np.einsum("kij,jl->kil", dI_c_inv, N) + np.einsum("ij,kjl->kil", I_c_inv, dN)
    dJ_v = dM_tm / m
    # M* = M_m - m J_v^T J_v - N^T I_c^-1 N, and d(N^T I_c^-1 N)
    # = sym(dN^T J_w) - J_w^T dI_c J_w.
    dM_star = (dM_m - m * sym(np.einsum("kji,jl->kil", dJ_v, J_v))
               - sym(np.einsum("kji,jl->kil", dN, J_w))
               + np.einsum("ji,kjl->kil", J_w, np.einsum("kij,jl->kil", dI_c, J_w)))
    terms.dI_c_inv, terms.dJ_w, terms.dM_star = dI_c_inv, dJ_w, dM_star
    return terms


COORDINATES = ("base_joints", "centroid_joints")


def contact_map(dynamics: FreeFloatingDynamics, q: np.ndarray, body: Body,
                p_BoP_B: np.ndarray, coordinates: str) -> np.ndarray:
    """(6+n) x 6 map from a wrench at P (in B) to an observer's residual target.

    ``coordinates="base_joints"``: eq. 3, ``[A_pb^T; J_p^T]``.
    ``coordinates="centroid_joints"``: eq. 22, ``[A_pc^T; J_p*^T]``.
    """
    A = dynamics.point_jacobian(q, body, p_BoP_B).T
    if coordinates == "base_joints":
        return A
    if coordinates == "centroid_joints":
        return dynamics.centroidal(q).force_map() @ A
    raise ValueError(f"coordinates must be one of {COORDINATES}, got {coordinates!r}")
