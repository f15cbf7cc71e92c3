"""Paper-style figures, one place for the command line and the notebooks.

Colours are fixed per observer kind and residual set, in every figure:
base-joints blue (all) and green (decoupled), centroid-joints orange (all)
and red (decoupled); the truth is black. The contacts the isolator lists
have a colour per index (``contact_color``: purple, cyan, pink, olive, brown),
their true contacts a darker one (``true_contact_color``) when a run has
several. Functions return matplotlib figures (or axes) and take a
``SimulationResult``.
"""

from __future__ import annotations

import numpy as np

from diagrams.config.resolve import robot_description

COLORS = {
    ("base_joints", "all"): (0.12, 0.47, 0.71),
    ("base_joints", "decoupled"): (0.17, 0.63, 0.17),
    ("centroid_joints", "all"): (1.0, 0.50, 0.05),
    ("centroid_joints", "decoupled"): (0.84, 0.15, 0.16),
}
OBSERVER_COLORS = {"base_joints": COLORS[("base_joints", "all")], "centroid_joints": COLORS[("centroid_joints", "decoupled")]}
# Per contact index: none of the estimates' colours, nor black (the truth), red (the isolated
# point) or orange (an ambiguous answer's candidates).
CONTACT_COLORS = ((0.58, 0.40, 0.74), (0.09, 0.75, 0.81), (0.89, 0.47, 0.76), (0.74, 0.74, 0.13), (0.55, 0.34, 0.29))


def contact_color(index: int):
    """RGB of the isolator's listed contact ``index`` (cycling after five)."""
    return CONTACT_COLORS[index % len(CONTACT_COLORS)]


def true_contact_color(index: int):
    """RGB of true contact ``index`` when a run has several: its contact colour, darker."""
    return tuple(0.55 * c for c in contact_color(index))


def estimate_color(scenario, name: str):
    """RGB of an estimate: by its observer's kind and its residual set."""
    estimate = next(e for e in scenario.estimates if e.name == name)
    kind = next(o.kind for o in scenario.observers if o.name == estimate.observer)
    return COLORS[(kind, estimate.residuals)]


def plot_force_estimates(result, estimates=None, components=(0, 1, 2), title=None, frame="world"):
    """Figure: true force and the named estimates, one panel per component.

    ``frame``: ``world`` (default) or the frame the estimates were also
    logged in (``base``, ``end_effector``: their ``<name>_in_<frame>``
    signals; the truth rotated by ``analysis.true_wrench_in_frame``), as
    the paper's Figs. 7-9 show the end-effector frame E. Contact windows
    are shaded. Returns the matplotlib figure.
    """
    import matplotlib.pyplot as plt

    from diagrams.views.analysis import true_wrench_in_frame

    names = [e.name for e in result.scenario.estimates] if estimates is None else list(estimates)
    true = result["true_wrench"] if frame == "world" else true_wrench_in_frame(result, frame)
    signal = (lambda name: result[name]) if frame == "world" else (lambda name: result[f"{name}_in_{frame}"])
    residuals = {e.name: e.residuals for e in result.scenario.estimates}
    fig, axes = plt.subplots(len(components), 1, sharex=True, figsize=(8, 2.3 * len(components) + 0.6),
                             squeeze=False)
    for ax, k in zip(axes[:, 0], components):
        for c in result.scenario.contacts:
            ax.axvspan(c.start, c.end, color="0.92", lw=0)
        ax.plot(result.t, true[:, k], "k", lw=2, label="true")
        for name in names:
            ax.plot(result.t, signal(name)[:, k], lw=1, color=estimate_color(result.scenario, name),
                    label=f"{name} ({residuals[name]})")
        ax.set_ylabel(f"$f_{'xyz'[k]}$ [N]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper left", fontsize=8, ncol=2)
    axes[-1, 0].set_xlabel("t [s]")
    where = {"world": "the world frame", "base": "the base frame B", "end_effector": "the end-effector frame E"}
    fig.suptitle(title or f"Contact force in {where.get(frame, frame)}: true vs estimates")
    fig.tight_layout()
    return fig


def plot_isolation_3d(result, time: float, ax=None):
    """3D view of the arm at ``time`` with the true and the isolated contact points.

    The arm is drawn as the polyline through its joint origins, in the world
    frame; the true point comes from the plant's kinematics, the isolated
    one from the isolator's output.
    """
    import matplotlib.pyplot as plt

    from diagrams.views.analysis import analysis_plant, true_point_in_world

    s = result.scenario
    i = min(np.searchsorted(result.t, time), len(result.t) - 1)
    plant, robot = analysis_plant(robot_description(s))
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, robot.instance, result["robot_state"][i])
    chain = [plant.EvalBodyPoseInWorld(context, robot.base).translation()]
    chain += [plant.CalcRelativeTransform(context, plant.world_frame(), j.frame_on_child()).translation()
              for j in robot.joints]
    chain.append(plant.CalcRelativeTransform(context, plant.world_frame(), robot.ee_frame).translation())
    chain = np.array(chain)
    if ax is None:
        ax = plt.figure(figsize=(6, 6)).add_subplot(projection="3d")
    ax.plot(*chain.T, "-o", color="0.4", lw=3, ms=4, label="arm (joint origins)")
    for c in s.contacts:
        if c.start <= result.t[i] < c.end:
            p = true_point_in_world(robot_description(s), result["robot_state"][i], c.body, c.point)
            ax.scatter(*p, color="k", s=60, marker="x", label=f"true point ({c.body})")
            arrow = 0.03 * np.asarray(c.force)  # m per N: the force, ending at its point
            ax.quiver(*(p - arrow), *arrow, color="k")
    if "isolator_point_in_world" in result.signals and result["isolator_status"][i, 0] == 1:
        ax.scatter(*result["isolator_point_in_world"][i], color="C3", s=40, label="isolated point")
    span = np.ptp(chain, axis=0).max() / 2
    centre = chain.mean(axis=0)
    for k, set_lim in enumerate((ax.set_xlim, ax.set_ylim, ax.set_zlim)):
        set_lim(centre[k] - span, centre[k] + span)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend(fontsize=8)
    return ax


def plot_residuals(result, observer: str, title=None):
    """An observer's residual channels (force and moment per axis, joints), the contact
    windows shaded, the detector's thresholds (dotted), detections (solid vertical lines)
    and releases (dashed) marked when it watched this observer."""
    import matplotlib.pyplot as plt

    s, t = result.scenario, result.t
    r = result[f"{observer}_residuals"]
    groups = [("force [N]", range(0, 3)), ("moment [N m]", range(3, 6)), ("joints [N m]", range(6, r.shape[1]))]
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 7))
    watched = s.detector is not None and s.detector.observer == observer
    for ax, (label, channels) in zip(axes, groups):
        for c in s.contacts:
            ax.axvspan(c.start, c.end, color="0.92", lw=0)
        for k in channels:
            name = ("$f_x$", "$f_y$", "$f_z$", "$m_x$", "$m_y$", "$m_z$")[k] if k < 6 else f"joint {k - 5}"
            line, = ax.plot(t, r[:, k], lw=1, label=name)
            if watched and result["detector_thresholds"][-1, k] > 0:
                ax.axhline(result["detector_thresholds"][-1, k], ls=":", lw=0.8, color=line.get_color())
        if watched:
            flag = result["detector_contact"][:, 0]
            for rise in t[1:][np.diff(flag) > 0.5]:
                ax.axvline(rise, color="k", lw=0.8)
            for fall in t[1:][np.diff(flag) < -0.5]:  # the flag's release
                ax.axvline(fall, color="k", lw=0.8, ls="--")
        ax.set_ylabel(label)
        ax.legend(fontsize=7, ncol=7, loc="upper left")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or f"Residuals of {observer}" + (" (detections: vertical lines)" if watched else ""))
    fig.tight_layout()
    return fig


def plot_isolation_scatter(rows, title=None):
    """Isolation study: point error against force error of the isolated answers, one colour per
    true body, isolated on a wrong body hollow."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    bodies = sorted({r["true_body"] for r in rows}, key=lambda b: (b != "base", b))
    for k, body in enumerate(bodies):
        for right in (True, False):
            pick = [r for r in rows if r["true_body"] == body and r["point_error_m"] not in (None, "")
                    and (r["body"] == r["true_body"]) == right]
            if not pick:
                continue
            x = [float(r["force_error_relative"]) * 100 for r in pick]
            y = [float(r["point_error_m"]) * 100 for r in pick]
            ax.scatter(x, y, s=18, color=f"C{k}", facecolors=None if right else "none",
                       label=body if right else None)
    ax.set_xlabel("force error [% of |f|]")
    ax.set_ylabel("point error [cm]")
    ax.set_yscale("log")
    ax.legend(fontsize=8, title="true body (hollow: wrong body)")
    ax.set_title(title or "Isolation accuracy")
    fig.tight_layout()
    return fig


def plot_isolated_force(result, reference_estimate=None, title=None):
    """Paper Fig. 5: the force reconstructed at the isolated point (isolator output)
    against the truth, and optionally an estimate at the true point."""
    import matplotlib.pyplot as plt

    t = result.t
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(8, 6))
    for k, ax in enumerate(axes):
        for c in result.scenario.contacts:
            ax.axvspan(c.start, c.end, color="0.92", lw=0)
        ax.plot(t, result["true_wrench"][:, k], "k", lw=2, label="true")
        if reference_estimate is not None:
            ax.plot(t, result[reference_estimate][:, k], lw=1, color=estimate_color(result.scenario, reference_estimate),
                    alpha=0.6, label=f"{reference_estimate} (at the true point)")
        ax.plot(t, result["isolator_force_in_world"][:, k], ".", ms=3, color=(0.55, 0.0, 0.0),
                label="eq. 25 at the isolated point")
        ax.set_ylabel(f"$f_{'xyz'[k]}$ [N]")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(title or "Force at the isolated contact point (Fig. 5)")
    fig.tight_layout()
    return fig


def plot_contact_list(result, title=None):
    """The decoupled residual norm (moment and joint rows, N m) of the detector's observer over
    time, the true contact windows shaded, and a vertical line at each contact the isolator
    listed (``diagrams.views.summary.listed_contacts``) where the list took it up (solid, labelled with its row, body
    and status) and where it ended (dashed), in ``contact_color`` of its row."""
    import matplotlib.pyplot as plt

    from diagrams.views.summary import listed_contacts

    s, t = result.scenario, result.t
    norm = np.linalg.norm(result[f"{s.detector.observer}_residuals"][:, 3:], axis=1)
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for c in s.contacts:
        ax.axvspan(c.start, c.end, color="0.92", lw=0)
    ax.plot(t, norm, color="0.3", lw=1, label="decoupled residual norm")
    for c in listed_contacts(result):
        color = contact_color(c["index"])
        ax.axvline(c["start"], color=color, lw=1.5,
                   label=f"contact {c['index']}: {c['body'] or 'no fit'} ({c['status']}), from {c['start']:.2f} s")
        if c["end"] is not None:
            ax.axvline(c["end"], color=color, lw=1.5, ls="--")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("residual norm [N m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title or "Decoupled residuals and the isolator's contacts (solid: taken up, dashed: ended)")
    fig.tight_layout()
    return fig
