"""A run's estimates and isolation in words: the command line's lines and the notebooks' table.

Most read the ``isolation`` entry of ``diagrams.views.outputs.compute_metrics`` (its
``contacts``, one per prescribed contact, and the case's counts); ``listed_contacts`` reads
the isolator's own list from the logs, which is all there is to say with the contact
solver's contacts (they are not scenario contacts).
"""

from __future__ import annotations

import numpy as np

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
        if contact.get("own_force_error_N") is not None and contact["own_force_error_N"] != contact.get("force_error_N"):
            force += (f" (on its own window {contact['own_force_error_N']:.2f} N, "
                      f"{100 * contact['own_force_error_relative']:.1f}%)")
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


def detection_episodes(t: np.ndarray, flag: np.ndarray) -> list[tuple[int, int]]:
    """Per detection (a rise of the detector's flag), ``(rise, final)`` log indices: ``final`` is
    one sample after the flag falls (the isolator answers at the fall), or the run's last."""
    falls = np.flatnonzero(np.diff(flag) < -0.5) + 1
    out = []
    for rise in np.flatnonzero(np.diff(flag) > 0.5) + 1:
        later = falls[falls > rise]
        out.append((int(rise), int(min(later[0] + 1, len(t) - 1)) if len(later) else len(t) - 1))
    return out


def listed_contacts(result) -> list[dict]:
    """The contacts the isolator listed, per detection: its ``contacts`` rows as they stand when
    the detector releases the contact (or at the end of the run), those with a start. Each:
    ``index`` (its row), ``status`` (a name of ``STATUS``), ``body`` (the best body's name, None
    before a fit), ``candidates`` (an ambiguous answer's bodies, best first; the isolated body),
    ``margin`` and ``point_sigma_m`` (None where not finite), ``start`` (s, when the list took
    it up) and ``end`` (s, None while it acts)."""
    from observers.contacts.isolation import STATUS
    from observers.contacts.isolator import CONTACT, CONTACT_SIZE

    names = {v: k for k, v in STATUS.items()}
    body_names = result.locator.body_names
    field = lambda row, key: float(row[CONTACT[key][0]])  # noqa: E731
    out = []
    for _, final in detection_episodes(result.t, result["detector_contact"][:, 0]):
        for k, row in enumerate(result["isolator_contacts"][final].reshape(-1, CONTACT_SIZE + len(body_names))):
            start, end, body = field(row, "start"), field(row, "end"), int(field(row, "body"))
            if not np.isfinite(start):
                continue
            margin, sigma = field(row, "margin"), field(row, "point_sigma")
            out.append({"index": k, "status": names[int(field(row, "status"))],
                        "body": body_names[body] if body >= 0 else None,
                        "candidates": [body_names[int(b)] for b in row[CONTACT_SIZE:] if b >= 0],
                        "margin": margin if np.isfinite(margin) else None,
                        "point_sigma_m": sigma if np.isfinite(sigma) else None,
                        "start": start, "end": end if end >= 0 else None})
    return out


def listed_contact_line(contact: dict) -> str:
    """One entry of ``listed_contacts`` in words: its row, when it acted, its answer."""
    when = f"from {contact['start']:.3f} s" + (f" to {contact['end']:.3f} s" if contact["end"] is not None else "")
    if contact["status"] == "isolated":
        sigma = contact["point_sigma_m"]
        answer = f"isolated on {contact['body']}, {_margin(contact)}" + (
            f", point sigma {100 * sigma:.1f} cm" if sigma is not None else "")
    elif contact["status"] == "ambiguous":
        answer = f"ambiguous between {', '.join(contact['candidates'])}, {_margin(contact)}"
    else:
        answer = contact["status"] + (f" (best fit on {contact['body']})" if contact["body"] else "")
    return f"isolator's contact {contact['index']} {when}: {answer}"


def estimate_line(name: str, metrics: dict) -> str | None:
    """One estimate's force error in words (``compute_metrics``' entry): per contact when the run
    has several, its own ones (on its body) first, each with its RMS (N) and share of the true
    force; then the peak outside contact. None without a settled contact."""
    if "force_rms_norm" not in metrics:
        return None

    def error(entry):
        relative = entry.get("force_rms_relative")
        return f"{entry['force_rms_norm']:.4f} N" + (f" ({100 * relative:.2f} %)" if relative is not None else "")

    contacts = metrics.get("per_contact", [])
    if len(contacts) <= 1:
        text = f"force error RMS {error(metrics)} during contact"
    else:
        parts = []
        for entry in sorted(contacts, key=lambda e: not e["own"]):
            where = f"{'its contact on ' if entry['own'] else ''}{entry['body']} [{entry['start']:g}, {entry['end']:g}) s"
            parts.append(f"{where}: {error(entry)}" if "force_rms_norm" in entry else f"{where}: never alone")
        text = "force error RMS " + "; ".join(parts)
    if "peak_force_outside_contact" in metrics:
        text += f"; peak {metrics['peak_force_outside_contact']:.4f} N outside"
    if metrics.get("samples_not_valid"):
        text += f"; NOT VALID in {metrics['samples_not_valid']} samples (valid 0: see inspect)"
    return f"{name:>24s}: {text}"
