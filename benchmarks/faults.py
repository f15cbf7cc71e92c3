"""The numbers behind the reliability tests (``tests/test_faults.py``), printed.

    python benchmarks/faults.py

Camera outage of 3 s (1.5-4.5 s) through the contact of ``paper_fig3_fig4.yaml``:
each estimate's force RMS during the settled contact with and without the
outage and their RMS difference, the Kalman velocity error and its sigma.
NaN for 50 ms on each observer input sensor: when ``valid`` drops and comes
back, and whether any NaN reached another output.
"""

import dataclasses
from pathlib import Path

import numpy as np

from diagrams.build import simulate
from diagrams.views.outputs import compute_metrics
from diagrams.config.loading import load_scenario
from diagrams.config.scenario import FaultConfig

ROOT = Path(__file__).resolve().parents[1]
OUTAGE, NAN = (1.5, 4.5), (2.3, 2.35)


def main() -> None:
    base = load_scenario(ROOT / "diagrams" / "scenarios" / "paper_fig3_fig4.yaml")
    normal = simulate(base)
    outage = simulate(dataclasses.replace(base, faults=[FaultConfig("camera_outage", *OUTAGE)]))
    t = normal.t
    settled = (t >= 2.5 + 5 / 30) & (t < 3.5)
    m_normal, m_outage = (compute_metrics(r)["estimates"] for r in (normal, outage))
    print("camera outage 1.5-4.5 s: force RMS during contact [N], no outage -> outage, RMS change")
    for name in ("bj_all", "cj_all", "bj_decoupled", "cj_decoupled"):
        change = np.sqrt(np.mean(np.sum((outage[name][settled, :3] - normal[name][settled, :3]) ** 2, axis=1)))
        a, b = m_normal[name]["force_rms_norm"], m_outage[name]["force_rms_norm"]
        print(f"  {name:13s} {a:8.3f} -> {b:8.3f}   change {change:.3f} N ({100 * change / a:.1f}%)")
    k = np.searchsorted(t, OUTAGE[1] - 0.05)
    for label, r in (("no outage", normal), ("outage", outage)):
        error = np.linalg.norm(r["kalman_velocity"][k] - r["true_base_linear_velocity"][k])
        sigma = np.sqrt(r["kalman_velocity_covariance"][k, [0, 4, 8]].sum())
        print(f"  at {t[k]:.2f} s, {label:9s}: velocity error {100 * error:.2f} cm/s, sigma {100 * sigma:.2f} cm/s")

    short = dataclasses.replace(base, duration=3.0, contacts=[dataclasses.replace(base.contacts[0], start=1.0, end=1.8)])
    print(f"NaN on channel 0 during {NAN[0]}-{NAN[1]} s (logs at t_k show the sample before t_k):")
    for sensor in ("joint_encoders", "joint_rates", "gyro", "joint_torques"):
        r = simulate(dataclasses.replace(short, faults=[FaultConfig("nan", *NAN, sensor=sensor, channel=0)]))
        invalid = r.t[r["centroid_joints_valid"][:, 0] == 0]
        clean = all(np.all(np.isfinite(x)) for name, x in r.signals.items() if name != sensor)
        print(f"  {sensor:14s} valid = 0 logged {invalid.min():.3f}-{invalid.max():.3f} s, "
              f"back {invalid.max() - NAN[1]:.3f} s after the fault ends; no NaN elsewhere: {clean}")


if __name__ == "__main__":
    main()
