"""A run's isolation metrics in words: the command line's lines and the notebooks' table.

Both read the ``isolation`` entry of ``diagrams.views.outputs.compute_metrics`` (its
``contacts``, one per true contact, and the case's counts).
"""

from __future__ import annotations

from observers.contacts.isolation import EXACT_MARGIN


def _margin(contact: dict) -> str:
    margin = contact.get("margin")
    if margin is None:
        return "no margin"
    return "margin " + (">= " if margin > EXACT_MARGIN else "") + f"{margin:.1f} sigma"  # above: a lower bound


def isolation_answer(contact: dict) -> str:
    """The isolator's answer for one true contact, in words: status and body; when isolated on
    the true body the point error and its sigma (cm), else that the body is wrong; the force
    error fitted at the listed points (N and % of the true force); when the list took it up."""
    status = contact["status"]
    if status == "not_run":
        return "not_run (no listed contact started within it)"
    detected = f"detected at {contact['detected_s']:.3f} s"
    if status == "isolated":
        sigma = contact.get("point_sigma_m")
        sigma_text = f"sigma {100 * sigma:.1f} cm" if sigma is not None else "no sigma"
        if contact["correct_body"]:
            point = f"point error {100 * contact['point_error_m']:.1f} cm ({sigma_text})"
        else:  # a point on another body: its distance to the true one means nothing
            point = f"WRONG body (point {sigma_text})"
        force = (f"force error {contact['force_error_N']:.2f} N ({100 * contact['force_error_relative']:.1f}%)"
                 if contact.get("force_error_N") is not None else "no force")
        return f"isolated on {contact['body']}, {_margin(contact)}, {point}, {force}, {detected}"
    if status == "ambiguous":
        return f"ambiguous between {', '.join(contact['candidates'])}, {_margin(contact)}, {detected}"
    best = f" (best fit on {contact['body']})" if contact.get("body") else ""
    return f"{status}{best}, {detected}"


def isolation_count(isolation: dict) -> str:
    """The case's count: contacts the isolator reported (isolated or ambiguous), true ones, and
    isolated ones that match no true contact."""
    reported = isolation["count_reported"]
    return (f"isolation: {reported} contact{'s' if reported != 1 else ''} reported, {isolation['count_true']} true, "
            f"{isolation['extra_isolated']} extra isolated")


def isolation_lines(isolation: dict) -> list[str]:
    """One line per true contact (its index, true body and ``isolation_answer``), then the count."""
    lines = [f"contact {index} on {contact['true_body']}: {isolation_answer(contact)}"
             for index, contact in enumerate(isolation["contacts"])]
    return lines + [isolation_count(isolation)]


def isolation_table(isolation: dict) -> str:
    """A text table, one row per true contact: true body, status, body (the best, also when
    ambiguous; the candidates then), point error and sigma (cm), force error (N, %), when the
    isolator's list took it up (s); then the count."""
    def cm(value):
        return f"{100 * value:.2f}" if value is not None else "-"

    header = ("contact", "true body", "status", "body", "point error cm", "sigma cm", "force error N",
              "force error %", "detected s")
    rows = []
    for index, c in enumerate(isolation["contacts"]):
        isolated = c["status"] == "isolated"
        body = ", ".join(c["candidates"]) if c["status"] == "ambiguous" else (c.get("body") or "-")
        rows.append((str(index), c["true_body"], c["status"], body,
                     cm(c.get("point_error_m")) if isolated and c["correct_body"] else "-", cm(c.get("point_sigma_m")),
                     f"{c['force_error_N']:.2f}" if c.get("force_error_N") is not None else "-",
                     f"{100 * c['force_error_relative']:.1f}" if c.get("force_error_relative") is not None else "-",
                     f"{c['detected_s']:.3f}" if c.get("detected_s") is not None else "-"))
    widths = [max(len(row[k]) for row in [header, *rows]) for k in range(len(header))]
    lines = ["  ".join(cell.ljust(w) for cell, w in zip(row, widths)).rstrip() for row in [header, *rows]]
    return "\n".join(lines + [isolation_count(isolation)])
