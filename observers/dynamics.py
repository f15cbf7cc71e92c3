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

- ``M(q)`` and its exact partial derivatives ``dM/dq_k``, in closed form from
  the joint axes and subtree inertias (``mass_matrix_and_derivatives``; the
  AutoDiff version, ``mass_matrix_and_derivatives_autodiff``, is its test oracle),
- the bias ``c`` of eq. 2 and ``C^T nu = Mdot nu - c`` (eq. 5 integrand),
- the momentum ``h_b`` of eq. 4,
- the point Jacobian that maps ``nu`` to the velocity of a point on any
  body, whose transpose is the contact map of eq. 3; ``contact_map`` gives
  it in either observer's coordinates (eqs. 3, 22-23).

``centroidal_terms`` turns ``M`` and ``dM/dq`` into the centroid-joints
quantities of Sect. 3.2 (eqs. 7-18, 54) and their partial derivatives.

Two backends (``observers.kernels.BACKEND``). Compiled (default): the
bodies' poses by forward kinematics from the joint angles, then the joint
axes, subtree inertias, ``M`` (composite rigid bodies), ``dM/dq``, the
centroidal terms and the point Jacobians, all in numba kernels, with no
Drake query per configuration. numpy: the same quantities from Drake's
queries (``CalcMassMatrix``, ``EvalBodyPoseInWorld``, ``CalcSpatialInertia``,
``CalcJacobianSpatialVelocity``, ``CalcBiasTerm``) and numpy, the reference
the kernels are tested against.

Where the scratch lives: ``FreeFloatingDynamics`` is immutable once built
(indices, tree structure, plant) and may be shared by blocks, Contexts and
threads. The mutable part, a scratch plant context and the results kept by
configuration, is a ``DynamicsWorkspace``: a block keeps one in its
own Context (``declare_workspace``, a cache entry; ``observers.scratch``), or
the blocks of one diagram share one per Context through a
``DynamicsWorkspaceSource`` (``connect_workspaces``), so an observer and the
estimators reading the same joint angles compute the dynamics once; offline
callers use the default workspace of their thread.
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.common.value import AbstractValue
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Body, JacobianWrtVariable


from models import RobotHandles, robot_handles
from observers.leaf_system import WitnessFreeLeafSystem
import observers.kernels as kernels
from observers.scratch import declare_scratch


def skew(v: np.ndarray) -> np.ndarray:
    """The matrix ``[v]^`` with ``[v]^ u = v x u``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``a x b`` for 3-vectors (``np.cross`` costs ~40 us a call in numpy 2)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def vee(S: np.ndarray) -> np.ndarray:
    """Inverse of ``skew`` (uses the skew-symmetric part of ``S``)."""
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


class DynamicsWorkspace:
    """The mutable part of ``FreeFloatingDynamics``: a scratch plant context and the results kept.

    ``context`` is a context of the plant the calls set (positions, velocities);
    ``memo(q)`` the results computed at configuration ``q`` (``M``, ``dM/dq``,
    centroidal terms, contact maps, whether ``q`` is finite (``"finite"``), and whatever a
    block keeps with them through ``kept``), for the last ``KEPT_CONFIGURATIONS`` configurations: the
    joint angles latched every ``dynamics_period`` and the live ones can both
    be in use at one sample. One lives in each Context, never shared between
    two (``declare_workspace``); a copy (``copy.deepcopy``, as pydrake makes
    when it allocates or clones a Context) is a fresh, empty workspace.
    """

    KEPT_CONFIGURATIONS = 2

    def __init__(self, dynamics: "FreeFloatingDynamics", plan: "StackPlan | None" = None):
        self.dynamics = dynamics
        self.plan = plan  # the least-squares solvers its blocks read (a shared workspace's; StackPlan)
        self.context = dynamics.new_plant_context()
        self._memos = {}  # configuration bytes -> results, oldest first
        self._last = (None, None)  # (key, results) of the latest memo call
        self.context_q = None  # configuration bytes of the joint angles set in context
        self.context_ad = None  # of dynamics.plant_ad, made on first use

    def __deepcopy__(self, memo):
        return DynamicsWorkspace(self.dynamics, self.plan)

    __copy__ = lambda self: DynamicsWorkspace(self.dynamics, self.plan)  # noqa: E731

    def memo(self, q: np.ndarray) -> dict:
        """The results kept for configuration ``q`` (the oldest configuration is dropped)."""
        key = np.asarray(q, dtype=float).tobytes()
        last_key, results = self._last
        if key == last_key:  # most calls of a sample ask for the same configuration
            return results
        memos = self._memos
        results = memos.get(key)
        if results is None:
            if len(memos) >= self.KEPT_CONFIGURATIONS:
                del memos[next(iter(memos))]
            results = memos[key] = {}
        self._last = (key, results)
        return results

    def kept(self, q: np.ndarray, key, compute):
        """``compute()``, kept with the configuration ``q`` under ``key``."""
        memo = self.memo(q)
        if key not in memo:
            memo[key] = compute()
        return memo[key]


class WorkspaceAccess:
    """A block's way to its ``DynamicsWorkspace`` (``FreeFloatingDynamics.declare_workspace``).

    Blocks that read the same joint angles at one sample (an observer, its
    wrench estimators, the isolator) compute ``M``, ``dM/dq`` and the
    centroidal terms once when they share one workspace: the diagram's
    ``DynamicsWorkspaceSource``, on the block's ``dynamics_workspace`` input
    port. Results kept by a block (``kept``) carry the block in their key.
    Unconnected, the block uses a workspace of its own, in its Context: a
    block stands alone. One per block.
    """

    PORT = "dynamics_workspace"

    def __init__(self, dynamics: "FreeFloatingDynamics", system, description: str):
        if hasattr(system, "dynamics_workspace_port"):
            raise ValueError(f"{system.get_name()}: a block declares one dynamics workspace")
        self.dynamics = dynamics
        self._own = declare_scratch(system, description, dynamics.new_workspace)
        self._port = system.dynamics_workspace_port = system.DeclareAbstractInputPort(
            self.PORT, AbstractValue.Make(object()))
        self._connected, self._shared = self._port.HasValue, self._port.Eval  # bound once: every sample
        system.workspace_dynamics = dynamics

    def Eval(self, context) -> DynamicsWorkspace:
        # The shared workspace first (one call into pydrake, at every sample); an unconnected
        # port raises, and the block then uses its own.
        try:
            workspace = self._shared(context)
        except RuntimeError:
            if self._connected(context):
                raise
            return self._own.Eval(context)
        if workspace.dynamics is not self.dynamics:
            raise ValueError(f"{self._port.get_system().get_name()}: its dynamics_workspace input comes "
                             "from a DynamicsWorkspaceSource of another robot model")
        return workspace


class DynamicsWorkspaceSource(WitnessFreeLeafSystem):
    """The ``DynamicsWorkspace`` that the blocks of one robot model share, one per Context.

    Output ``dynamics_workspace`` (abstract): scratch, not a signal. It depends
    on nothing, so Drake allocates it once per Context and never recomputes
    it; the blocks that read it keep their results in it keyed on the joint
    angles they pass, so what they output is still a function of their
    Context. ``connect_workspaces`` wires it to every block of a builder
    that uses ``dynamics``.
    """

    def __init__(self, dynamics: "FreeFloatingDynamics", solvers=()):
        super().__init__()
        self.dynamics = dynamics
        # The least-squares solvers of the blocks it serves, made with the configuration's other terms.
        plan = StackPlan(dynamics, solvers) if solvers else None
        self.workspace_port = self.DeclareAbstractOutputPort(
            WorkspaceAccess.PORT, lambda: AbstractValue.Make(DynamicsWorkspace(dynamics, plan)), _keep_workspace,
            prerequisites_of_calc={self.nothing_ticket()})


def _keep_workspace(context, value) -> None:
    """The shared workspace is never recomputed: it is what its readers made of it."""


def connect_workspaces(builder, systems) -> None:
    """Connect ``systems`` (blocks of ``builder`` that declared a workspace) to one
    ``DynamicsWorkspaceSource`` per robot model.

    Share among blocks that read the same sampled joint angles: a block that
    reads the continuous plant state at every integrator stage would push
    their results out of the workspace.
    """
    by_model = {}
    for system in systems:
        by_model.setdefault(id(system.workspace_dynamics), []).append(system)
    for k, blocks in enumerate(by_model.values()):
        # The solvers the blocks declare (a WrenchEstimator's ``workspace_solvers``) are made with the
        # rest of a configuration's terms, in one compiled call per sample (StackPlan).
        solvers = [spec for system in blocks for spec in getattr(system, "workspace_solvers", ())]
        source = builder.AddSystem(DynamicsWorkspaceSource(blocks[0].workspace_dynamics, solvers))
        source.set_name(f"dynamics_workspace_{k + 1}")
        for system in blocks:
            builder.Connect(source.workspace_port, system.dynamics_workspace_port)


@dataclasses.dataclass(frozen=True)
class SolverSpec:
    """A least-squares solver a block reads from its workspace: the pseudo-inverse of rows ``rows:``
    and columns ``:cols`` of the contact map ``keys`` (``ContactMapKeys``), kept under ``key``
    among the configuration's results as ``(pseudo-inverse, condition number)``."""

    keys: "ContactMapKeys"
    rows: int
    cols: int
    key: tuple
    rcond: float


class StackPlan:
    """The terms an observer stack reads at each configuration, made in one call (``kernels.stack_terms``).

    ``M``, ``dM/dq``, the centroidal terms with their derivatives, the contact maps of the
    ``solvers`` (``SolverSpec``; each point's base-joints map once, and ``W`` times it) and the
    solvers, stored in the configuration's results under the keys the one-by-one queries use
    (``FreeFloatingDynamics._mass_matrix_and_derivatives``, ``_centroidal``, ``kept_contact_map``),
    so every reader finds them there. Immutable; a workspace of a ``DynamicsWorkspaceSource``
    carries it.
    """

    def __init__(self, dynamics: "FreeFloatingDynamics", solvers):
        tree = dynamics._tree
        points = {}  # (body index, point bytes) -> map row
        self.map_keys = []
        for spec in solvers:
            point = (spec.keys.body_index, spec.keys.point.tobytes())
            if point not in points:
                points[point] = len(self.map_keys)
                self.map_keys.append(ContactMapKeys(spec.keys.body, spec.keys.point, "centroid_joints"))
        rcond = {spec.rcond for spec in solvers}
        if len(rcond) != 1:
            raise ValueError(f"the solvers of one workspace share one round-off threshold, got {sorted(rcond)}")
        self.solvers = tuple(solvers)
        self.supported = dynamics._configuration_args is not None and all(
            keys.body_index in tree.body_row for keys in self.map_keys)
        size = 6 + dynamics.n
        self.shapes = [(spec.cols, size - spec.rows) for spec in solvers]
        self.args = (
            np.array([tree.body_row.get(keys.body_index, -1) for keys in self.map_keys], np.int64),
            np.array([keys.point for keys in self.map_keys], float).reshape(-1, 3),
            np.array([tree.moving_joints.get(keys.body_index, np.zeros(dynamics.n)) for keys in self.map_keys],
                     float).reshape(-1, dynamics.n),
            _IDENTITY_POSE,
            np.array([points[(s.keys.body_index, s.keys.point.tobytes())] for s in solvers], np.int64),
            np.array([s.keys.coordinates != "base_joints" for s in solvers], np.bool_),
            np.array([s.rows for s in solvers], np.int64),
            np.array([s.cols for s in solvers], np.int64),
            rcond.pop())


class FreeFloatingDynamics:
    """Dynamics of one free-floating revolute tree of a ``MultibodyPlant``.

    The plant must be finalized and have zero gravity (orbit). This object is
    the immutable structure (indices, the tree, the plant); every call that
    needs a plant context or keeps results takes a ``workspace``
    (``DynamicsWorkspace``: scratch plant context and the results kept for
    the latest configurations). Blocks pass the one they keep in their Context
    (``declare_workspace``); without one, a call uses this object's default
    workspace of the calling thread (for offline use: tests, notebooks,
    benchmarks), so one object can be shared by threads. Calls do not allocate
    Drake objects once a workspace exists, and never disturb a simulation.
    """

    def __init__(self, plant: MultibodyPlant, robot: RobotHandles | None = None, inertias=None):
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
        nv = plant.num_velocities()
        self._M_index = self.v_index[:, None] * nv + self.v_index[None, :]  # M_paper = M_drake.take(this)

        self._q0 = plant.GetPositions(plant.CreateDefaultContext()).copy()
        self._q0[ps:ps + 7] = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self._v0 = np.zeros(plant.num_velocities())

        # {body index: SpatialInertia about the body origin, in the body frame}: the model's own
        # inertias where they differ from the plant's (a model error), set in every context
        self.inertias = dict(inertias or {})
        self._world = plant.world_frame()
        self._tree = _TreeStructure(plant, robot, self.v_index, fj)
        context = self.new_plant_context()
        self._body_inertias = self._tree.body_inertias(context)
        self._base_inertia = robot.base.CalcSpatialInertiaInBodyFrame(context).CopyToFullMatrix6()
        tree, k = self._tree, self._tree.kinematics
        # The tables of kernels.configuration_terms, after q (None: Drake's kinematics are needed).
        self._configuration_args = (
            k.order, k.parent, k.q_index, k.X_PF, k.X_FM, k.X_MB, k.axis, tree.joint_child, tree.X_CM,
            tree.axes_M, *self._body_inertias, tree.body_subtree, self._base_inertia, tree.phi_base,
            tree.subtree_below, *tree.derivative_indices) if k.supported else None
        self._plant_ad = None  # AutoDiff copy (immutable once built), built on first use only
        self._ad_lock = threading.Lock()
        self._default = threading.local()  # the default workspace, one per thread

    # -- workspaces ------------------------------------------------------------
    def new_plant_context(self):
        """A context of the plant with this model's inertias (``inertias``)."""
        context = self.plant.CreateDefaultContext()
        for index, M in self.inertias.items():
            self.plant.get_body(index).SetSpatialInertiaInBodyFrame(context, M)
        return context

    def new_workspace(self) -> DynamicsWorkspace:
        return DynamicsWorkspace(self)

    def declare_workspace(self, system, description: str = "dynamics_workspace") -> "WorkspaceAccess":
        """Where ``system`` gets its ``DynamicsWorkspace``: ``access.Eval(context)``.

        The diagram's shared one when ``system``'s ``dynamics_workspace`` input
        port is connected to a ``DynamicsWorkspaceSource`` of this dynamics,
        else one of its own in its Context (a cache entry,
        ``observers.scratch.declare_scratch``).
        """
        return WorkspaceAccess(self, system, description)

    def workspace(self, workspace: DynamicsWorkspace | None = None) -> DynamicsWorkspace:
        """``workspace``, or this object's default one of the calling thread."""
        if workspace is not None:
            return workspace
        default = getattr(self._default, "workspace", None)
        if default is None:
            default = self._default.workspace = DynamicsWorkspace(self)
        return default

    # -- configuration -----------------------------------------------------
    def set_q(self, q: np.ndarray, workspace: DynamicsWorkspace | None = None):
        """Set ``workspace``'s plant context to joint angles ``q``, base at the identity pose; returns it."""
        ws = self.workspace(workspace)
        key = np.asarray(q, dtype=float).tobytes()
        if key != ws.context_q:  # setting positions again would invalidate Drake's kinematics cache
            positions = self._q0.copy()
            positions[self.q_index] = q
            self.plant.SetPositions(ws.context, positions)
            ws.context_q = key
        return ws.context

    def set_q_nu(self, q: np.ndarray, nu: np.ndarray, workspace: DynamicsWorkspace | None = None):
        """``set_q`` and the paper velocities ``nu``; returns the plant context."""
        context = self.set_q(q, workspace)
        v = self._v0.copy()
        v[self.v_index] = nu
        self.plant.SetVelocities(context, v)
        return context

    # -- inertia -------------------------------------------------------------
    def mass_matrix(self, q: np.ndarray, workspace: DynamicsWorkspace | None = None) -> np.ndarray:
        """``M(q)`` of eq. 2, paper order, (6+n) x (6+n). Read-only; kept in the workspace."""
        ws = self.workspace(workspace)
        return self._mass_matrix(q, ws, ws.memo(q))

    # The private twins of the queries take the configuration's memo (``DynamicsWorkspace.memo``),
    # looked up once per public call: a lookup makes the key (the bytes of q) again.
    def _mass_matrix(self, q: np.ndarray, ws: DynamicsWorkspace, memo: dict) -> np.ndarray:
        M = memo.get("M")
        if M is None:
            if kernels.compiled():  # composite rigid bodies from the kernels' axes and inertias
                S, Ic, _, total = self._axes_inertias_and_poses(q, ws, memo)
                M = kernels.mass_matrix(S, Ic, total, self._tree.phi_base, self._tree.subtree_below)
            else:
                M = self.plant.CalcMassMatrix(self.set_q(q, ws)).take(self._M_index)
            M.flags.writeable = False
            memo["M"] = M
        return M

    def centroidal(self, q: np.ndarray, derivatives: bool = False,
                   workspace: DynamicsWorkspace | None = None) -> "CentroidalTerms":
        """``centroidal_terms`` at ``q``, with the partial derivatives if asked.

        Kept in the workspace with the configuration: the terms with
        derivatives serve later calls without them, so a block's calls at the
        same joint angles share one computation.
        """
        ws = self.workspace(workspace)
        return self._centroidal(q, derivatives, ws, ws.memo(q))

    def _centroidal(self, q: np.ndarray, derivatives: bool, ws: DynamicsWorkspace, memo: dict) -> "CentroidalTerms":
        terms = memo.get("terms_d")
        if terms is not None:
            return terms
        if derivatives:
            M, dM = self._mass_matrix_and_derivatives(q, ws, memo)
            terms = memo.get("terms_d")  # made with M by a plan's single call (_stack_terms)
            if terms is None:
                terms = memo["terms_d"] = centroidal_terms(M, dM)
            return terms
        terms = memo.get("terms")
        if terms is None:
            terms = memo["terms"] = centroidal_terms(self._mass_matrix(q, ws, memo))
        return terms

    def mass_matrix_and_derivatives(self, q: np.ndarray, workspace: DynamicsWorkspace | None = None
                                    ) -> tuple[np.ndarray, np.ndarray]:
        """``M(q)`` and ``dM/dq`` as an (n, 6+n, 6+n) array, exact and in closed form.

        A revolute joint ``k`` rotates its subtree rigidly about its axis, so
        (spatial algebra, world = base frame, Plucker coordinates at the
        base origin; ``S_j`` the joint axes, ``Ic_j`` the composite inertia
        of the subtree of joint ``j``, ``Phi = [base columns, S_1..S_n]``,
        ``X = S_k x`` the motion cross product, ``A_k`` the base and the
        strict ancestors of ``k``):

        - ``dM_ab = -Phi_a^T (X^T Ic_k + Ic_k X) Phi_b`` for ``a, b`` in ``A_k``,
        - ``dM_ja = dM_aj = -S_j^T Ic_j X Phi_a`` for ``j`` in the subtree of
          ``k``, ``a`` in ``A_k``,
        - zero elsewhere (the subtree's own block does not change).

        This is the product rule on ``M = sum J_i^T I_i J_i`` with
        ``dI_i = -X^T I_i - I_i X`` and ``dS_j = X S_j`` in the subtree; it
        matches Drake AutoDiff to round-off (``tests/test_dynamics.py``).

        Kept in the workspace with the configuration; the returned arrays are read-only.
        """
        ws = self.workspace(workspace)
        return self._mass_matrix_and_derivatives(q, ws, ws.memo(q))

    def _mass_matrix_and_derivatives(self, q: np.ndarray, ws: DynamicsWorkspace, memo: dict
                                     ) -> tuple[np.ndarray, np.ndarray]:
        dM = memo.get("dM")
        if dM is None and "M" not in memo and self._configuration_args is not None and kernels.compiled():
            # Nothing of this configuration yet (the usual first query of a sample): all of it in one call,
            # with the stack's solvers when the workspace has a plan.
            if ws.plan is not None and ws.plan.supported:
                self._stack_terms(q, ws.plan, memo)
                return memo["M"], memo["dM"]
            poses, S, Ic, total, M, dM = kernels.configuration_terms(np.asarray(q, float), *self._configuration_args)
            memo["axes_inertias_and_poses"] = (S, Ic, poses, total)
            M.flags.writeable = dM.flags.writeable = False
            memo["M"], memo["dM"] = M, dM
            return M, dM
        if dM is None:
            M = self._mass_matrix(q, ws, memo)
            if kernels.compiled():
                S, Ic, _, _ = self._axes_inertias_and_poses(q, ws, memo)
            else:
                S, Ic = self._tree.axes_and_composite_inertias(self.plant, self.set_q(q, ws))
            dM = memo["dM"] = _mass_matrix_derivatives(S, Ic, self._tree)
            dM.flags.writeable = False
            return M, dM
        return memo["M"], dM

    def stack_solver(self, q: np.ndarray, ws: DynamicsWorkspace, memo: dict, key):
        """``(pseudo-inverse, condition number)`` kept under ``key`` at the finite joint angles ``q``
        (``memo``: theirs) when ``ws``'s plan makes it (``StackPlan``), made with the rest of the
        configuration's terms if they are not there yet; None when the plan does not make it."""
        solver = memo.get(key)
        plan = ws.plan
        if solver is None and plan is not None and plan.supported and kernels.compiled() and "M" not in memo:
            self._stack_terms(q, plan, memo)
            solver = memo.get(key)
        return solver

    def _stack_terms(self, q: np.ndarray, plan: "StackPlan", memo: dict) -> None:
        """``kernels.stack_terms`` at ``q`` into ``memo``, under the keys of the one-by-one queries."""
        (M, dM, m, p_bc, I_c, I_c_inv, J_v, J_w, M_star, dI_c_inv, dJ_w, dM_star, maps, centroid_maps,
         inverses, conditions) = kernels.stack_terms(np.asarray(q, float), *self._configuration_args, *plan.args)
        for array in (M, dM, maps, centroid_maps, inverses):
            array.flags.writeable = False  # and so their views below
        memo["M"], memo["dM"] = M, dM
        memo["terms_d"] = CentroidalTerms(m=m, p_bc=p_bc, I_c=I_c, I_c_inv=I_c_inv, J_v=J_v, J_w=J_w,
                                          M_star=M_star, dI_c_inv=dI_c_inv, dJ_w=dJ_w, dM_star=dM_star)
        for i, keys in enumerate(plan.map_keys):
            memo[keys.base_key], memo[keys.key] = maps[i], centroid_maps[i]
        start = 0
        for spec, (cols, rows), condition in zip(plan.solvers, plan.shapes, conditions.tolist()):
            memo[spec.key] = (inverses[start:start + cols * rows].reshape(cols, rows), condition)
            start += cols * rows

    def _axes_inertias_and_poses(self, q: np.ndarray, ws: DynamicsWorkspace, memo: dict):
        """Joint axes, subtree inertias, the attached bodies' poses and the robot's whole spatial inertia
        (Plucker at the base origin) at ``q``: the compiled path's, kept in ``memo``."""
        kept = memo.get("axes_inertias_and_poses")
        if kept is None:
            tree = self._tree
            fk = tree.kinematics.supported
            context = None if fk else self.set_q(q, ws)  # Drake's kinematics only where ours cannot go
            poses = tree.body_poses(self.plant, context, q if fk else None)
            S, Ic, attached = tree.compiled_axes_and_inertias(poses, self._body_inertias)
            kept = memo["axes_inertias_and_poses"] = (S, Ic, poses, self._base_inertia + attached)
        return kept

    def mass_matrix_and_derivatives_autodiff(self, q: np.ndarray, workspace: DynamicsWorkspace | None = None
                                             ) -> tuple[np.ndarray, np.ndarray]:
        """The same as ``mass_matrix_and_derivatives`` by Drake AutoDiff (slow: a check)."""
        if self.inertias:
            raise ValueError("the AutoDiff check runs on the plant's own inertias; this model changes them")
        with self._ad_lock:
            if self._plant_ad is None:
                self._plant_ad = self.plant.ToAutoDiffXd()
        ws = self.workspace(workspace)
        if ws.context_ad is None:
            ws.context_ad = self._plant_ad.CreateDefaultContext()
        seed = np.zeros((self.plant.num_positions(), self.n))
        seed[self.q_index, np.arange(self.n)] = 1.0
        positions = self._q0.copy()
        positions[self.q_index] = q
        self._plant_ad.SetPositions(ws.context_ad, InitializeAutoDiff(positions, seed))
        M_ad = self._plant_ad.CalcMassMatrix(ws.context_ad)[np.ix_(self.v_index, self.v_index)]
        size = 6 + self.n
        dM = ExtractGradient(M_ad.reshape(-1)).reshape(size, size, self.n)
        return ExtractValue(M_ad), np.ascontiguousarray(dM.transpose(2, 0, 1))

    # -- velocity-dependent terms -------------------------------------------------
    def bias(self, q: np.ndarray, nu: np.ndarray, workspace: DynamicsWorkspace | None = None) -> np.ndarray:
        """Coriolis/centrifugal vector ``c = C(q, nu) nu`` of eq. 2, paper order.

        At the identity base pose ``c_paper = c_drake + M_drake Tdot nu`` where
        ``Tdot nu`` is ``w_b x v_b`` in the linear rows (conventions.md).
        """
        ws = self.workspace(workspace)
        c = self.plant.CalcBiasTerm(self.set_q_nu(q, nu, ws))[self.v_index]
        return c + self.mass_matrix(q, ws)[:, 0:3] @ cross(nu[3:6], nu[0:3])

    # -- contact maps ------------------------------------------------------------
    def point_jacobian(self, q: np.ndarray, body: Body, p_BoP_B: np.ndarray,
                       workspace: DynamicsWorkspace | None = None) -> np.ndarray:
        """6 x (6+n) map from ``nu`` to ``[v_P; w_body]`` in the base frame B.

        Its transpose is the contact map of eq. 3: a wrench ``[f; m]`` in B,
        with the moment about P, produces the generalized force
        ``[f; m + p_BP x f; J_vp^T f + J_wp^T m]``.
        """
        ws = self.workspace(workspace)
        return self._point_jacobian(q, body, int(body.index()), np.asarray(p_BoP_B, dtype=float), ws, ws.memo(q))

    def _point_jacobian(self, q: np.ndarray, body: Body, body_index: int, point: np.ndarray,
                        ws: DynamicsWorkspace, memo: dict) -> np.ndarray:
        if kernels.compiled():
            # From the joint axes and body poses (shared with dM/dq at this configuration).
            row = self._tree.body_row.get(body_index)
            if row is not None:
                S, _, poses, _ = self._axes_inertias_and_poses(q, ws, memo)
                return kernels.point_jacobian(S, poses[row] if row >= 0 else _IDENTITY_POSE, point,
                                              self._tree.moving_joints[body_index])
        J = self.plant.CalcJacobianSpatialVelocity(
            self.set_q(q, ws), JacobianWrtVariable.kV, body.body_frame(), point, self._world, self._world)
        return np.vstack([J[3:6], J[0:3]])[:, self.v_index]

    def base_momentum(self, q: np.ndarray, nu: np.ndarray, workspace: DynamicsWorkspace | None = None) -> np.ndarray:
        """``h_b = [h_b^t; h_b^r]`` of eq. 4: momentum about the base origin, in B."""
        return self.mass_matrix(q, workspace)[:6] @ nu

    def body_pose_in_base(self, q: np.ndarray, body: Body, workspace: DynamicsWorkspace | None = None):
        """``X_B,body`` (a ``RigidTransform``): the body frame in the base frame B."""
        return self.plant.EvalBodyPoseInWorld(self.set_q(q, workspace), body)

    def point_position(self, q: np.ndarray, body: Body, p_BoP_B: np.ndarray,
                       workspace: DynamicsWorkspace | None = None) -> np.ndarray:
        """Position of point P of ``body`` from the base origin, in B."""
        return self.plant.CalcPointsPositions(
            self.set_q(q, workspace), body.body_frame(), np.asarray(p_BoP_B, float).reshape(3, 1),
            self._world).ravel()


# Entries of the motion cross product [w; v] x (6 x 6, Drake's [w; v] order) as
# (row, column, component of [w; v], sign): [[w^, 0], [v^, w^]].
_CROSS_ENTRIES = [(r0 + i, c0 + j, s0 + k, sign) for r0, c0, s0 in ((0, 0, 0), (3, 3, 0), (3, 0, 3))
                  for i, j, k, sign in ((0, 1, 2, -1), (0, 2, 1, 1), (1, 0, 2, 1), (1, 2, 0, -1),
                                        (2, 0, 1, -1), (2, 1, 0, 1))]
_CROSS_FLAT = np.array([6 * r + c for r, c, _, _ in _CROSS_ENTRIES])
_CROSS_COMPONENT = np.array([k for _, _, k, _ in _CROSS_ENTRIES])
_CROSS_SIGN = np.array([sign for _, _, _, sign in _CROSS_ENTRIES], dtype=float)


_IDENTITY_POSE = np.hstack([np.eye(3), np.zeros((3, 1))])  # the base's: at the origin, B = W


def motion_cross(S: np.ndarray) -> np.ndarray:
    """Stack (len(S), 6, 6) of motion cross-product matrices ``[w; v] x`` = ``[[w^, 0], [v^, w^]]``."""
    S = np.atleast_2d(S)
    X = np.zeros((len(S), 36))
    X[:, _CROSS_FLAT] = S[:, _CROSS_COMPONENT] * _CROSS_SIGN
    return X.reshape(-1, 6, 6)


class _BodyKinematics:
    """Forward kinematics tables of the bodies attached to the base (``kernels.body_poses``).

    Each body is reached from its parent (the base, at the origin, or another
    attached body) through its inboard joint: revolute (``q_index`` >= 0, a
    rotation about ``axis`` in F = M) or weld (``X_FM`` fixed):
    ``X_WB = X_WP X_PF X_FM X_MB``. ``order`` lists the rows parents first.
    ``supported`` is False (Drake's kinematics then serve) if some attached
    body hangs on another kind of joint.
    """

    def __init__(self, plant: MultibodyPlant, robot: RobotHandles, rows: list, body_row: dict):
        from pydrake.multibody.tree import ModelInstanceIndex

        inboard = {}
        for instance in range(plant.num_model_instances()):
            for index in plant.GetJointIndices(ModelInstanceIndex(instance)):
                joint = plant.get_joint(index)
                inboard[int(joint.child_body().index())] = joint
        q_of = {int(j.index()): k for k, j in enumerate(robot.joints)}
        count = len(rows)
        self.parent = np.full(count, -1)
        self.q_index = np.full(count, -1)
        self.X_PF = np.zeros((count, 3, 4))
        self.X_MB = np.zeros((count, 3, 4))
        self.X_FM = np.zeros((count, 3, 4))
        self.axis = np.zeros((count, 3))
        self.supported = True
        for row, index in enumerate(rows):
            joint = inboard.get(int(index))
            parent = None if joint is None else body_row.get(int(joint.parent_body().index()))
            if joint is None or parent is None or joint.type_name() not in ("revolute", "weld"):
                self.supported = False
                continue
            self.parent[row] = parent
            self.X_PF[row] = joint.frame_on_parent().GetFixedPoseInBodyFrame().GetAsMatrix34()
            self.X_MB[row] = joint.frame_on_child().GetFixedPoseInBodyFrame().inverse().GetAsMatrix34()
            if joint.type_name() == "revolute":
                self.q_index[row] = q_of[int(joint.index())]
                self.axis[row] = joint.revolute_axis()
            else:
                self.X_FM[row] = joint.X_FM().GetAsMatrix34()
        # parents before children
        depth = np.zeros(count, int)
        for row in range(count):
            r, d = row, 0
            while self.supported and self.parent[r] >= 0 and d <= count:
                r, d = self.parent[r], d + 1
            depth[row] = d
        self.order = np.argsort(depth, kind="stable")


class _TreeStructure:
    """What the closed-form ``dM/dq`` needs to know of the kinematic tree, found once.

    ``subtree[k, j]``: joint ``j`` is joint ``k`` or below it. ``A_k`` (the
    base columns and the strict ancestors of joint ``k``) and the subtree
    give the masks of the two non-zero parts of ``dM/dq_k``.
    """

    def __init__(self, plant: MultibodyPlant, robot: RobotHandles, v_index: np.ndarray, floating_joint):
        n = len(robot.joints)
        moved = [plant.GetBodiesKinematicallyAffectedBy([j.index()]) for j in robot.joints]
        # Every body a joint moves (links, and anything welded to them).
        self.subtree_bodies = [sorted(b) for b in moved]
        self.subtree = np.array([[robot.joints[j].child_body().index() in moved[k] for j in range(n)]
                                 for k in range(n)])
        affected = np.ones((n, 6 + n), bool)
        affected[:, 6:] = self.subtree.T & ~np.eye(n, dtype=bool)
        self.mask_ancestors = (affected[:, :, None] & affected[:, None, :]).astype(float)
        self.mask_subtree = (self.subtree[:, :, None] & affected[:, None, :]).astype(float)
        # The same as index lists, for the kernel (kernels.mass_matrix_derivatives): per joint k the
        # columns of A_k and the joints of its subtree, ascending, padded.
        self.derivative_indices = (*_index_lists(affected), *_index_lists(self.subtree))
        # One Jacobian per leaf body gives the axes of every joint above it.
        self.leaves = []  # (body, the joints (paper numbers) whose axes it gives, their Drake v)
        given = np.zeros(n, bool)
        for j in reversed(range(n)):
            if not given[j]:
                leaf = robot.joints[j].child_body()
                above = np.array([a for a in range(n) if leaf.index() in moved[a]])
                self.leaves.append((leaf, above, v_index[6:][above]))
                given[above] = True
        # Paper base columns in Plucker coordinates [w; v] at the base origin.
        self.phi_base = np.zeros((6, 6))
        self.phi_base[3:6, 0:3] = np.eye(3)
        self.phi_base[0:3, 3:6] = np.eye(3)
        # For the compiled path (observers.kernels): every body attached to the base (the moved
        # ones and those welded to the base), which of them each joint moves, each joint's child
        # body and its frame M there, the axis in M, and the forward kinematics of each body.
        attached = plant.GetBodiesKinematicallyAffectedBy([floating_joint.index()])
        self.moved = sorted(set(attached) - {robot.base.index()})
        self.bodies = [plant.get_body(index) for index in self.moved]
        self.body_subtree = np.array([[index in moved[k] for index in self.moved] for k in range(n)], float)
        self.joint_child = np.array([self.moved.index(j.child_body().index()) for j in robot.joints])
        self.X_CM = np.array([j.frame_on_child().GetFixedPoseInBodyFrame().GetAsMatrix34() for j in robot.joints])
        self.axes_M = np.array([j.revolute_axis() for j in robot.joints], float)
        # Per body: its row (-1: the base, at the origin) and the joints moving it.
        self.body_row = {int(robot.base.index()): -1} | {int(index): row for row, index in enumerate(self.moved)}
        self.moving_joints = {int(index): self.body_subtree[:, row].copy() for row, index in enumerate(self.moved)}
        self.moving_joints[int(robot.base.index())] = np.zeros(n)
        self.kinematics = _BodyKinematics(plant, robot, self.moved, self.body_row)
        self.subtree_below = self.subtree.astype(float)  # [k, j]: joint j is k or below it

    def body_inertias(self, context) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Masses, centres of mass (in the body frame) and inertias about them (in the body frame)
        of the moved bodies, in ``context`` (a model's own inertias, ``FreeFloatingDynamics.inertias``)."""
        masses, coms, central = [], [], []
        for body in self.bodies:
            M = body.CalcSpatialInertiaInBodyFrame(context)
            m, c = M.get_mass(), (M.get_com() if M.get_mass() > 0 else np.zeros(3))
            masses.append(m)
            coms.append(c)
            # about the body origin, minus the parallel-axis term: about the centre of mass
            central.append(M.CalcRotationalInertia().CopyToFullMatrix3() - m * (c @ c * np.eye(3) - np.outer(c, c)))
        return np.array(masses, float), np.array(coms, float), np.array(central, float)

    def compiled_axes_and_inertias(self, poses: np.ndarray, inertias) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``kernels.axes_and_composite_inertias`` of this tree: joint axes, subtree inertias and the
        attached bodies' inertia in all, from the bodies' ``poses`` and ``inertias`` (``body_inertias``)."""
        return kernels.axes_and_composite_inertias(poses, self.joint_child, self.X_CM, self.axes_M, *inertias,
                                                   self.body_subtree)

    def body_poses(self, plant: MultibodyPlant, context, q: np.ndarray | None = None) -> np.ndarray:
        """``[R | p]`` (bodies, 3, 4) of the attached bodies in W: from ``q`` by the compiled forward
        kinematics (``kernels.body_poses``), else Drake's (``context`` at those joint angles)."""
        k = self.kinematics
        if q is not None and k.supported:
            return kernels.body_poses(np.asarray(q, float), k.order, k.parent, k.q_index, k.X_PF, k.X_FM,
                                      k.X_MB, k.axis)
        return np.array([plant.EvalBodyPoseInWorld(context, body).GetAsMatrix34() for body in self.bodies])

    def axes_and_composite_inertias(self, plant: MultibodyPlant, context, inertias=None, poses=None
                                    ) -> tuple[np.ndarray, np.ndarray]:
        """Joint axes ``S`` (n, 6) and subtree inertias ``Ic`` (n, 6, 6), Plucker at the base origin.

        ``context`` has the base at the identity pose, so world = B. Compiled
        (``kernels.BACKEND``): from the moved bodies' poses and ``inertias``
        (``body_inertias``), summed over each subtree; else from Drake's
        Jacobian of each leaf and ``CalcSpatialInertia`` of each subtree.
        """
        if kernels.compiled():
            if inertias is None:
                inertias = self.body_inertias(context)
            if poses is None:
                poses = self.body_poses(plant, context)
            return self.compiled_axes_and_inertias(poses, inertias)[:2]
        world = plant.world_frame()
        S = np.empty((len(self.subtree), 6))
        for leaf, joints, columns in self.leaves:
            # The leaf's point at the world (= base) origin: its velocity is the Plucker v.
            at_origin = plant.EvalBodyPoseInWorld(context, leaf).inverse().translation()
            J = plant.CalcJacobianSpatialVelocity(context, JacobianWrtVariable.kV, leaf.body_frame(),
                                                  at_origin, world, world)
            S[joints] = J[:, columns].T
        Ic = np.array([plant.CalcSpatialInertia(context, world, bodies).CopyToFullMatrix6()
                       for bodies in self.subtree_bodies])
        return S, Ic


def _index_lists(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(indices, counts)`` of a boolean matrix: row ``k``'s true columns, ascending, in
    ``indices[k, :counts[k]]`` (padded with 0)."""
    indices = np.zeros(rows.shape, np.int64)
    counts = rows.sum(axis=1).astype(np.int64)
    for k, row in enumerate(rows):
        indices[k, :counts[k]] = np.flatnonzero(row)
    return indices, counts


def _mass_matrix_derivatives(S: np.ndarray, Ic: np.ndarray, tree: _TreeStructure) -> np.ndarray:
    """``dM/dq`` (n, 6+n, 6+n) in paper order from axes and composite inertias (see above)."""
    if kernels.compiled():
        return kernels.mass_matrix_derivatives(S, Ic, tree.phi_base, *tree.derivative_indices)
    return _mass_matrix_derivatives_numpy(S, Ic, tree)


def _mass_matrix_derivatives_numpy(S: np.ndarray, Ic: np.ndarray, tree: _TreeStructure) -> np.ndarray:
    """The numpy twin of ``kernels.mass_matrix_derivatives`` (the reference)."""
    Phi = np.concatenate([tree.phi_base, S.T], axis=1)  # 6 x (6+n)
    X = motion_cross(S)
    H = Ic @ X
    G = H + H.transpose(0, 2, 1)  # X^T Ic + Ic X (Ic is symmetric)
    dM = -(Phi.T @ G @ Phi)
    dM *= tree.mask_ancestors
    P = np.einsum("ja,jab->jb", S, Ic)  # S_j^T Ic_j
    R = -(P[None] @ (X @ Phi))  # (k, j, column)
    R *= tree.mask_subtree
    dM[:, 6:, :] += R
    dM[:, :, 6:] += R.transpose(0, 2, 1)
    return dM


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
    ``d(A^-1) = -A^-1 dA A^-1``. With derivatives, computed by the
    compiled ``kernels.centroidal_terms_arrays`` (``kernels.BACKEND``).
    """
    if dM is not None and kernels.compiled():
        m, p_bc, I_c, I_c_inv, J_v, J_w, M_star, dI_c_inv, dJ_w, dM_star = kernels.centroidal_terms_arrays(
            np.ascontiguousarray(M), np.ascontiguousarray(dM))
        return CentroidalTerms(m=m, p_bc=p_bc, I_c=I_c, I_c_inv=I_c_inv, J_v=J_v, J_w=J_w, M_star=M_star,
                               dI_c_inv=dI_c_inv, dJ_w=dJ_w, dM_star=dM_star)
    return centroidal_terms_numpy(M, dM)


def centroidal_terms_numpy(M: np.ndarray, dM: np.ndarray | None = None) -> CentroidalTerms:
    """``centroidal_terms`` in numpy (the reference of ``kernels.centroidal_terms_arrays``)."""
    M_tr, M_r = M[0:3, 3:6], M[3:6, 3:6]
    M_tm, M_rm, M_m = M[0:3, 6:], M[3:6, 6:], M[6:, 6:]
    m = M[0, 0]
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
    # Stacks over k of the blocks' derivatives; T() transposes each matrix of a stack.
    T = lambda A: A.transpose(0, 2, 1)  # noqa: E731
    dM_tr, dM_r = dM[:, 0:3, 3:6], dM[:, 3:6, 3:6]
    dM_tm, dM_rm, dM_m = dM[:, 0:3, 6:], dM[:, 3:6, 6:], dM[:, 6:, 6:]
    A = T(dM_tr) @ M_tr
    dI_c = dM_r - (A + T(A)) / m
    dI_c_inv = -(I_c_inv @ dI_c @ I_c_inv)
    dN = dM_rm - (T(dM_tr) @ M_tm + M_tr.T @ dM_tm) / m
    dJ_w = dI_c_inv @ N + I_c_inv @ dN
    # M* = M_m - m J_v^T J_v - N^T I_c^-1 N, and d(N^T I_c^-1 N)
    # = sym(dN^T J_w) - J_w^T dI_c J_w, with sym(X) = X + X^T.
    B = T(dM_tm) @ J_v + T(dN) @ J_w
    dM_star = dM_m - (B + T(B)) + J_w.T @ (dI_c @ J_w)
    terms.dI_c_inv, terms.dJ_w, terms.dM_star = dI_c_inv, dJ_w, dM_star
    return terms


COORDINATES = ("base_joints", "centroid_joints")


def centroid_contact_map(terms: CentroidalTerms, A: np.ndarray) -> np.ndarray:
    """``W A``: a base-joints contact map ``A`` ((6+n) x k) in centroid-joints coordinates (eq. 22).

    ``W`` is ``terms.force_map()``; computed by ``kernels.centroid_contact_map`` (``kernels.BACKEND``).
    """
    if kernels.compiled():
        return kernels.centroid_contact_map(np.ascontiguousarray(A), terms.p_bc, terms.J_v, terms.J_w)
    return centroid_contact_map_numpy(terms, A)


def centroid_contact_map_numpy(terms: CentroidalTerms, A: np.ndarray) -> np.ndarray:
    """``centroid_contact_map`` in numpy (the reference of the kernel)."""
    return terms.force_map() @ A


def contact_map(dynamics: FreeFloatingDynamics, q: np.ndarray, body: Body,
                p_BoP_B: np.ndarray, coordinates: str, workspace: DynamicsWorkspace | None = None) -> np.ndarray:
    """(6+n) x 6 map from a wrench at P (in B) to an observer's residual target.

    ``coordinates="base_joints"``: eq. 3, ``[A_pb^T; J_p^T]``.
    ``coordinates="centroid_joints"``: eq. 22, ``[A_pc^T; J_p*^T]``.
    Kept in ``workspace`` (default: ``dynamics``' of this thread) with the configuration.
    """
    if coordinates not in COORDINATES:
        raise ValueError(f"coordinates must be one of {COORDINATES}, got {coordinates!r}")
    point = np.asarray(p_BoP_B, dtype=float)
    ws = dynamics.workspace(workspace)
    return kept_contact_map(dynamics, q, ContactMapKeys(body, point, coordinates), ws, ws.memo(q))


class ContactMapKeys:
    """The keys of a contact map among the results kept with a configuration (``kept_contact_map``):
    its own and, for the centroid-joints map (eq. 22), the base-joints map it is made from. Made
    once by a block that asks for the same map at every sample."""

    def __init__(self, body: Body, point: np.ndarray, coordinates: str):
        self.body, self.body_index = body, int(body.index())
        self.point, self.coordinates = np.asarray(point, dtype=float), coordinates
        bytes_ = self.point.tobytes()
        self.key = ("contact_map", self.body_index, bytes_, coordinates)
        self.base_key = ("contact_map", self.body_index, bytes_, "base_joints")


def kept_contact_map(dynamics: FreeFloatingDynamics, q: np.ndarray, keys: ContactMapKeys, ws: DynamicsWorkspace,
                     memo: dict) -> np.ndarray:
    """``contact_map`` at ``q`` with its keys made (``ContactMapKeys``) and the configuration's
    ``memo`` (``ws.memo(q)``) looked up by the caller."""
    # Kept with the configuration: calls at the same point share it, and the
    # centroid-joints map is W times the base-joints one.
    A = memo.get(keys.key)
    if A is None:
        A = memo.get(keys.base_key)
        if A is None:
            # Row-major, as the centroid-joints map (the kernels then take one layout of both).
            A = np.ascontiguousarray(dynamics._point_jacobian(q, keys.body, keys.body_index, keys.point, ws, memo).T)
            A.flags.writeable = False
            memo[keys.base_key] = A
        if keys.coordinates != "base_joints":
            A = centroid_contact_map(dynamics._centroidal(q, False, ws, memo), A)
            A.flags.writeable = False
            memo[keys.key] = A
    return A
