"""Independent dynamics oracle: Pinocchio on the same URDF file.

Pinocchio's free-flyer uses the paper's velocity convention
``[v_b; w_b; qdot]`` with base quantities in the base (local) frame, so its
mass matrix, Coriolis matrix and Jacobians compare with ours without any
reordering. Derivatives that Pinocchio does not give directly are taken by
fourth-order central differences of Pinocchio quantities, which is
accurate to about 1e-9 here and shares no code with the AutoDiff path.
"""

import numpy as np
import pinocchio as pin

from models import model_path


class PinocchioRobot:
    def __init__(self, model_name: str):
        self.model = pin.buildModelFromUrdf(str(model_path(model_name)), pin.JointModelFreeFlyer())
        self.data = self.model.createData()
        self.n = self.model.nv - 6

    def configuration(self, q_joints, base_rotation=None, base_position=None):
        """Pinocchio q: [x y z qx qy qz qw] + joint angles."""
        R = np.eye(3) if base_rotation is None else base_rotation
        p = np.zeros(3) if base_position is None else base_position
        quat = pin.Quaternion(R)
        return np.concatenate([p, [quat.x, quat.y, quat.z, quat.w], q_joints])

    def mass_matrix(self, q_joints, **pose):
        M = pin.crba(self.model, self.data, self.configuration(q_joints, **pose))
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q_joints, nu, **pose):
        return pin.computeCoriolisMatrix(self.model, self.data, self.configuration(q_joints, **pose), nu).copy()

    def nonlinear_effects(self, q_joints, nu, **pose):
        self.model.gravity.linear[:] = 0.0
        return pin.nonLinearEffects(self.model, self.data, self.configuration(q_joints, **pose), nu).copy()

    def point_jacobian(self, q_joints, link_name, point, base_rotation):
        """[v_P; w] in the base frame per unit nu, through a frame added at P."""
        parent = self.model.getFrameId(link_name)
        frame = self.model.frames[parent]
        name = f"probe_{link_name}_{'_'.join(f'{x:.6f}' for x in point)}"
        if not self.model.existFrame(name):
            placement = frame.placement * pin.SE3(np.eye(3), np.asarray(point, float))
            self.model.addFrame(pin.Frame(name, frame.parentJoint, parent, placement, pin.FrameType.OP_FRAME))
            self.data = self.model.createData()
        q = self.configuration(q_joints, base_rotation=base_rotation)
        J = pin.computeFrameJacobian(self.model, self.data, q, self.model.getFrameId(name),
                                     pin.LOCAL_WORLD_ALIGNED)
        R = base_rotation
        return np.vstack([R.T @ J[:3], R.T @ J[3:]])

    def centroidal(self, q_joints, base_rotation):
        """(m, p_bc in B, I_c in B, J_v_bar, J_w_bar) from Pinocchio's centroidal algorithms."""
        q = self.configuration(q_joints, base_rotation=base_rotation)
        R = base_rotation
        m = pin.computeTotalMass(self.model)
        com = pin.centerOfMass(self.model, self.data, q)
        Jcom = pin.jacobianCenterOfMass(self.model, self.data, q)
        pin.ccrba(self.model, self.data, q, np.zeros(self.model.nv))
        Ag = self.data.Ag.copy()  # centroidal momentum matrix, [linear; angular] in world
        I_c = R.T @ self.data.Ig.inertia @ R
        J_w = np.linalg.solve(I_c, R.T @ Ag[3:6, 6:])
        return m, R.T @ com, I_c, R.T @ Jcom[:, 6:], J_w


def centroidal_momentum(pin_robot, q_joints, nu, base_rotation):
    """[linear; angular about the CM] in the base frame (Pinocchio's hg rotated)."""
    q = pin_robot.configuration(q_joints, base_rotation=base_rotation)
    hg = pin.computeCentroidalMomentum(pin_robot.model, pin_robot.data, q, nu)
    R = base_rotation
    return np.concatenate([R.T @ hg.linear, R.T @ hg.angular])


def central_difference(f, q, k, h=1e-4):
    """Fourth-order central difference of f along q_k."""
    e = np.zeros_like(q)
    e[k] = h
    return (-f(q + 2 * e) + 8 * f(q + e) - 8 * f(q - e) + f(q - 2 * e)) / (12 * h)


def random_rotation(rng):
    quat = rng.normal(size=4)
    return pin.Quaternion(*(quat / np.linalg.norm(quat))).toRotationMatrix()
