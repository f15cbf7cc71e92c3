"""How a set of isolation answers scores (the isolation study's statistics and histogram).

Rows are the study's (``FIELDS``: one per true contact, the final answer a
user acts on; ``case`` and ``contact`` say which, ``count`` how many true
contacts the case has). ``summarize`` scores them over ``all``,
``identifiable``, ``ambiguous_by_geometry`` (by each contact's noiseless
margin, ``diagrams.views.outputs.noiseless_margin``) and ``per_link``; a
study of several contacts per case is scored per case as well (every
contact on its true body, nothing extra isolated: ``summarize``).
"""

from __future__ import annotations

import numpy as np

FIELDS = ["case", "seed", "true_body", "body", "status", "candidates", "margin", "noiseless_margin", "identifiable",
          "point_error_m", "point_sigma_m", "force_error_relative", "stability", "detection_delay_s",
          # the contact's index in its case, the case's true contacts, and the case's isolated answers
          # that match no true contact and reported contacts (None where the results have no such count)
          "contact", "count", "extra_isolated", "count_reported",
          # what the contact's own data fix its point to: its label's noiseless fit's point sigma (m)
          # and the probability of an error within POINT_TOLERANCE_M under that fit's covariance
          "noiseless_point_sigma_m", "point_within_probability",
          # the relative error of its force as fitted on its own window (None where not isolated)
          "own_force_error_relative"]
# A case is all correct when, besides every body, every point is within this of the truth (m);
# about the 95th percentile of the one-contact study's identifiable contacts (2.22 cm, README).
POINT_TOLERANCE_M = 0.0225


# Gauss-Legendre nodes and weights on [-1, 1] for point_within_probability: its integrands are
# smooth after the substitution below, and 64 nodes are exact to 1e-12 for standard deviations
# from 1e-4 to 1e3 times the radius (tests/test_isolation_scores.py).
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(64)
_REACH = 9.0


def point_within_probability(covariance, radius: float = POINT_TOLERANCE_M) -> float:
    """``P(|e| <= radius)`` for a point error ``e ~ N(0, covariance)`` (m^2, any frame, 3 x 3 or
    smaller; rank-deficient allowed, as a point fixed along a surface is).

    The error's squared norm is ``sum_i lam_i z_i^2`` over the covariance's eigenvalues ``lam_i``
    and independent standard normals ``z_i``. Integrating out the largest-variance axis with
    ``z = h sin(theta)``, ``h = min(r / sqrt(lam), 9)``, leaves ``r^2 - lam z^2`` for the others,
    a smooth integrand on ``[-pi/2, pi/2]``, down to ``erf`` on the last axis."""
    C = np.asarray(covariance, float)
    if C.ndim != 2 or C.shape[0] != C.shape[1] or not np.all(np.isfinite(C)):
        raise ValueError(f"covariance must be a finite square matrix, got {C!r}")
    if not (np.isfinite(radius) and radius > 0):
        raise ValueError(f"radius must be positive, got {radius}")
    lam = np.linalg.eigvalsh(0.5 * (C + C.T))[::-1]
    lam = lam[lam > 1e-12 * max(lam[0], 0.0)] if len(lam) and lam[0] > 0 else lam[:0]
    return float(np.clip(_within(lam, radius ** 2), 0.0, 1.0))  # the quadrature's rounding, 1e-14


def _within(lam: np.ndarray, r2):
    """``P(sum_i lam_i z_i^2 <= r2)``, elementwise in ``r2`` (``lam`` positive, largest first)."""
    from math import erf

    r2 = np.asarray(r2, float)
    if len(lam) == 0:
        return np.where(r2 >= 0.0, 1.0, 0.0)
    if len(lam) == 1:
        return np.vectorize(erf)(np.sqrt(np.maximum(r2, 0.0) / (2.0 * lam[0])))
    theta = 0.5 * np.pi * _NODES
    # z's half-range, and no further than the normal density reaches (9 sd: 2e-19 beyond)
    half = np.minimum(np.sqrt(np.maximum(r2, 0.0)[..., None] / lam[0]), _REACH)
    z = half * np.sin(theta)
    density = np.exp(-0.5 * z ** 2) / np.sqrt(2.0 * np.pi) * half * np.cos(theta) * 0.5 * np.pi
    return np.sum(_WEIGHTS * density * _within(lam[1:], r2[..., None] - lam[0] * z ** 2), axis=-1)


def _rate(rows, test):
    return float(np.mean([bool(test(r)) for r in rows])) if rows else None


def _percentile(values, q):
    return float(np.percentile(values, q)) if len(values) else None


def _on_true_body(r) -> bool:
    return r["status"] == "isolated" and r["body"] == r["true_body"]


def _point_errors(rows) -> tuple[np.ndarray, np.ndarray]:
    """Point errors (m) of the answers of ``rows`` isolated on their true body, and those errors
    over the answers' own ``point_sigma_m`` (where it is given and positive): how honest the
    reported sigma is."""
    right = [r for r in rows if _on_true_body(r) and r["point_error_m"] is not None]
    ratio = [r["point_error_m"] / r["point_sigma_m"] for r in right
             if r.get("point_sigma_m") is not None and r["point_sigma_m"] > 0]
    return np.array([r["point_error_m"] for r in right]), np.array(ratio)


def _group(rows: list[dict]) -> dict:
    """Scores of the final answers of ``rows`` (the isolated answer is the one a user acts on)."""
    point, over_sigma = _point_errors(rows)
    return {
        "cases": len(rows),
        "correct_link_rate": _rate(rows, lambda r: r["status"] == "isolated" and r["body"] == r["true_body"]),
        "wrong_isolated_rate": _rate(rows, lambda r: r["status"] == "isolated" and r["body"] != r["true_body"]),
        "ambiguous_rate": _rate(rows, lambda r: r["status"] == "ambiguous"),
        "no_fit_rate": _rate(rows, lambda r: r["status"] == "no_fit"),
        # the true body is the isolated one, or among an ambiguous answer's candidates
        "true_link_in_candidates_rate": _rate(rows, lambda r: (r["status"] == "isolated" and r["body"] == r["true_body"])
                                              or (r["status"] == "ambiguous" and r["true_body"] in r["candidates"])),
        "best_body_correct_rate": _rate(rows, lambda r: r["body"] == r["true_body"]),
        "median_point_error_m": float(np.median(point)) if len(point) else None,
        "p95_point_error_m": float(np.percentile(point, 95)) if len(point) else None,
        "max_point_error_m": float(np.max(point)) if len(point) else None,
        "error_over_sigma_p95": _percentile(over_sigma, 95),
        # on the true body and within POINT_TOLERANCE_M; and the rate the data support (_expected)
        "within_tolerance_rate": _rate(rows, _within_tolerance),
        "within_tolerance_rate_expected": _expected([[r] for r in rows]),
    }


def _within_tolerance(r) -> bool:
    return _on_true_body(r) and r["point_error_m"] is not None and r["point_error_m"] <= POINT_TOLERANCE_M


def _expected(cases: list[list[dict]]):
    """The mean over ``cases`` of the probability that every point of the case is within
    ``POINT_TOLERANCE_M``, were each point's error distributed as its label's noiseless fit says
    (``point_within_probability``, the rows' ``point_within_probability``): the rate that an
    estimator using all that the data hold would score, bodies right. Over the cases where every
    contact has it (None where none has)."""
    known = [float(np.prod([r["point_within_probability"] for r in c])) for c in cases
             if all(r.get("point_within_probability") is not None for r in c)]
    return float(np.mean(known)) if known else None


def _placeable(case: list[dict]):
    """Every point's data fix it to within ``POINT_TOLERANCE_M`` (its label's noiseless fit's
    ``noiseless_point_sigma_m``); None where a contact has no such fit."""
    sigmas = [r.get("noiseless_point_sigma_m") for r in case]
    return None if any(v is None for v in sigmas) else all(v <= POINT_TOLERANCE_M for v in sigmas)


def summarize(rows: list[dict]) -> dict:
    """``all``, ``identifiable``, ``ambiguous_by_geometry`` and ``per_link`` scores of the study's rows.

    Rows of one contact per case (``count`` 1 or absent): the scores of each answer
    (``_group``), and ``count_correct_rate`` (``_count_correct``). Rows of cases with several
    contacts: ``summarize_cases``.
    """
    if any((r.get("count") or 1) > 1 for r in rows):
        return summarize_cases(rows)
    return _summarize_contacts(rows) | {"count_correct_rate": _rate_known([[r] for r in rows], _count_correct)}


def _median(values: list):
    """The median of the values that are not None, or None."""
    values = [v for v in values if v is not None]
    return float(np.median(values)) if values else None


def _answer_statistics(rows: list[dict]):
    """(relative force errors, detection delays, stabilities, status counts) of the rows' answers."""
    def values(key):
        return np.array([r[key] for r in rows if r[key] is not None])

    statuses = {}
    for r in rows:
        statuses[r["status"]] = statuses.get(r["status"], 0) + 1
    return values("force_error_relative"), values("detection_delay_s"), values("stability"), statuses


def _summarize_contacts(rows: list[dict]) -> dict:
    """The one-contact study's scores: every row an answer on its own."""
    force, delays, stability, statuses = _answer_statistics(rows)
    labelled = [r for r in rows if r["identifiable"] is not None]
    return {
        "cases": len(rows),
        "status_counts": statuses,
        "detected_rate": float(len(delays) / len(rows)),
        "all": _group(rows),
        "identifiable": _group([r for r in labelled if r["identifiable"]]),
        "ambiguous_by_geometry": _group([r for r in labelled if not r["identifiable"]]),
        "per_link": _per_link(rows),
        "median_force_error_relative": float(np.median(force)) if len(force) else None,
        "median_detection_delay_s": float(np.median(delays)) if len(delays) else None,
        "median_stability": float(np.median(stability)) if len(stability) else None,
    }


def _per_link(rows: list[dict]) -> dict:
    return {body: _group([r for r in rows if r["true_body"] == body]) | {
        "identifiable": sum(bool(r["identifiable"]) for r in rows if r["true_body"] == body)}
        for body in sorted({r["true_body"] for r in rows}, key=lambda b: (b != "base", b))}


# -- cases of several contacts ---------------------------------------------------------

def _cases(rows: list[dict]) -> list[list[dict]]:
    """The rows grouped by ``case`` (in order of first appearance), each by ``contact``."""
    cases: dict = {}
    for r in rows:
        cases.setdefault(r["case"], []).append(r)
    return [sorted(c, key=lambda r: r.get("contact") or 0) for c in cases.values()]


def _case_value(case: list[dict], key: str):
    """A case-level value (the same on each of its rows), None where the results lack it."""
    return next((r.get(key) for r in case if r.get(key) is not None), None)


def _extra(case: list[dict]) -> int:
    """Extra isolated answers of a case; a case without the count is scored on its contacts
    alone (``cases_without_counts`` says how many)."""
    return _case_value(case, "extra_isolated") or 0


def _all_bodies_correct(case: list[dict]) -> bool:
    return all(_on_true_body(r) for r in case) and _extra(case) == 0


def _all_correct(case: list[dict]) -> bool:
    return _all_bodies_correct(case) and all(r["point_error_m"] is not None
                                             and r["point_error_m"] <= POINT_TOLERANCE_M for r in case)


def _wrong_isolated(case: list[dict]) -> bool:
    """An answer isolated on a body no true contact of the case is on, or an extra one."""
    truth = {r["true_body"] for r in case}
    return any(r["status"] == "isolated" and r["body"] not in truth for r in case) or _extra(case) > 0


def _true_bodies_listed(case: list[dict]) -> bool:
    """Every true body isolated by its answer, or among its ambiguous answer's candidates."""
    return all(_on_true_body(r) or (r["status"] == "ambiguous" and r["true_body"] in r["candidates"])
               for r in case)


def _count_correct(case: list[dict]):
    """As many contacts reported as there are and none isolated extra; None if not counted."""
    reported, extra = _case_value(case, "count_reported"), _case_value(case, "extra_isolated")
    if reported is None or extra is None:
        return None
    return reported == (case[0].get("count") or len(case)) and extra == 0


def _rate_known(cases, test):
    """The rate of ``test`` over the cases where it is known (not None); None if nowhere."""
    known = [v for v in (test(c) for c in cases) if v is not None]
    return float(np.mean([bool(v) for v in known])) if known else None


def _case_group(cases: list[list[dict]]) -> dict:
    """Scores of whole cases: all their answers together."""
    point, over_sigma = _point_errors([r for c in cases for r in c])
    return {
        "cases": len(cases),
        # every true contact isolated on its true body, and no isolated answer beyond them
        "all_bodies_correct_rate": _rate(cases, _all_bodies_correct),
        # the same, with every point within POINT_TOLERANCE_M
        "all_correct_rate": _rate(cases, _all_correct),
        # what the data support of it (_expected): all_correct_rate were each point as precise as its data say
        "all_correct_rate_expected": _expected(cases),
        # cases whose data fix every point to POINT_TOLERANCE_M or better (by the labels, not the answers),
        # and all_correct_rate over them
        "points_placeable_rate": _rate_known(cases, _placeable),
        "all_correct_rate_placeable": _rate([c for c in cases if _placeable(c)], _all_correct),
        "wrong_isolated_rate": _rate(cases, _wrong_isolated),
        "true_bodies_listed_rate": _rate(cases, _true_bodies_listed),
        "median_point_error_m": float(np.median(point)) if len(point) else None,
        "p95_point_error_m": _percentile(point, 95),
        "error_over_sigma_p95": _percentile(over_sigma, 95),
    }


def _identifiable(case: list[dict]):
    """True when every contact of the case is identifiable, False when one is not, else None."""
    labels = [r["identifiable"] for r in case]
    if any(v is False for v in labels):
        return False
    return True if all(v is True for v in labels) else None


def summarize_cases(rows: list[dict]) -> dict:
    """Scores of a study of several contacts per case.

    Per case (``all``, and ``identifiable`` when every contact of the case is,
    ``ambiguous_by_geometry`` when one is not): ``_case_group``; over all cases
    ``count_correct_rate`` (the isolator reported as many contacts as there are and
    isolated none extra; over the cases that have the counts). Per answer: ``per_contact``
    (by the contact's index, its arrival order) and ``per_link`` (by true body), scored as
    the one-contact study. ``detected_rate``: cases where the detector rose for a contact; a
    contact that arrives while the flag is up for an earlier one has no delay of its own,
    so ``median_detection_delay_s`` is mostly the first arrivals'. ``per_count`` when the
    cases have different numbers of contacts.
    """
    cases = _cases(rows)
    labels = [_identifiable(c) for c in cases]
    force, delays, stability, statuses = _answer_statistics(rows)
    counts = sorted({c[0].get("count") or len(c) for c in cases})
    out = {
        "cases": len(cases),
        "contacts_scored": len(rows),
        "status_counts": statuses,
        "detected_rate": _rate(cases, lambda c: any(r["detection_delay_s"] is not None for r in c)),
        "all": _case_group(cases),
        "identifiable": _case_group([c for c, v in zip(cases, labels) if v is True]),
        "ambiguous_by_geometry": _case_group([c for c, v in zip(cases, labels) if v is False]),
        "count_correct_rate": _rate_known(cases, _count_correct),
        # cases whose results lack extra_isolated or count_reported: scored on their contacts alone
        "cases_without_counts": sum(_count_correct(c) is None for c in cases),
        "per_contact": {str(i): _group([r for r in rows if (r.get("contact") or 0) == i])
                        for i in sorted({r.get("contact") or 0 for r in rows})},
        "per_link": _per_link(rows),
        "median_force_error_relative": float(np.median(force)) if len(force) else None,
        # of the same answers: their forces as fitted on their own windows (a later contact on a
        # neighbouring link can leave the joint fit's undetermined)
        "median_own_force_error_relative": _median([r.get("own_force_error_relative") for r in rows]),
        "median_detection_delay_s": float(np.median(delays)) if len(delays) else None,
        "median_stability": float(np.median(stability)) if len(stability) else None,
    }
    if len(counts) > 1:
        out["per_count"] = {str(n): _case_group(group) | {"count_correct_rate": _rate_known(group, _count_correct)}
                            for n in counts for group in [[c for c in cases if (c[0].get("count") or len(c)) == n]]}
    return out


def isolation_histograms(rows: list[dict]):
    """Figure: histograms of the point error and the relative force error of the isolated cases."""
    import matplotlib.pyplot as plt

    point = [100 * r["point_error_m"] for r in rows if r["point_error_m"] is not None and r["body"] == r["true_body"]]
    force = [100 * r["force_error_relative"] for r in rows if r["force_error_relative"] is not None]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    axes[0].hist(point, bins=30)
    axes[0].set_xlabel("point error [cm]")
    axes[1].hist(force, bins=30)
    axes[1].set_xlabel("force error [% of |f|]")
    for ax in axes:
        ax.set_ylabel("cases")
    fig.suptitle(f"Isolation over {len(rows)} random contacts (paper noise; isolated on the true body)")
    fig.tight_layout()
    return fig
