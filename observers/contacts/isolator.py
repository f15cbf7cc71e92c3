"""The isolation block: averages the settled residuals of a detected contact and isolates on them."""

from __future__ import annotations

import dataclasses

import numpy as np

from observers.contacts.isolation import METHODS, STATUS, SURFACE_PARAMETERS, ContactLocator, IsolationResult, \
    KnownContact, widened_covariance
from observers.contacts.impulse import increment_covariances, sample_increment, span_covariance
from observers.contacts.residual_noise import chi2_quantile, long_run_covariance
from observers.quaternions import rotation_matrix
from observers.leaf_system import WitnessFreeLeafSystem

KEEP_FRACTION = 0.75  # of the running mean, below which a sample is past the contact's plateau
# The answer's output ports and their slices of the answer state.
ANSWER = {"status": (0, 1), "body": (1, 2), "point_in_body": (2, 5), "point_in_base": (5, 8), "point_in_world": (8, 11),
          "force_in_world": (11, 14), "chi2": (14, 15), "margin": (15, 16), "point_sigma": (16, 17),
          "window": (17, 18), "answer_time": (18, 19)}
FORCE_ROWS_RELATIVE = 1.0  # of the force rows' magnitude: the allowance of the force-plausibility check
# Of the force rows' magnitude, per axis: what the velocity filter's error during a push adds to their noise
# in the pair fit (measured on two pushes at once: their window means off by 2-6 % of the force, up to 3.6
# of their calibrated sigmas, 1.3 in RMS).
PAIR_FORCE_ROWS_RELATIVE = 0.1


def with_force_rows_error(covariance: np.ndarray, residuals: np.ndarray, force=None) -> np.ndarray:
    """``covariance`` (all 6+n rows) with the velocity filter's error during a push added to its force
    rows: ``PAIR_FORCE_ROWS_RELATIVE`` of ``force`` (N, the total external force in B; default the
    force rows of ``residuals``) per axis."""
    covariance = np.array(covariance, float)
    magnitude = np.linalg.norm(np.asarray(residuals, float)[:3] if force is None else force)
    covariance[:3, :3] += (PAIR_FORCE_ROWS_RELATIVE * magnitude) ** 2 * np.eye(3)
    return covariance


WINDOW_SCATTER_SPAN = 4.0  # s: the contact window's own scatter is measured over its last 4 s


IMPULSE_SPAN = 3.0  # settling times: a burst of force that ends sooner is an impact (isolated on its impulse)
IMPULSE_BLOCKS_PER_SETTLING = 3  # blocks of the running impulse per settling time (one time constant each)
IMPULSE_QUIET_BLOCKS = 1  # quiet blocks in a row that end a burst
IMPULSE_EDGE_BLOCKS = 1  # blocks added at each end of a burst: its weak onset and tail
HIT_SHARE = 0.2  # of the burst's strongest block's signal: a block checked as a hit of its own (_hits_within)
IMPULSE_HISTORY_BLOCKS = 16  # blocks kept beyond the longest impact: the look-back before a detection
RUN = {"none": 0, "acting": 1, "sustained": 2, "impact": 3}  # the running impulse's burst, by kind
# One reported contact's slots in the ``contacts`` output (one row per contact, ``max_contacts`` rows).
CONTACT = {"status": (0, 1), "body": (1, 2), "point_in_body": (2, 5), "point_in_world": (5, 8),
           "force_in_world": (8, 11), "point_sigma": (11, 12), "margin": (12, 13), "start": (13, 14),
           "end": (14, 15), "force_sigma": (15, 16), "point_covariance": (16, 22), "own_force_in_world": (22, 25)}
CONTACT_SIZE = 25
_EMPTY_CONTACT = np.r_[0.0, -1.0, np.full(11, np.nan), np.nan, -1.0, np.full(10, np.nan)]  # start NaN: unused
_UPPER = np.triu_indices(3)  # a point covariance's slots: xx, xy, xz, yy, yz, zz


class ContactIsolator(WitnessFreeLeafSystem):
    """Isolates a detected contact from all of its settled data (paper Sect. 5).

    One residual sample is too noisy to tell neighbouring links apart (on
    the paper's set-up the 10 decoupled rows err by about 0.4 N m at one
    sample, 0.04-0.075 N m averaged over a settled contact), so this block
    averages. Every ``sample_period``:

    - during ``calibration_window`` (s; contact-free, the detector's), it
      stores the residuals; at its end it estimates the long-run covariance
      per sample of the decoupled rows ``residuals[3:]`` (and of all rows, for
      the fits that need the force rows)
      (``observers.contacts.residual_noise.long_run_covariance``, Bartlett lag window
      of ``noise_bandwidth`` s, shrinkage ``noise_shrinkage``);
    - it passes the joint angles through the residuals' own first-order
      filter (gain ``residual_gain``, 1/s, eq. 21): the residuals lag the
      contact's generalized force, whose map moves with the arm;
    - from ``settling_time`` (s) after the detector's flag rose until the
      flag falls, it accumulates the residuals and those filtered joint
      angles, except samples whose decoupled rows project on their mean so
      far at less than ``KEEP_FRACTION`` of it: the decay after the contact
      ends (and the weak ends of a force that varies) would bias the mean
      force low and carry little about the point.

    Every ``period`` (s) in that window it runs ``ContactLocator.isolate``
    on the mean residuals at the mean joint angles, with the noise
    covariance of the mean: the sum of the calibration's long-run
    covariance and the window's own (over its last ``WINDOW_SCATTER_SPAN``
    s), over the number of samples averaged, plus a floor on the diagonal:
    ``noise_floor`` (residual units) and ``relative_noise_floor`` of the
    mean's norm, in quadrature. The floor stands for the sampled observer's own error
    (measured with ideal sensors on the paper robot: 2e-5 to 4e-5 of the
    residual norm across the contact's line of action), so that noiseless
    runs are judged by it and not by rounding. Why the sum: in contact the
    residuals are noisier than in calibration, in some channels by 2-3
    times (a wrist pushed at 20 N, a base rotating under the contact
    moment), and the window's scatter also holds the part of the signal
    that the one-configuration model of the mean does not. Measured on the
    200 cases of the isolation study: calibration alone leaves 5 of 181
    identifiable contacts ``no_fit`` (the true fit misses by 5 to 6 sigma in
    one channel), the window alone 23 of 181 (too few samples for its long
    lags), the sum none of 171. The sum is conservative where the contact
    is quiet: on ``paper_fig5.yaml`` (16 seeds) the whitened error of the
    mean has a mean chi-square of 5.4 for 10 rows, against 12.8 with the
    calibration alone.

    The answer held after the flag falls is the contact's answer, from all its settled data (the
    block isolates once more when the flag falls, on the whole window). A new detection starts a
    new window. The instantaneous answers of the earlier updates stay available in a log, for the
    stability of the answer.

    Impacts are over long before the residuals settle, so the block also follows the **running
    impulse** (``observers.contacts.impulse``): the exact integral of the external generalized
    force, from the residuals and the observer's gains (``residual_gains``, per row), in blocks
    of a third of the settling time. While the flag is up, a burst of force is a run of blocks
    whose increment is beyond the ``1 - impulse_false_alarm`` quantile of its noise (looked back
    before the detection, which comes after the onset). A burst that ends (a quiet block) within
    ``IMPULSE_SPAN`` settling times of its start is an impact: it is isolated on its own impulse,
    from a block before its first active block to one after its last, as a mean force over that
    span, with the impulse's noise from the calibration (``increment_covariances``) and the
    floor; its point sigma is at least the profile of that fit over the body's surface
    (``ContactLocator.surface_spread``: an impulse is a few noise units of signal, where the local
    sigma is too optimistic). A second burst of the same detection (a bounce onto a neighbour, a second impact) is a
    new contact of the list, isolated on its own impulse; so is a burst that begins after the newest
    contact's settled answers, which is never that contact's impact (at the flag's fall such a burst
    is the contacts' release, and is dropped). A longer burst is a sustained contact, isolated on its
    settled window as above.

    Input ports: ``residuals`` (6+n, the observer's), ``joint_positions``
    (n, rad), ``base_attitude`` (4, quaternion of ``R_WB``),
    ``base_position`` (3, m, in W), ``contact`` (1, the detector's flag),
    ``detection_time`` (1, s).
    Output ports: ``status`` (1: ``STATUS``: 0 not run, 1 isolated,
    2 ambiguous, 3 no_fit); ``body`` (1, index into ``locator.bodies``: 0
    the base, i link i; -1 none); ``point_in_body`` (3, m, body frame),
    ``point_in_base`` (3, m, in B, at the measured joint angles of the
    update), ``point_in_world`` (3, m, in W at the measured base pose),
    ``force_in_world`` (3, N, the mean force over the window; an impact's: its impulse over the
    span it was isolated on, ``window``): NaN unless
    isolated; ``chi2`` (1, the best body's mismatch
    squared in noise units), ``margin`` (1, the runner-up's, in noise
    standard deviations), ``point_sigma`` (1, m, largest standard deviation
    of the point along the surface), ``window`` (1, s of data averaged),
    ``answer_time`` (1, s: when this answer was computed; -1 before any);
    ``candidate_bodies`` (b, the bodies of an ambiguous answer best first,
    or the isolated body; -1 pads), ``candidate_points_in_world`` (3b, m),
    ``candidate_margins`` (b); ``noise_covariance`` ((3+n)^2, the
    covariance of the mean rows the last answer used, row-major);
    ``noise_covariance_all`` ((6+n)^2: of all rows, the noise of the mean the last answer was
    computed from, once the calibration of all rows is done, whichever rows the answer used;
    NaN before. The pair fit adds ``PAIR_FORCE_ROWS_RELATIVE`` of the force rows' magnitude to
    their noise on top of it).

    Several contacts (``max_contacts`` > 1, ``surface_fit``): once the newest contact of a
    detection has a fit, a change test (``_test_change``) asks, over blocks of ``change_block``
    s (default: the settling time), whether the contacts found so far, at their points and with
    their forces refitted, still explain the mean residuals within the noise (false-alarm
    probability ``change_false_alarm`` per block with the noise covariance known; with it estimated
    from 1.5 s of calibration the tails are heavier: measured on a held push, the design 1e-4 a
    block is about 2e-3, see the guide's "How long to calibrate"). When they do not, a new contact has begun: its
    window starts then, and it is isolated with the earlier ones held as known
    (``ContactLocator.isolate(known=...)``: their points ride on their bodies, their forces are
    fitted with the new one's). A contact whose refitted force falls within the noise has ended;
    all end when the detector's flag falls. A new contact that the others explain on its own
    window (at least a block of it; an ambiguous one held at its best point) was a false change
    and is taken back. Two contacts that begin at
    once are judged on a detection's first data (``_at_once``: the pair fit against one contact).
    The answer ports above
    follow the newest contact; ``contacts`` (``max_contacts`` x (25 + b), row-major) lists them
    all, one row each: ``CONTACT``'s fields (status; body and point of the best fit, also when
    ambiguous, -1 and NaN before one; point in W; force in W, fitted jointly with the others on
    the newest window's mean; ``point_sigma``; margin; start, s, when it was detected; end, s,
    -1 while it acts; ``force_sigma``, N, the largest standard deviation of that force, inf
    where the points leave it unobserved; ``point_covariance``, m^2, the point's covariance in
    the body frame (xx, xy, xz, yy, yz, zz; NaN unless isolated on one contact's own fit);
    ``own_force_in_world``, N, its force as fitted while it was the newest, on its own window:
    what a fit that holds it linearises its point's uncertainty at (the joint fit's force of two
    contacts on neighbouring links can be undetermined, and it fed back: on the paper robot a
    held 12 N push grew to 1000 N in three updates, and every later fit was ambiguous);
    unused rows have status 0 and start NaN), then the bodies of its answer
    (ambiguous: the candidates, isolated: its body; -1 pads); ``contact_count`` (1: rows
    isolated or ambiguous); ``change_test_counts`` (2: the change test's blocks tested and
    alarms raised since the start, against which its design ``change_false_alarm`` can be
    checked on runs whose contacts are known).
    """

    def __init__(self, locator: ContactLocator, sample_period: float, residual_gain: float,
                 calibration_window=(0.5, 2.0), method: str = "surface_fit", settling_time: float = 0.15,
                 period: float = 0.05,
                 noise_bandwidth: float = 0.15, noise_shrinkage: float = 0.5, noise_floor: float = 1e-4,
                 relative_noise_floor: float = 1e-4, max_contacts: int | None = None,
                 change_false_alarm: float = 1e-4, change_block: float | None = None,
                 count_false_alarm: float = 1e-3, pair_trigger: float = 0.01, pair_period: float = 0.25,
                 residual_gains=None, impulse_false_alarm: float = 1e-4):
        super().__init__()
        self.set_name("contact_isolator")
        if method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {method!r}")
        if method == "decoupled" and locator.fit_rows() != "decoupled":
            raise ValueError(f"method 'decoupled' (Sect. 5.2) needs 3 joints or more (3 + n decoupled rows for a "
                             f"contact's {SURFACE_PARAMETERS} unknowns), this robot has {locator.dynamics.n}: "
                             f"use surface_fit or all_residuals")
        if not residual_gain > 0:
            raise ValueError(f"residual_gain must be positive (1/s), got {residual_gain}")
        if not sample_period > 0 or not period >= sample_period:
            raise ValueError(f"need sample_period > 0 and period >= sample_period, got {sample_period}, {period}")
        start, end = calibration_window
        if not 0 <= start < end:
            raise ValueError(f"calibration_window must be [start, end) with 0 <= start < end, got {calibration_window}")
        self.locator, self.method = locator, method
        self.sample_period, self.period, self.settling_time = sample_period, period, settling_time
        self._every = max(1, int(round(period / sample_period)))
        self._window = (start, end)
        self._bandwidth = max(0, int(round(noise_bandwidth / sample_period)))
        self._shrinkage, self._floor, self._relative_floor = noise_shrinkage, noise_floor, relative_noise_floor
        most = locator.max_known_contacts("all") + 1 if method == "surface_fit" else 1  # only surface_fit holds known contacts
        max_contacts = most if max_contacts is None else int(max_contacts)
        if not 1 <= max_contacts <= most:
            raise ValueError(f"max_contacts must be in [1, {most}] ({6 + locator.dynamics.n} residual rows: each "
                             f"contact takes 3, the newest 5, and one must be left over), got {max_contacts}")
        if not 0 < change_false_alarm < 1:
            raise ValueError(f"change_false_alarm must be in (0, 1), got {change_false_alarm}")
        self.max_contacts, self.change_false_alarm = max_contacts, change_false_alarm
        for name, value in (("count_false_alarm", count_false_alarm), ("pair_trigger", pair_trigger)):
            if not 0 < value < 1:
                raise ValueError(f"{name} must be in (0, 1), got {value}")
        if not pair_period >= sample_period:
            raise ValueError(f"pair_period must be at least the sample period {sample_period} s, got {pair_period}")
        self.count_false_alarm, self.pair_trigger, self.pair_period = count_false_alarm, pair_trigger, pair_period
        self._block = max(2, int(round((settling_time if change_block is None else change_block) / sample_period)))
        n = locator.dynamics.n
        m, b = 3 + n, len(locator.bodies)
        self._n, self._m, self._b = n, m, b
        self._M = 6 + n  # all rows: stored, so that fits that need the force rows can have them
        # The locator holds no mutable state; its dynamics queries use this block's workspace,
        # kept in the Context (observers.scratch).
        self._workspace = locator.dynamics.declare_workspace(self)
        self._capacity = int(np.ceil((end - start) / sample_period)) + 1
        self._window_capacity = int(np.ceil(WINDOW_SCATTER_SPAN / sample_period))
        self._lag = 1.0 - np.exp(-residual_gain * sample_period)  # the residuals' first-order filter per sample
        gains = np.full(6 + n, float(residual_gain)) if residual_gains is None else np.asarray(residual_gains, float)
        if gains.shape != (6 + n,) or not np.all(gains > 0):
            raise ValueError(f"residual_gains must be {6 + n} positive gains (1/s), got {residual_gains}")
        if not 0 < impulse_false_alarm < 1:
            raise ValueError(f"impulse_false_alarm must be in (0, 1), got {impulse_false_alarm}")
        self._gains, self.impulse_false_alarm = gains, impulse_false_alarm
        # The running impulse, in blocks of one time constant: an impact is a burst of a few of them.
        self._impulse_block = max(1, int(round(settling_time / IMPULSE_BLOCKS_PER_SETTLING / sample_period)))
        block_time = self._impulse_block * sample_period
        self._impact_blocks = max(1, int(np.ceil(IMPULSE_SPAN * settling_time / block_time - 1e-9)))
        self._span_blocks = self._impact_blocks + 2 * IMPULSE_EDGE_BLOCKS + IMPULSE_QUIET_BLOCKS
        self._history = self._span_blocks + IMPULSE_HISTORY_BLOCKS
        self._entry = 1 + (6 + n) + n  # a block boundary: [t; running impulse; the block's joint angles]
        self.residuals_port = self.DeclareVectorInputPort("residuals", 6 + n)
        self.joint_positions_port = self.DeclareVectorInputPort("joint_positions", n)
        self.base_attitude_port = self.DeclareVectorInputPort("base_attitude", 4)
        self.base_position_port = self.DeclareVectorInputPort("base_position", 3)
        self.contact_port = self.DeclareVectorInputPort("contact", 1)
        self.detection_time_port = self.DeclareVectorInputPort("detection_time", 1)
        # One state group per quantity.
        group = self.DeclareDiscreteState
        self._calibration_rows = group(np.zeros(self._capacity * self._M))
        self._calibration_count = group(np.zeros(1))
        self._noise = group(np.full(m * m, np.nan))  # long-run covariance per sample; NaN until calibrated
        self._noise_all = group(np.full(self._M ** 2, np.nan))  # the same of all 6+n rows
        self._filtered_q = group(np.full(n, np.nan))  # joint angles through the residuals' filter
        self._window_detection = group(np.array([-1.0]))  # the detection the window belongs to
        self._window_count = group(np.zeros(1))
        self._window_residual_sum = group(np.zeros(6 + n))
        self._window_joint_sum = group(np.zeros(n))
        self._window_rows = group(np.zeros(self._window_capacity * self._M))  # ring of the last residuals
        # The running impulse (observers.contacts.impulse): [integral of the residuals; the previous
        # residuals; samples in the current block; blocks written; the block's sum of per-sample impulse
        # weights; their sum times the joint angles], its block boundaries (a ring of ``_entry`` each),
        # the covariances of its increments over 1.. blocks (all rows, from the calibration; NaN until
        # then), and its burst: [first active block, last active block, RUN kind].
        self._impulse = group(np.r_[np.zeros(2 * self._M), 0.0, 0.0, 0.0, np.zeros(n)])
        self._impulse_ring = group(np.full(self._history * self._entry, np.nan))
        self._impulse_noise = group(np.full(self._span_blocks * self._M ** 2, np.nan))
        self._burst = group(np.array([-1.0, -1.0, RUN["none"]]))
        self._answer = group(np.r_[0.0, -1.0, np.full(15, np.nan), 0.0, -1.0])
        self._candidates = group(np.r_[np.full(b, -1.0), np.full(4 * b, np.nan)])
        self._answer_noise = group(np.full(m * m, np.nan))
        self._answer_noise_all = group(np.full(self._M ** 2, np.nan))  # of all rows, once calibrated
        # Several contacts: the reported list, the newest's index and start, and the change test's block.
        # A contact's row: CONTACT's fields, then the bodies of its answer (ambiguous: the candidates within
        # the margin, best first; isolated: its body; -1 pads).
        self._slot = CONTACT_SIZE + b
        self._empty = np.r_[_EMPTY_CONTACT, np.full(b, -1.0)]
        self._contacts = group(np.tile(self._empty, max_contacts))
        # [episode's detection, newest index, newest start, 1 if the first two came at once, last pair search]
        self._sequence = group(np.array([-1.0, -1.0, -1.0, 0.0, -np.inf]))
        self._change_block = group(np.zeros(1 + (6 + n) + n))  # [count; residual sum; joint sum]
        self._quiet = group(np.zeros(max_contacts))  # per contact, the blocks running its force was within the noise
        self._change_counts = group(np.zeros(2))  # [blocks tested, alarms]: the change test's false-alarm record
        # The newest contact's row as its answer stood when the block under test began: the answer a change
        # in that block leaves (the updates during the block saw the new contact's onset).
        self._before_block = group(self._empty.copy())
        self.DeclarePeriodicDiscreteUpdateEvent(sample_period, 0.0, self._update)
        for name, (lo, hi) in ANSWER.items():
            self.DeclareVectorOutputPort(name, hi - lo, self._slice(self._answer, lo, hi),
                                         prerequisites_of_calc={self.discrete_state_ticket(self._answer)})
        for name, (lo, hi) in {"candidate_bodies": (0, b), "candidate_points_in_world": (b, 4 * b),
                               "candidate_margins": (4 * b, 5 * b)}.items():
            self.DeclareVectorOutputPort(name, hi - lo, self._slice(self._candidates, lo, hi),
                                         prerequisites_of_calc={self.discrete_state_ticket(self._candidates)})
        self.DeclareStateOutputPort("noise_covariance", self._answer_noise)
        self.DeclareStateOutputPort("noise_covariance_all", self._answer_noise_all)
        self.contacts_port = self.DeclareStateOutputPort("contacts", self._contacts)
        self.change_test_counts_port = self.DeclareStateOutputPort("change_test_counts", self._change_counts)
        self.contact_count_port = self.DeclareVectorOutputPort(
            "contact_count", 1, self._count, prerequisites_of_calc={self.discrete_state_ticket(self._contacts)})

    def _slice(self, group, lo, hi):
        def calc(context, output):
            output.SetFromVector(context.get_discrete_state(group).get_value()[lo:hi])
        return calc

    def calibrated_noise(self, context) -> np.ndarray | None:
        """The long-run covariance per sample of the decoupled rows, once calibrated."""
        x = context.get_discrete_state(self._noise).get_value()
        return None if np.isnan(x[0]) else x.reshape(self._m, self._m)

    # -- the update, in its steps ---------------------------------------------------------
    def _update(self, context, state) -> None:
        t = context.get_time()
        residuals = self.residuals_port.Eval(context)
        noise = self._calibrate(context, state, t, residuals)
        q_now, q = self._filter_joint_angles(context, state)
        boundary = self._track_impulse(state, t, residuals, q_now)
        if self.contact_port.Eval(context)[0] >= 0.5:
            self._newest_start(context, state)
            if boundary and self._follow_burst(context, state, t, q_now, noise):
                return  # an impact ended and was isolated on its impulse
            if state.get_vector(self._burst).get_value()[2] == RUN["impact"]:
                return  # the newest contact was an impact, and is over: its answer stands
            if self._test_change(context, state, t, residuals, q, noise):
                return  # a new contact: its window starts a settling time from now
            start = state.get_vector(self._sequence).get_value()[2]
            if not self._accumulate(context, state, t, residuals, q, noise, start):
                return
        else:
            self._end_contacts(context, state, t)
            kind = state.get_vector(self._burst).get_value()[2]
            if kind != RUN["none"]:
                # The flag fell: a burst still open is over now (an impact whose tail the flag cut short).
                # A burst that began after the newest contact's settled answers and runs into the flag's fall is
                # the contacts' release (the arm springing back), not an impact of that contact.
                impact = kind == RUN["impact"] or (kind == RUN["acting"] and self._burst_after_answer(state) is None
                                                   and self._close_burst(context, state, t, q_now, noise,
                                                                         self._blocks_written(state) - 1))
                state.get_mutable_vector(self._burst).SetFromVector([-1.0, -1.0, RUN["none"]])
                if impact:
                    return
            # The flag fell: one last isolation on the whole window, if the last answer did not use it all.
            count = context.get_discrete_state(self._window_count).get_value()[0]
            used = context.get_discrete_state(self._answer).get_value()[ANSWER["window"][0]]
            if count == 0 or round(used / self.sample_period) >= count:
                return
            self._isolate(context, state, t, q_now if np.all(np.isfinite(q_now)) else q, noise, final=True)
            return
        self._isolate(context, state, t, q_now if np.all(np.isfinite(q_now)) else q, noise)

    # -- impacts: the running impulse -------------------------------------------------------
    def _track_impulse(self, state, t, residuals, q_now) -> bool:
        """Advance the running impulse ``I`` (``observers.contacts.impulse``) by this sample; at the end
        of a block, store ``[t, I, q]``. Returns whether a block ended.

        ``q``: the block's joint angles weighted by each sample's impulse (its increment's moment and
        joint rows): where the block's force acted. An impact lasts a few samples of a block, and the
        arm may still swing from an earlier one: the map of its impulse is the one at those samples.
        A sample with NaN rows holds the previous value there (the integral must not break)."""
        M = self._M
        x = state.get_vector(self._impulse).get_value().copy()
        previous = x[M:2 * M]
        r = np.where(np.isfinite(residuals), residuals, previous)
        increment = sample_increment(r, previous, self.sample_period, self._gains)
        x[:M] += increment
        x[M:2 * M] = r
        x[2 * M] += 1
        if np.all(np.isfinite(q_now)):
            weight = np.linalg.norm(increment[3:])
            x[2 * M + 2] += weight
            x[2 * M + 3:] += weight * q_now
        ended = x[2 * M] >= self._impulse_block
        if ended:
            x[2 * M] = 0
            k = int(x[2 * M + 1])
            x[2 * M + 1] += 1
            q_block = x[2 * M + 3:] / x[2 * M + 2] if x[2 * M + 2] > 0 else q_now
            x[2 * M + 2:] = 0.0
            ring = state.get_vector(self._impulse_ring).get_value().copy()
            slot = (k % self._history) * self._entry
            ring[slot:slot + self._entry] = np.r_[t, x[:M], q_block]
            state.get_mutable_vector(self._impulse_ring).SetFromVector(ring)
        state.get_mutable_vector(self._impulse).SetFromVector(x)
        return bool(ended)

    def _blocks_written(self, state) -> int:
        return int(state.get_vector(self._impulse).get_value()[2 * self._M + 1])

    def _boundary(self, state, k: int):
        """Block boundary ``k``: ``(t, I, q)``, or None when it is gone from the ring (or not written)."""
        if not 0 <= k < self._blocks_written(state) or k < self._blocks_written(state) - self._history:
            return None
        slot = (k % self._history) * self._entry
        e = state.get_vector(self._impulse_ring).get_value()[slot:slot + self._entry]
        if not np.all(np.isfinite(e[1:1 + self._M])):
            return None
        return e[0], e[1:1 + self._M], e[1 + self._M:]

    def _impulse_fit_rows(self, state, noise):
        """The rows an impact's fit uses (as a first contact's) and the first of them; None before calibration."""
        table = state.get_vector(self._impulse_noise).get_value()
        rows, fit_noise = self._rows_for(state, 0, noise)
        if noise is None or fit_noise is None or np.isnan(table[0]):
            return None
        return rows, 3 if rows == "decoupled" else 0, table.reshape(self._span_blocks, self._M, self._M)

    def _increment_floor(self, value: np.ndarray, duration: float) -> np.ndarray:
        """The floor on the diagonal of an increment's covariance (the window's, over ``duration`` s)."""
        m = len(value)
        return ((self._floor * duration) ** 2 + (self._relative_floor * np.linalg.norm(value)) ** 2 / m) * np.eye(m)

    def _active(self, state, table, first: int, k: int) -> bool | None:
        """Is block ``k`` (boundaries ``k - 1`` to ``k``) a burst of force? Its increment of ``I`` beyond
        the ``1 - impulse_false_alarm`` quantile of its noise. None when its boundaries are gone."""
        a, b = self._boundary(state, k - 1), self._boundary(state, k)
        if a is None or b is None:
            return None
        d = (b[1] - a[1])[first:]
        C = table[0][first:, first:] + self._increment_floor(d, b[0] - a[0])
        return bool(d @ np.linalg.solve(C, d) > chi2_quantile(1.0 - self.impulse_false_alarm, len(d)))

    def _follow_burst(self, context, state, t, q_now, noise) -> bool:
        """At a block's end, with the flag up: follow the burst of force the running impulse shows.

        A burst starts at an active block (and, looked back, the active blocks before it: the
        detection comes after the onset); it lasts while blocks are active. One that ends (two
        quiet blocks) within ``IMPULSE_SPAN`` settling times of its start is an impact: isolated on
        its own impulse (``_close_burst``). Longer, it is a sustained contact, which the settled
        window isolates. A burst after an impact of the same detection is a new contact of the
        list (and one after the newest contact's settled answers, ``_close_burst``). Returns whether
        an impact was isolated now."""
        fit = self._impulse_fit_rows(state, noise)
        if fit is None:
            return False
        _, first, table = fit
        k = self._blocks_written(state) - 1
        burst = state.get_vector(self._burst).get_value().copy()
        active = self._active(state, table, first, k)
        if burst[2] in (RUN["none"], RUN["impact"]):
            if not active:
                return False
            start = k
            while start - 1 > k - self._history + 1 and self._active(state, table, first, start - 1):
                start -= 1
            if burst[2] == RUN["impact"]:
                self._new_contact(state, t)
            state.get_mutable_vector(self._burst).SetFromVector([start, k, RUN["acting"]])
            return False
        if active:
            burst[1] = k
        if burst[2] == RUN["acting"] and burst[1] - burst[0] + 1 > self._impact_blocks:
            burst[2] = RUN["sustained"]
        state.get_mutable_vector(self._burst).SetFromVector(burst)
        if k - burst[1] < IMPULSE_QUIET_BLOCKS:
            return False
        if burst[2] == RUN["sustained"]:
            state.get_mutable_vector(self._burst).SetFromVector([-1.0, -1.0, RUN["none"]])
            return False
        return self._close_burst(context, state, t, q_now, noise, k)

    def _new_contact(self, state, t) -> None:
        """A new contact of the list, detected at ``t`` (after an impact of the same detection). With
        the list full, the oldest contact that has ended makes room (the rows after it move up)."""
        sequence = state.get_vector(self._sequence).get_value().copy()
        rows = self._rows(state)
        if int(sequence[1]) + 1 >= self.max_contacts:
            ended = np.flatnonzero(rows[:, CONTACT["end"][0]] >= 0)
            if len(ended):
                rows[ended[0]:-1] = rows[ended[0] + 1:].copy()
                quiet = state.get_vector(self._quiet).get_value().copy()
                quiet[ended[0]:-1], quiet[-1] = quiet[ended[0] + 1:].copy(), 0.0
                state.get_mutable_vector(self._quiet).SetFromVector(quiet)
                sequence[1] -= 1
        newest = min(int(sequence[1]) + 1, self.max_contacts - 1)
        rows[newest] = self._empty
        rows[newest, CONTACT["start"][0]] = t
        sequence[1:4] = [newest, t, 0.0]
        state.get_mutable_vector(self._sequence).SetFromVector(sequence)
        state.get_mutable_vector(self._contacts).SetFromVector(rows.ravel())
        state.get_mutable_vector(self._before_block).SetFromVector(self._empty)

    def _burst_after_answer(self, state) -> float | None:
        """When the burst began (s), if after the newest listed contact had answers from its settled
        window: another event than that contact (its impact's burst starts before its detection,
        looked back), which must not overwrite its answer; else None."""
        burst = state.get_vector(self._burst).get_value()
        onset = self._boundary(state, int(burst[0]) - 1) if burst[0] >= 1 else None
        rows = self._rows(state)
        newest = int(state.get_vector(self._sequence).get_value()[1])
        if onset is None or newest < 0 or rows[newest, CONTACT["status"][0]] == 0:
            return None
        return onset[0] if onset[0] >= rows[newest, CONTACT["start"][0]] + self.settling_time - 1e-9 else None

    def _close_burst(self, context, state, t, q_now, noise, last: int) -> bool:
        """The burst is over (at block ``last``): isolate it as an impact, on the increment of the
        running impulse from a block before its first active block to a block after its last (at
        most ``last``), with that increment's noise (``increment_covariances``) and the floor.
        Joint angles: the blocks' own (where their impulse acted), weighted by their increments.
        A burst that began after the newest contact's settled answers is a new contact of the list
        (two in sequence, seed 47, case 8: a burst after both pushes ended was isolated into the
        second push's row, and took its isolated answer back). Returns whether it did."""
        fit = self._impulse_fit_rows(state, noise)
        burst = state.get_vector(self._burst).get_value()
        if fit is None or burst[2] != RUN["acting"]:
            return False
        onset = self._burst_after_answer(state)  # read before the burst's state is closed below
        _, first, table = fit
        lo = int(burst[0]) - 1 - IMPULSE_EDGE_BLOCKS
        hi = min(int(burst[1]) + IMPULSE_EDGE_BLOCKS, last)
        while self._boundary(state, lo) is None and lo < int(burst[0]) - 1:
            lo += 1
        a, b = self._boundary(state, lo), self._boundary(state, hi)
        state.get_mutable_vector(self._burst).SetFromVector([-1.0, -1.0, RUN["impact"]])
        if a is None or b is None or hi <= lo:
            return False
        duration = b[0] - a[0]
        # The joint angles the impulse's map is taken at: the blocks' own, weighted by their increments.
        weights, angles, blocks = [], [], []
        for k in range(lo + 1, hi + 1):
            e0, e1 = self._boundary(state, k - 1), self._boundary(state, k)
            weights.append(np.linalg.norm((e1[1] - e0[1])[first:]))
            angles.append(e1[2])
            if self._active(state, table, first, k):  # a block of the burst's own: its mean force, for _hits_within
                block = (e1[1] - e0[1]) / (e1[0] - e0[0])
                blocks.append((block, angles[-1], table[0][first:, first:] / (e1[0] - e0[0]) ** 2
                               + self._increment_floor(block[first:], 1.0)))
        weights = np.asarray(weights)
        q_mean = weights @ np.array(angles) / weights.sum() if weights.sum() > 0 else 0.5 * (a[2] + b[2])
        mean = (b[1] - a[1]) / duration  # the mean generalized force over the burst
        C = span_covariance(table, hi - lo)[first:, first:] / duration ** 2
        impact = dict(count=duration / self.sample_period, mean=mean, q=q_mean,
                      covariance=C + self._increment_floor(mean[first:], 1.0), blocks=blocks, end=b[0],
                      covariance_all=span_covariance(table, hi - lo) / duration ** 2 + self._increment_floor(mean, 1.0))
        if onset is not None:  # its own row, opened only once there is an impulse to isolate into it
            self._new_contact(state, onset)
        self._isolate(context, state, t, q_now if np.all(np.isfinite(q_now)) else b[2], noise, impact=impact)
        rows_ = self._rows(state)
        newest = int(state.get_vector(self._sequence).get_value()[1])
        rows_[newest, CONTACT["end"][0]] = b[0]
        state.get_mutable_vector(self._contacts).SetFromVector(rows_.ravel())
        return True

    # -- several contacts ------------------------------------------------------------------
    def _count(self, context, output) -> None:
        status = self._rows(context.get_discrete_state())[:, CONTACT["status"][0]]
        output.SetAtIndex(0, float(np.sum((status == STATUS["isolated"]) | (status == STATUS["ambiguous"]))))

    def _rows(self, state) -> np.ndarray:
        return state.get_vector(self._contacts).get_value().reshape(self.max_contacts, self._slot).copy()

    def _newest_start(self, context, state) -> float:
        """The start of the newest contact of this detection's episode; a new detection starts a new list."""
        detected = self.detection_time_port.Eval(context)[0]
        sequence = context.get_discrete_state(self._sequence).get_value()
        if sequence[0] == detected:
            return sequence[2]
        rows = np.tile(self._empty, (self.max_contacts, 1))
        rows[0, CONTACT["start"][0]] = detected
        state.get_mutable_vector(self._contacts).SetFromVector(rows.ravel())
        state.get_mutable_vector(self._sequence).SetFromVector([detected, 0.0, detected, 0.0, -np.inf])
        state.get_mutable_vector(self._change_block).SetFromVector(np.zeros(1 + 6 + 2 * self._n))
        state.get_mutable_vector(self._quiet).SetFromVector(np.zeros(self.max_contacts))
        state.get_mutable_vector(self._before_block).SetFromVector(self._empty)
        kind = state.get_vector(self._burst).get_value()[2]
        if kind == RUN["impact"]:  # an earlier detection's impact: this detection starts afresh
            state.get_mutable_vector(self._burst).SetFromVector([-1.0, -1.0, RUN["none"]])
        return detected

    def _known(self, rows, newest: int, during: float | None = None) -> list:
        """Indices of the contacts with a fitted point before ``newest`` (and ``newest`` itself when
        ``during`` is None) that act now, or (``during``: a start time) that acted after it."""
        end, body = CONTACT["end"][0], CONTACT["body"][0]
        last = newest if during is None else newest - 1
        return [k for k in range(last + 1) if rows[k, body] >= 0
                and (rows[k, end] < 0 if during is None else (rows[k, end] < 0 or rows[k, end] > during))]

    @staticmethod
    def _known_contacts(rows, indices, R_WB=None) -> tuple:
        """The listed contacts ``indices`` as ``KnownContact``s: with ``R_WB`` (the base attitude),
        with their point sigma and last force, so that fits holding them count the points' own
        uncertainty (an ambiguous contact's point, NaN sigma, is known to within its body)."""
        lo, hi = CONTACT["point_in_body"]
        out = []
        for k in indices:
            force = rows[k, slice(*CONTACT["own_force_in_world"])]
            if not np.all(np.isfinite(force)):
                force = rows[k, slice(*CONTACT["force_in_world"])]
            sigma = rows[k, CONTACT["point_sigma"][0]]
            if rows[k, CONTACT["status"][0]] != STATUS["isolated"]:
                sigma = np.inf
            upper = rows[k, slice(*CONTACT["point_covariance"])]
            covariance = None
            if np.all(np.isfinite(upper)):
                covariance = np.zeros((3, 3))
                covariance[_UPPER] = upper
                covariance = covariance + np.triu(covariance, 1).T
            out.append(KnownContact(int(rows[k, CONTACT["body"][0]]), rows[k, lo:hi].copy(),
                                    *(() if R_WB is None else (float(sigma), R_WB.T @ force, covariance))))
        return tuple(out)

    def _test_change(self, context, state, t, residuals, q, noise) -> bool:
        """The change test: does the set of contacts still explain the residuals? Returns whether a
        new contact started now.

        Over blocks of ``change_block`` s (non-overlapping), the mean residuals are fitted by the
        forces of the contacts that act (at their points, as ``ContactLocator.contact_forces``)
        with the noise of a mean of that many samples (as the window's: calibration plus the
        window's own scatter, and the floor). Unexplained: its chi2 beyond the ``1 -
        change_false_alarm`` quantile of a chi-square with the rows less 3 per contact: a new
        contact, which starts a new window (its isolation holds the others as known). The points'
        own uncertainty counts as noise (``ContactLocator.held_point_covariance``). A contact
        whose force falls within the same quantile of a chi-square with 3 dof for two blocks
        running has ended (at the first of them).
        """
        if self.max_contacts == 1 or noise is None:
            return False
        sequence = state.get_vector(self._sequence).get_value()
        newest, start = int(sequence[1]), sequence[2]
        rows = self._rows(state)
        if rows[newest, CONTACT["body"][0]] < 0 or rows[newest, CONTACT["status"][0]] not in (
                STATUS["isolated"], STATUS["ambiguous"]) or not (np.all(np.isfinite(residuals)) and np.all(np.isfinite(q))):
            return False  # the newest contact has no fit within the noise yet: nothing to test against
        if newest == 0 and sequence[4] < start and self._pair_question_open(state, t):
            return False  # two at once or not is the pair search's to answer first (it runs on a full block)
        block = state.get_vector(self._change_block).get_value().copy()
        block[0] += 1
        block[1:7 + self._n] += residuals
        block[7 + self._n:] += q
        if block[0] < self._block:
            state.get_mutable_vector(self._change_block).SetFromVector(block)
            return False
        state.get_mutable_vector(self._change_block).SetFromVector(np.zeros_like(block))
        count = block[0]
        mean, q_mean = block[1:7 + self._n] / count, block[7 + self._n:] / count
        active = self._known(rows, newest)
        if not active:
            return False
        workspace = self._workspace.Eval(context)
        # The rows a new contact would be fitted on with these held: it must be overdetermined on the
        # rows tested, or it hides in the held forces' span (two held on the 10 decoupled rows leave 4).
        fit_rows, fit_noise = self._rows_for(state, min(len(active), self.locator.max_known_contacts("all")), noise)
        if fit_noise is None:
            fit_rows, fit_noise = self._rows_for(state, len(active) - 1, noise)
        if fit_noise is None:
            return False
        covariance = self._window_covariance(state, count, mean, fit_noise, fit_rows)
        R_WB = rotation_matrix(self.base_attitude_port.Eval(context))
        fit = self.locator.contact_forces(mean, q_mean, self._known_contacts(rows, active, R_WB), covariance, workspace,
                                          fit_rows)
        # Ends: a force within the noise, two blocks running (judged at the points as they are: a zero force
        # has no point error to carry).
        forces = self.locator.contact_forces(mean, q_mean, self._known_contacts(rows, active), covariance, workspace,
                                             fit_rows)
        ended = chi2_quantile(1.0 - self.change_false_alarm, 3)
        quiet = state.get_vector(self._quiet).get_value().copy()
        for k, index in enumerate(active):
            quiet[index] = quiet[index] + 1 if forces.significance(k) < ended else 0
            if quiet[index] >= 2:
                rows[index, CONTACT["end"][0]] = t - 2 * count * self.sample_period
        state.get_mutable_vector(self._quiet).SetFromVector(quiet)
        changed = fit.chi2 > chi2_quantile(1.0 - self.change_false_alarm, max(1, fit.dof))
        counts = state.get_vector(self._change_counts).get_value()
        state.get_mutable_vector(self._change_counts).SetFromVector(counts + [1.0, float(changed)])
        acting = len(self._known(rows, newest))
        before = state.get_vector(self._before_block).get_value().copy()
        state.get_mutable_vector(self._before_block).SetFromVector(rows[newest])
        if changed and newest + 1 < self.max_contacts and acting < self.max_contacts \
                and self._rows_for(state, acting, noise)[1] is not None:
            if before[CONTACT["status"][0]] > 0:  # its answer from before the block, keeping what ended since
                before[CONTACT["end"][0]] = rows[newest, CONTACT["end"][0]]
                rows[newest] = before
            newest += 1
            rows[newest] = self._empty
            rows[newest, CONTACT["start"][0]] = t
            # The first two's flag stays: were they at once, a taken-back change leaves them a pair.
            state.get_mutable_vector(self._sequence).SetFromVector([sequence[0], newest, t, sequence[3], sequence[4]])
            state.get_mutable_vector(self._contacts).SetFromVector(rows.ravel())
            return True
        state.get_mutable_vector(self._contacts).SetFromVector(rows.ravel())
        return False

    def _end_contacts(self, context, state, t) -> None:
        """The detector's flag is down: every contact that still acts ends now."""
        rows = self._rows(state)
        open_ = (rows[:, CONTACT["end"][0]] < 0) & np.isfinite(rows[:, CONTACT["start"][0]])
        if open_.any():
            rows[open_, CONTACT["end"][0]] = t
            state.get_mutable_vector(self._contacts).SetFromVector(rows.ravel())

    def _calibrate(self, context, state, t, residuals):
        """Store the calibration window's rows; at its end, their long-run covariance. Returns it (or None)."""
        noise = context.get_discrete_state(self._noise).get_value()
        if not np.isnan(noise[0]):
            return noise.reshape(self._m, self._m)
        start, end = self._window
        count = int(context.get_discrete_state(self._calibration_count).get_value()[0])
        rows = context.get_discrete_state(self._calibration_rows).get_value()
        if start <= t < end:
            if count < self._capacity and np.all(np.isfinite(residuals[3:])):
                rows = rows.copy()
                rows[count * self._M:(count + 1) * self._M] = residuals
                state.get_mutable_vector(self._calibration_rows).SetFromVector(rows)
                state.get_mutable_vector(self._calibration_count).SetFromVector([count + 1])
            return None
        if t < end:
            return None
        if count < 2:
            raise RuntimeError("contact_isolator: fewer than two finite residual samples in the "
                               f"calibration window [{start}, {end}) s")
        rows = rows[:count * self._M].reshape(count, self._M)
        S = long_run_covariance(rows[:, 3:], self._bandwidth, self._shrinkage)
        state.get_mutable_vector(self._noise).SetFromVector(S.ravel())
        finite = rows[np.all(np.isfinite(rows), axis=1)]
        if len(finite) >= 2:  # else the force rows stay unavailable (NaN)
            S_all = long_run_covariance(finite, self._bandwidth, self._shrinkage)
            state.get_mutable_vector(self._noise_all).SetFromVector(S_all.ravel())
            table = increment_covariances(finite, self._bandwidth, self._shrinkage, self._impulse_block,
                                          self.sample_period, self._gains, self._span_blocks)
            state.get_mutable_vector(self._impulse_noise).SetFromVector(table.ravel())
        return S

    def _filter_joint_angles(self, context, state):
        """(measured, filtered) joint angles: the filtered ones are what this sample's residuals saw.

        The residuals are a first-order filter (gain ``residual_gain``, eq. 21) of the contact's
        generalized force, whose map changes as the arm moves under the force: averaged with the
        joint angles through the same filter (updated after use, as the residual of this sample saw
        the previous ones), they match to first order. With the raw angles, a wrist moving 2-3
        degrees in 0.3 s leaves 50 times the mismatch.
        """
        q_now = self.joint_positions_port.Eval(context)
        q_filtered = context.get_discrete_state(self._filtered_q).get_value()
        if np.all(np.isfinite(q_now)):
            following = q_now.copy() if np.isnan(q_filtered[0]) else q_filtered + self._lag * (q_now - q_filtered)
            state.get_mutable_vector(self._filtered_q).SetFromVector(following)
        return q_now, (q_now if np.isnan(q_filtered[0]) else q_filtered)

    def _accumulate(self, context, state, t, residuals, q, noise, detected) -> bool:
        """Add this sample to the newest contact's window (it started at ``detected``); whether to isolate now."""
        if t - detected < self.settling_time - 1e-12:
            return False
        if noise is None:
            start, end = self._window
            raise RuntimeError(f"contact_isolator: a contact was detected at {detected} s, before the end of the "
                               f"calibration window [{start}, {end}) s that measures the residual noise")
        if not (np.all(np.isfinite(residuals)) and np.all(np.isfinite(q))):
            return False  # a bad sample is left out of the mean
        value = context.get_discrete_state
        if value(self._window_detection).get_value()[0] != detected:  # a new contact: a new window
            count, residual_sum, joint_sum = 0, np.zeros(6 + self._n), np.zeros(self._n)
            ring = np.zeros(self._window_capacity * self._M)
            state.get_mutable_vector(self._window_detection).SetFromVector([detected])
        else:
            count = int(value(self._window_count).get_value()[0])
            residual_sum = value(self._window_residual_sum).get_value().copy()
            joint_sum = value(self._window_joint_sum).get_value().copy()
            ring = value(self._window_rows).get_value().copy()
        if count > 0:
            # The decay after the contact ends (and the weak ends of a varying force) would pull the mean
            # force down and carry little about the point: samples below KEEP_FRACTION of the mean are left out.
            mean = residual_sum[3:] / count
            if residuals[3:] @ mean < KEEP_FRACTION * (mean @ mean):
                return False
        slot = count % self._window_capacity
        ring[slot * self._M:(slot + 1) * self._M] = residuals
        for index, value_ in ((self._window_count, [count + 1]), (self._window_residual_sum, residual_sum + residuals),
                              (self._window_joint_sum, joint_sum + q), (self._window_rows, ring)):
            state.get_mutable_vector(index).SetFromVector(value_)
        return int(round((t - detected - self.settling_time) / self.sample_period)) % self._every == 0

    def _window_covariance(self, state, count, mean, noise, rows: str = "decoupled") -> np.ndarray:
        """Noise covariance of the window's mean ``rows`` (``noise``: the calibration's of those rows):
        (calibration + the window's scatter) / count + floor."""
        first = 3 if rows == "decoupled" else 0
        m = self._M - first
        kept = int(min(count, self._window_capacity))
        ring = state.get_vector(self._window_rows).get_value()[:kept * self._M].reshape(kept, self._M)[:, first:]
        if count > self._window_capacity:  # oldest first, for the lags
            ring = np.roll(ring, -int(count % self._window_capacity), axis=0)
        scatter = long_run_covariance(ring, self._bandwidth, self._shrinkage) if kept >= 2 else 0.0
        floor = self._floor ** 2 + (self._relative_floor * np.linalg.norm(mean[first:])) ** 2 / m
        return (noise + scatter) / count + floor * np.eye(m)

    def _rows_for(self, state, known: int, noise) -> tuple[str, np.ndarray | None]:
        """The rows a fit with ``known`` contacts held uses (``ContactLocator.fit_rows``), and their
        calibrated noise (None: not available yet)."""
        if self.locator.fit_rows(known) == "decoupled":
            return "decoupled", noise
        S = state.get_vector(self._noise_all).get_value()
        return "all", None if np.isnan(S[0]) else S.reshape(self._M, self._M)

    def _isolate(self, context, state, t, q_now, noise, impact=None, final: bool = False) -> None:
        """Isolate on the window's mean (or on an ``impact``'s mean force, ``_close_burst``); report
        points where their bodies are at ``q_now``."""
        quat, position = self.base_attitude_port.Eval(context), self.base_position_port.Eval(context)
        if not (np.all(np.isfinite(quat)) and np.all(np.isfinite(position))):
            return
        sequence = state.get_vector(self._sequence).get_value()
        newest, start = int(sequence[1]), sequence[2]
        rows = self._rows(state)
        # A detection's first contacts: one, or two that began at once (then isolated together).
        first_contacts = newest == 0 or (sequence[3] == 1 and newest == 1)
        # The contacts that acted during the newest one's window hold their points; their forces are fitted with it.
        known = [] if first_contacts else self._known(rows, newest, during=start)
        fit_rows, fit_noise = self._rows_for(state, len(known), noise)
        if fit_noise is None:
            return
        if impact is None:
            count = state.get_vector(self._window_count).get_value()[0]
            mean = state.get_vector(self._window_residual_sum).get_value() / count
            q_mean = state.get_vector(self._window_joint_sum).get_value() / count
            covariance = self._window_covariance(state, count, mean, fit_noise, fit_rows)
        else:  # the impulse's noise from the calibration, over the burst's span squared, and the floor
            count, mean, q_mean, covariance = impact["count"], impact["mean"], impact["q"], impact["covariance"]
        workspace = self._workspace.Eval(context)
        R = rotation_matrix(quat)
        known_contacts = self._known_contacts(rows, known, R)
        search_rows, search_covariance = fit_rows, covariance
        S_all = state.get_vector(self._noise_all).get_value()
        if known_contacts and fit_rows == "decoupled" and impact is None and not np.isnan(S_all[0]):
            # Each known force takes 3 rows: on the 10 decoupled rows of a 7-joint arm a new contact has 2
            # to spare, and its body a valley of points that fit alike. The force rows, with their own
            # calibrated noise, add 3 to the new point's search (the forces are still fitted on the rows
            # above, where the force rows' velocity-filter error would cost them accuracy).
            search_rows = "all"
            search_covariance = self._window_covariance(state, count, mean, S_all.reshape(self._M, self._M), "all")
        result = self.locator.isolate(mean, q_mean, search_covariance, self.method, workspace, known=known_contacts,
                                      rows=search_rows)
        if impact is None and not known_contacts and fit_rows == "decoupled":
            result = self._force_plausible(state, result, count, mean)
        split = False
        if impact is not None and result.status == "isolated":
            # An impulse is a few noise units of signal: its point is known to the profile of the fit
            # over the body's surface, wider there than the local sigma (ContactLocator.surface_spread).
            spread = self.locator.surface_spread(result, mean, q_mean, covariance, workspace, fit_rows)
            sigma = max(result.point_sigma_m, spread)
            result = dataclasses.replace(result, point_sigma_m=sigma,
                                         point_covariance=widened_covariance(result.point_covariance, sigma))
        if impact is not None:
            result, split = self._hits_within(result, impact["blocks"], fit_rows, workspace)

        def in_world(body, point_in_body):
            X = self.locator.dynamics.body_pose_in_base(q_now, self.locator.bodies[body], workspace)
            in_base = X.rotation().matrix() @ point_in_body + X.translation()
            return in_base, R @ in_base + position

        isolated = result.status == "isolated"
        point_in_base, point_in_world = in_world(result.body, result.point_in_body) if isolated else (
            np.full(3, np.nan), np.full(3, np.nan))
        state.get_mutable_vector(self._answer).SetFromVector(np.r_[
            STATUS[result.status], result.body, result.point_in_body, point_in_base, point_in_world,
            R @ result.force_in_base, result.chi2, result.margin, result.point_sigma_m, count * self.sample_period, t])
        listed = result.ambiguous if result.status == "ambiguous" else result.candidates[:1] if isolated else ()
        b = self._b
        candidates = np.r_[np.full(b, -1.0), np.full(4 * b, np.nan)]
        for k, c in enumerate(listed):
            candidates[k] = c.body
            candidates[b + 3 * k:b + 3 * k + 3] = in_world(c.body, c.point_in_body)[1]
            candidates[4 * b + k] = np.sqrt(max(c.chi2 - result.chi2, 0.0))
        state.get_mutable_vector(self._candidates).SetFromVector(candidates)
        decoupled = covariance if fit_rows == "decoupled" else covariance[3:, 3:] if impact is not None else \
            self._window_covariance(state, count, mean, noise)
        state.get_mutable_vector(self._answer_noise).SetFromVector(decoupled.ravel())
        # All rows' noise of the mean answered, whichever rows the answer used: the two-at-once label needs
        # it where one contact was answered as well as where two were.
        all_rows = covariance if fit_rows == "all" else search_covariance if search_rows == "all" else \
            impact["covariance_all"] if impact is not None else None
        if all_rows is None and not np.isnan(S_all[0]):
            all_rows = self._window_covariance(state, count, mean, S_all.reshape(self._M, self._M), "all")
        state.get_mutable_vector(self._answer_noise_all).SetFromVector(
            all_rows.ravel() if all_rows is not None else np.full(self._M ** 2, np.nan))
        if newest < 0:
            return
        if impact is not None and not known and (split or result.status == "no_fit") and newest + 2 <= self.max_contacts:
            # Two hits in one burst on two bodies (a bounce onto a neighbour within a block or two),
            # as its blocks show: the pair fit on the burst's impulse, all rows.
            found = self._two_contacts(mean, q_mean, impact["covariance_all"], workspace)
            if found is not None:
                pair, forces = found
                self._write_pair(rows, newest, pair, forces, start, in_world, R)
                rows[newest:newest + 2, CONTACT["end"][0]] = impact["end"]
                sequence = state.get_vector(self._sequence).get_value().copy()
                sequence[1] = newest + 1
                state.get_mutable_vector(self._sequence).SetFromVector(sequence)
                state.get_mutable_vector(self._contacts).SetFromVector(rows.ravel())
                return
        if first_contacts and impact is None and self.max_contacts >= 2:
            if self._at_once(state, t, final, rows, result, count, mean, q_mean, noise, workspace, in_world, R):
                return
            if newest == 1:  # two at once no longer: back to one
                rows[1] = self._empty
                state.get_mutable_vector(self._sequence).SetFromVector([sequence[0], 0.0, start, 0.0,
                                                                        state.get_vector(self._sequence).get_value()[4]])
            newest = 0
        self._report(state, rows, newest, known, result, mean, q_mean, covariance, workspace, in_world, R, fit_rows)

    def _hits_within(self, result: IsolationResult, blocks, rows: str, workspace) -> tuple[IsolationResult, bool]:
        """An impact's ``result`` (isolated or ``no_fit``), checked against its burst's own blocks
        (``(mean force, q, covariance)`` each): two hits within one burst sum into one impulse,
        whose one-point fit lands between them (two on one body), on one of two bodies, or nowhere.

        Each block is isolated on its own increment. Blocks isolated on the answer's body widen its
        ``point_sigma`` to the farthest of their points, less that block's own sigma (a single
        hit's blocks agree within their sigmas, and leave it). A block isolated on another body
        that the answer's point does not explain (its force refitted there, the chi2 beyond the
        ``fit_quantile`` quantile) makes the answer ``ambiguous`` between the bodies; with
        ``no_fit``, blocks isolated on two bodies. Either is returned with True: the burst carries
        two bodies' hits, for the pair fit. Blocks whose signal (their whitened mean) is under
        ``HIT_SHARE`` of the strongest block's are the burst's onset and tail, not a hit of their
        own: they move the summed impulse little, and their own fits, a few noise units from the
        floor, are the least reliable (with ideal sensors a 5 mN tail fits the base)."""
        if len(blocks) < 2 or result.status not in ("isolated", "no_fit"):
            return result, False
        answered = result.status == "isolated"
        held = (KnownContact(result.body, result.point_in_body),) if answered else ()
        sigma, bodies, offsets = result.point_sigma_m, set(), []
        first = 6 + self._n - len(blocks[0][2])
        signals = [np.linalg.norm(np.linalg.solve(np.linalg.cholesky(C), mean[first:])) for mean, _, C in blocks]
        strongest = max(signals)
        for (mean, q, covariance), signal in zip(blocks, signals):
            if signal < HIT_SHARE * strongest:
                continue
            block = self.locator.isolate(mean, q, covariance, self.method, workspace, rows=rows)
            if block.status != "isolated":
                continue
            if answered and block.body == result.body:
                offsets.append(block.point_in_body - result.point_in_body)
                sigma = max(sigma, np.linalg.norm(offsets[-1]) - block.point_sigma_m)
                continue
            if answered:
                at_answer = self.locator.contact_forces(mean, q, held, covariance, workspace, rows)
                if at_answer.chi2 <= chi2_quantile(self.locator.fit_quantile, max(1, at_answer.dof)):
                    continue  # the answer's point explains this block too
            bodies.add(block.body)
        if answered and bodies:
            listed = [c for c in result.candidates if c.body == result.body or c.body in bodies]
            return IsolationResult("ambiguous", result.body, result.body_name, chi2=result.chi2, margin=0.0,
                                   candidates=result.candidates, ambiguous=tuple(listed)), True
        if answered:
            covariance = widened_covariance(result.point_covariance, sigma, np.array(offsets) if offsets else None)
            return dataclasses.replace(result, point_sigma_m=sigma, point_covariance=covariance), False
        return result, len(bodies) >= 2

    def _force_plausible(self, state, result, count, mean):
        """``result``, or ``ambiguous`` where its isolated force contradicts the force rows.

        The first three residual rows of either observer are the external force itself (every
        point's Jacobian maps it there whole), which the decoupled fit leaves out because they
        read the base linear velocity. A wrong body that explains the moment and joint rows with
        an implausible force (thousands of N for a push of a few) shows there: its force differs
        from the rows' window mean beyond the ``fit_quantile`` quantile of a chi-square with 3
        dof, in their calibrated noise plus ``FORCE_ROWS_RELATIVE`` of the rows' own magnitude
        per axis. That allowance is needed: on the arms on a bus, the rows' calibrated noise alone
        (measured without a contact) made 13-17 % of the right answers fail, as the velocity
        filter's error grows with the push. So the check catches a force several times the
        measured one, not a modest mismatch, and only takes confidence away."""
        if result.status != "isolated":
            return result
        S_all = state.get_vector(self._noise_all).get_value()
        if np.isnan(S_all[0]):
            return result
        C = self._window_covariance(state, count, mean, S_all.reshape(self._M, self._M), "all")[:3, :3]
        C = C + (FORCE_ROWS_RELATIVE * np.linalg.norm(mean[:3])) ** 2 * np.eye(3)
        d = result.force_in_base - mean[:3]
        if d @ np.linalg.solve(C, d) <= chi2_quantile(self.locator.fit_quantile, 3):
            return result
        close = result.candidates[:1] + tuple(c for c in result.candidates[1:]
                                              if c.chi2 - result.chi2 < self.locator.ambiguity_margin ** 2)
        return IsolationResult("ambiguous", chi2=result.chi2, margin=result.margin, candidates=result.candidates,
                               ambiguous=close)

    def _at_once(self, state, t, final, rows, single, count, mean, q_mean, noise, workspace, in_world, R) -> bool:
        """Two contacts at once? Writes them and returns True if so.

        Asked when one contact fits poorly (the single fit's chi2 beyond the ``1 - pair_trigger``
        quantile, or none fits) in the detection's first data (a settling time, a block and a
        ``pair_period``), and again while two are held: the pair fit
        (``ContactLocator.isolate_pair``, all 6+n rows: ten unknowns) against one contact on the
        same rows, by their chi2 difference: two when it exceeds the ``1 - count_false_alarm``
        quantile of a chi-square with 5 dof (the second contact's unknowns) and the pair fits.
        The pair search is slow (a second or so): it runs at most every ``pair_period`` s, and
        when the detector's flag falls; in between, the last decision holds."""
        sequence = state.get_vector(self._sequence).get_value().copy()
        held = sequence[3] == 1
        suspicious = self._suspicious(single.status, single.chi2)
        # Two at once began within a settling time of each other: judged on the detection's first data.
        # Later, a poor single fit is a second contact in sequence (the change test's), or the model's error
        # on a long, quiet mean, which a pair of contacts would also fit better than one. But a single fit
        # that the data reject (no_fit) has no change test to find a second contact (it tests against a fit
        # within the noise): two at once whose weaker one hid in the first data get the pair fit then.
        early = self._early(sequence, t)
        if not (held or (suspicious and (early or single.status == "no_fit"))):
            return False
        if not final and (t - sequence[4] < self.pair_period - 1e-9 or count < self._block):
            return held  # a pair search on less than a block of data would decide on noise
        S_all = state.get_vector(self._noise_all).get_value()
        if np.isnan(S_all[0]):
            return False
        sequence[4] = t
        covariance = self._window_covariance(state, count, mean, S_all.reshape(self._M, self._M), "all")
        found = self._two_contacts(mean, q_mean, covariance, workspace)
        if found is None:
            sequence[3] = 0.0
            state.get_mutable_vector(self._sequence).SetFromVector(sequence)
            return False
        pair, forces = found
        if pair.status == "no_fit" and held and np.all(rows[:2, CONTACT["status"][0]] == STATUS["isolated"]):
            # A pair isolated on the earlier data that the longer window's mean no longer fits (a model error
            # that grows with the window: the true pair's chi2 6.7 after 0.45 s, 43 after 0.7 s in case 117 of
            # the two-at-once study) keeps its points, as a contact in sequence does: the data still hold two.
            state.get_mutable_vector(self._sequence).SetFromVector(sequence)
            return True
        self._write_pair(rows, 0, pair, forces, sequence[2], in_world, R)
        sequence[1], sequence[3] = 1.0, 1.0
        state.get_mutable_vector(self._sequence).SetFromVector(sequence)
        state.get_mutable_vector(self._contacts).SetFromVector(rows.ravel())
        return True

    def _suspicious(self, status: str, chi2: float) -> bool:
        """A single fit poor enough to ask for two at once: none, or its chi2 beyond the ``1 -
        pair_trigger`` quantile."""
        return status == "no_fit" or not np.isfinite(chi2) or chi2 > chi2_quantile(
            1.0 - self.pair_trigger, max(1, self._m - SURFACE_PARAMETERS))

    def _early(self, sequence, t: float) -> bool:
        """Within the detection's first data (a settling time, a block and a ``pair_period``)."""
        return t - sequence[2] <= self.settling_time + self._block * self.sample_period + self.pair_period + 1e-9

    def _pair_question_open(self, state, t: float) -> bool:
        """The first contact's answer so far asks for the pair search (``_suspicious``, in the early
        data), which has not run yet. The change test waits for it: on two pushes at once (links 1
        and 2, study case 182) the single fit on link 2 was poor from the first samples, and a change
        test on its first block started a second window, which fitted the other push in sequence
        around a point on link 2 that carried both."""
        sequence = state.get_vector(self._sequence).get_value()
        answer = state.get_vector(self._answer).get_value()
        status = {v: k for k, v in STATUS.items()}.get(answer[ANSWER["status"][0]], "no_fit")
        return self._early(sequence, t) and self._suspicious(status, answer[ANSWER["chi2"][0]])

    def _two_contacts(self, mean, q_mean, covariance, workspace):
        """``(pair, forces)`` when two contacts explain ``mean`` (all 6+n rows,
        ``covariance``) better than one: the pair fit's chi2 below the single fit's by more than the
        ``1 - count_false_alarm`` quantile of a chi-square with 5 dof (the second contact's
        unknowns), or no single contact fits and the pair does. Else None. A pair that beats one
        contact so but does not fit itself is returned ``no_fit``: the data hold two contacts at
        least, and no pair of points that the fit can answer for.

        The force rows carry the velocity filter's error, which grows with the push: their noise
        gets ``PAIR_FORCE_ROWS_RELATIVE`` of their magnitude per axis (added here). A
        pair fit weighs them as much as the ten others, and with the calibrated noise alone it
        isolated wrong pairs with margins of 3 to 7 where the true pair fits as well."""
        covariance = with_force_rows_error(covariance, mean)
        one = self.locator.isolate(mean, q_mean, covariance, self.method, workspace, rows="all")
        pair = self.locator.isolate_pair(mean, q_mean, covariance, workspace)
        two = bool(pair.contacts) and np.isfinite(one.chi2) and \
            one.chi2 - pair.chi2 > chi2_quantile(1.0 - self.count_false_alarm, SURFACE_PARAMETERS)
        two = two or (one.status == "no_fit" and pair.status != "no_fit" and not np.isfinite(one.chi2))
        if not two:
            return None
        pair = self._pair_checked(pair, mean, q_mean, covariance, workspace)
        forces = self.locator.contact_forces(mean, q_mean, tuple(KnownContact(c.body, c.point_in_body)
                                                                 for c in pair.contacts), covariance, workspace, "all")
        return pair, forces

    def _pair_checked(self, pair, mean, q_mean, covariance, workspace, refits: int = 2):
        """``pair``, searched again where it is not the best pair, or ``ambiguous`` if still not.

        The pair fit's search is local: holding either of its contacts at its point and isolating
        the other on what is left (the sequential search, exact per body) can find a pair of
        bodies that fits better (base and link 7 answered base and link 6 with a margin of 34, the
        true pair's chi2 5 times lower). The pair fit then runs again with that pair's points as
        another start (``isolate_pair``'s ``extra_starts``), so the better pair gets its own descent
        and its margin to every other pair; at most ``refits`` times. A better pair found even then
        makes the answer ``ambiguous``, reported on that pair with the one the pair fit found."""
        starts = {}
        for _ in range(refits):
            better = self._better_pair(pair, mean, q_mean, covariance, workspace)
            if better is None:
                return pair
            _, held, found = better
            key = tuple(sorted((held.body, found.body)))
            points = {held.body: held.point_in_body, found.body: found.point_in_body}
            starts.setdefault(key, []).append((points[key[0]], points[key[1]]))
            pair = self.locator.isolate_pair(mean, q_mean, covariance, workspace, extra_starts=starts)
        better = self._better_pair(pair, mean, q_mean, covariance, workspace)
        if better is None:
            return pair
        chi2, held, found = better
        return dataclasses.replace(pair, status="ambiguous", contacts=(held, found), chi2=chi2, margin=0.0,
                                   ambiguous=(better, (pair.chi2,) + tuple(pair.contacts)) + tuple(pair.ambiguous))

    def _better_pair(self, pair, mean, q_mean, covariance, workspace):
        """``(chi2, held, found)``: a pair of bodies that fits better than ``pair``, found by holding
        one of its contacts at its point and isolating the other on what is left; None if none does."""
        if not pair.contacts:
            return None
        best = None
        for k, held in enumerate(pair.contacts):
            other = pair.contacts[1 - k]
            alt = self.locator.isolate(mean, q_mean, covariance, self.method, workspace,
                                       known=(KnownContact(held.body, held.point_in_body),), rows="all")
            found = alt.candidates[0] if alt.candidates else None
            if found is None or found.body in (held.body, other.body) or not np.all(np.isfinite(found.point_in_body)):
                continue
            if found.chi2 < pair.chi2 - 1e-9 * max(1.0, pair.chi2) and (best is None or found.chi2 < best[0]):
                best = (found.chi2, held, found)
        return best

    def _write_pair(self, rows, first: int, pair, forces, start: float, in_world, R) -> None:
        """Write a pair answer (``_two_contacts``) into list rows ``first`` and ``first + 1``."""
        bodies = sorted({c.body for pair_ in (pair.ambiguous or (pair.candidates[0],)) for c in pair_[1:]})
        for k, c in enumerate(pair.contacts):
            row = rows[first + k]
            row[:] = self._empty
            row[CONTACT["status"][0]] = STATUS[pair.status]
            row[CONTACT["body"][0]] = c.body
            row[slice(*CONTACT["point_in_body"])] = c.point_in_body
            row[CONTACT["point_sigma"][0]] = c.point_sigma_m if pair.status == "isolated" else np.nan
            row[CONTACT["margin"][0]] = pair.margin
            row[CONTACT["start"][0]] = start
            listed = [c.body] if pair.status == "isolated" else bodies
            row[CONTACT_SIZE:CONTACT_SIZE + len(listed)] = listed
            if pair.status == "isolated":
                row[slice(*CONTACT["point_in_world"])] = in_world(c.body, c.point_in_body)[1]
                row[slice(*CONTACT["force_in_world"])] = R @ forces.forces_in_base[k]
                row[slice(*CONTACT["own_force_in_world"])] = R @ forces.forces_in_base[k]
                block = forces.covariance[3 * k:3 * k + 3, 3 * k:3 * k + 3]
                row[CONTACT["force_sigma"][0]] = np.sqrt(max(np.linalg.eigvalsh(block)[-1], 0.0))

    def _report(self, state, rows, newest, known, result, mean, q_mean, covariance, workspace, in_world, R,
                fit_rows) -> None:
        """Write the newest contact's answer into the list, and every listed contact's force, fitted
        jointly at their points on the same mean. A newest contact that the others explain on its own
        window was a false change: it is taken back, and the one before it is newest again, its answer
        as it stood; its window goes on from the taken-back one's (data the others explain). A
        fresh window would answer it from a few samples, and a contact that starts then would
        be fitted into its point instead of tripping the change test."""
        if known and state.get_vector(self._window_count).get_value()[0] >= self._block:
            # An ambiguous earlier contact is held at its best point: held "anywhere on its body"
            # (linearised, as its fits hold it) it explains almost any window, and would say nothing
            # about whether the change was false.
            held = tuple(c if np.isfinite(c.point_sigma) else dataclasses.replace(c, point_sigma=0.0)
                         for c in self._known_contacts(rows, known, R))
            alone = self.locator.contact_forces(mean, q_mean, held, covariance, workspace, fit_rows)
            if alone.chi2 <= chi2_quantile(self.locator.fit_quantile, max(1, alone.dof)):
                rows[newest] = self._empty
                sequence = state.get_vector(self._sequence).get_value()
                previous = newest - 1
                start = rows[previous, CONTACT["start"][0]]
                state.get_mutable_vector(self._sequence).SetFromVector([sequence[0], previous, start, sequence[3],
                                                                        sequence[4]])
                state.get_mutable_vector(self._window_detection).SetFromVector([start])
                state.get_mutable_vector(self._before_block).SetFromVector(rows[previous])
                state.get_mutable_vector(self._contacts).SetFromVector(rows.ravel())
                return
        row = rows[newest]
        row[CONTACT["status"][0]] = STATUS[result.status]
        best = result.candidates[0] if result.candidates else None
        row[CONTACT["body"][0]] = best.body if best is not None else -1
        for key in ("point_in_body", "point_in_world", "force_in_world"):
            row[slice(*CONTACT[key])] = np.nan
        row[CONTACT_SIZE:] = -1.0
        listed_bodies = [c.body for c in (result.ambiguous if result.status == "ambiguous" else
                                          result.candidates[:1] if result.status == "isolated" else ())]
        row[CONTACT_SIZE:CONTACT_SIZE + len(listed_bodies)] = listed_bodies
        row[CONTACT["point_sigma"][0]] = result.point_sigma_m
        row[slice(*CONTACT["point_covariance"])] = result.point_covariance[_UPPER] \
            if result.status == "isolated" and result.point_covariance is not None else np.nan
        row[CONTACT["margin"][0]] = result.margin
        if best is not None:
            row[slice(*CONTACT["point_in_body"])] = best.point_in_body
        if result.status == "isolated":
            # Forces need every point: with the newest one ambiguous, the others' stay as they were.
            listed = list(known) + [newest]
            fit = self.locator.contact_forces(mean, q_mean, self._known_contacts(rows, listed, R), covariance, workspace,
                                              fit_rows)
            for k, index in enumerate(listed):
                rows[index, slice(*CONTACT["point_in_world"])] = in_world(
                    int(rows[index, CONTACT["body"][0]]), rows[index, slice(*CONTACT["point_in_body"])])[1]
                rows[index, slice(*CONTACT["force_in_world"])] = R @ fit.forces_in_base[k]
                block = fit.covariance[3 * k:3 * k + 3, 3 * k:3 * k + 3]
                rows[index, CONTACT["force_sigma"][0]] = np.sqrt(max(np.linalg.eigvalsh(block)[-1], 0.0)) \
                    if fit.rank == fit.covariance.shape[0] else np.inf
            rows[newest, slice(*CONTACT["own_force_in_world"])] = R @ fit.forces_in_base[-1]
        state.get_mutable_vector(self._contacts).SetFromVector(rows.ravel())
