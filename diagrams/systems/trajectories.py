"""Joint reference trajectories: trapezoidal velocity profiles (paper Sect. 6.1)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from observers.leaf_system import WitnessFreeLeafSystem


@dataclasses.dataclass
class TrapezoidalMove:
    """A rest-to-rest move of one joint with a trapezoidal velocity profile.

    ``displacement`` (rad) starting at ``start`` (s), cruising at
    ``max_velocity`` (rad/s), accelerating and braking at ``acceleration``
    (rad/s^2). A move too short to reach the cruise speed is triangular.
    """

    joint: int  # 0-based index into the robot's joints
    start: float
    displacement: float
    max_velocity: float
    acceleration: float
    repeat_every: float = 0.0  # s; > 0: back and forth, a move every repeat_every seconds

    def __post_init__(self):
        if self.max_velocity <= 0 or self.acceleration <= 0:
            raise ValueError("max_velocity and acceleration must be positive")
        d = abs(self.displacement)
        t_acc = self.max_velocity / self.acceleration
        if self.acceleration * t_acc**2 > d:  # triangular
            t_acc = math.sqrt(d / self.acceleration)
            self._v = self.acceleration * t_acc
            self._t_cruise = 0.0
        else:
            self._v = self.max_velocity
            self._t_cruise = (d - self.acceleration * t_acc**2) / self.max_velocity
        self._t_acc = t_acc
        self._sign = 1.0 if self.displacement >= 0 else -1.0
        if self.repeat_every and self.repeat_every < self.end - self.start:
            raise ValueError(f"repeat_every ({self.repeat_every} s) is shorter than one move "
                             f"({self.end - self.start:.3f} s)")

    @property
    def end(self) -> float:
        return self.start + 2 * self._t_acc + self._t_cruise

    def __call__(self, t: float) -> tuple[float, float]:
        """``(offset, rate)`` at time ``t``."""
        if self.repeat_every > 0 and t > self.start:
            k = int((t - self.start) // self.repeat_every)
            pos, vel = self._once(self.start + (t - self.start) - k * self.repeat_every)
            if k % 2:  # on the way back
                return self.displacement - pos, -vel
            return pos, vel
        return self._once(t)

    def _once(self, t: float) -> tuple[float, float]:
        a, ta, tc, v = self.acceleration, self._t_acc, self._t_cruise, self._v
        s = t - self.start
        if s <= 0:
            return 0.0, 0.0
        if s < ta:
            pos, vel = 0.5 * a * s * s, a * s
        elif s < ta + tc:
            pos, vel = 0.5 * a * ta * ta + v * (s - ta), v
        elif s < 2 * ta + tc:
            r = 2 * ta + tc - s
            pos, vel = abs(self.displacement) - 0.5 * a * r * r, a * r
        else:
            pos, vel = abs(self.displacement), 0.0
        return self._sign * pos, self._sign * vel


def joint_reference(q0: np.ndarray, moves, t: float) -> np.ndarray:
    """``[q_ref; qdot_ref]`` at ``t``: ``q0`` plus every move of every joint."""
    ref = np.concatenate([np.asarray(q0, float), np.zeros(len(q0))])
    add_moves(ref, moves, t)
    return ref


def add_moves(ref: np.ndarray, moves, t: float) -> None:
    """Add every move's offset and rate at ``t`` to ``ref`` (``[q; qdot]``, in place)."""
    n = len(ref) // 2
    for move in moves:
        dq, dqd = move(t)
        ref[move.joint] += dq
        ref[n + move.joint] += dqd


class SampledJointReference(WitnessFreeLeafSystem):
    """The joint reference, sampled every ``period`` (the controller's rate).

    Output port: ``joint_reference`` (2n: ``[q_ref; qdot_ref]``, rad, rad/s).
    Sampled rather than a function of time so that the controller's command
    is constant between samples, as on a real 200 Hz controller.
    """

    def __init__(self, q0, moves, period: float):
        super().__init__()
        self.set_name("joint_reference")
        self._q0, self._moves = np.asarray(q0, float), list(moves)
        self._rest = joint_reference(self._q0, [], 0.0)
        self._state = self.DeclareDiscreteState(joint_reference(self._q0, self._moves, 0.0))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.joint_reference_port = self.DeclareStateOutputPort("joint_reference", self._state)

    def _update(self, context, discrete_state) -> None:
        # In place (the state holds the last reference on entry): the rest, then every move added.
        ref = discrete_state.get_mutable_value(self._state)
        ref[:] = self._rest
        add_moves(ref, self._moves, context.get_time())

    def latch(self, context) -> None:
        context.SetDiscreteState(self._state, joint_reference(self._q0, self._moves, context.get_time()))
