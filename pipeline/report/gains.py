"""EMG-assisted gains per electrode across the cohort: does the recruitment respect the EMG?

From the cohort table's ``gain_<electrode>`` columns (each subject-task's force-weighted median
gain of the electrode's fascicles, pipeline.analysis) and ``rhythm_prior_at_bound``."""

from __future__ import annotations

import pandas as pd

from pipeline.report.html import table
from pipeline.vocabulary import ELECTRODES

__all__ = ["RESPECTED", "gain_summary", "gains_section"]

# A median gain within a factor of 3 of 1 counts as the electrode's EMG respected (the band
# the project's acceptance of the EMG-assisted mode uses; reporting only).
RESPECTED = (1.0 / 3.0, 3.0)


def gain_summary(data: pd.DataFrame) -> pd.DataFrame:
    """One row per electrode: subject-tasks with a gain, median, quartiles, range and the
    share within ``RESPECTED``; an electrode without a gain column or value is left out."""
    rows = []
    for e in ELECTRODES:
        col = f"gain_{e}"
        if col not in data:
            continue
        g = pd.to_numeric(data[col], errors="coerce").dropna()
        if g.empty:
            continue
        inside = ((g >= RESPECTED[0]) & (g <= RESPECTED[1])).mean()
        rows.append({"electrode": e, "n": int(g.size), "median": g.median(),
                     "q25": g.quantile(0.25), "q75": g.quantile(0.75), "min": g.min(),
                     "max": g.max(), "share_within_1/3_to_3": inside})
    return pd.DataFrame(rows, columns=["electrode", "n", "median", "q25", "q75", "min", "max",
                                       "share_within_1/3_to_3"])


def gains_section(summary: pd.DataFrame, data: pd.DataFrame) -> str:
    if summary.empty:
        return ("<p class=\"note\">The cohort table has no EMG-assisted gains "
                "(gain_&lt;electrode&gt; columns).</p>")
    body = ("<p>Each subject-task's gain of an electrode is the median, weighted by the "
            "EMG-estimated force, of its fascicles' gains (seed 003 Eq. 2-3); 1 means the "
            "force the EMG predicts. Across the cohort:</p>")
    body += table(
        ["electrode", "subject-tasks", "median", "quartiles", "range",
         "within 1/3-3"],
        [[e, f"{n}", f"{m:.2f}", f"{a:.2f}-{b:.2f}", f"{lo:.2f}-{hi:.2f}", f"{s:.0%}"]
         for e, n, m, a, b, lo, hi, s in summary.itertuples(index=False)])
    if "rhythm_prior_at_bound" in data:
        at = data["rhythm_prior_at_bound"].fillna("").astype(str)
        n_at = int((at != "").sum())
        body += (f"<p class=\"note\">{n_at} of {len(at)} subject-tasks have a rhythm "
                 "departure at its bound (4 prior SDs): there the EMG pattern, the kinematics "
                 "and the model disagree (docs/model.md section 5).</p>")
    return body
