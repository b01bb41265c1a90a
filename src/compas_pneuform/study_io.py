"""The rows of a study as files: CSV (exact floats), Markdown, and the column list. SI units."""

import csv
import io as io_text

import numpy as np

__all__ = ["COLUMNS", "read_csv", "refinement_rate", "to_csv", "to_markdown"]

#: The CSV columns: settings, then times (s), then deviations (relative to the span unless "_m"), then
#: ``error``: empty for a run that finished, else why it failed (one line: its error, or the time limit).
COLUMNS = ["run", "sweep", "level", "tol", "fit_method", "materialise_method", "materials", "fit_maxiter",
           "materialise_maxiter", "grouped_maxiter", "ga_generations", "ga_popsize", "vertices", "faces",
           "fit_time_s", "materialise_time_s", "group_time_s", "total_time_s",
           "fit_max_deviation", "fit_mean_deviation", "materialise_max_deviation", "materialise_mean_deviation",
           "max_deviation", "mean_deviation", "surface_error", "max_deviation_m", "span_m",
           "fit_converged", "materialise_converged", "grouped_converged", "error",
           "taut_weight", "wrinkled_area_ratio", "slack_area_ratio"]


def _fmt(value):
    if isinstance(value, float):
        return repr(value)
    return "" if value is None else str(value)


def to_csv(rows):
    """The rows as CSV text (columns :data:`COLUMNS`; floats written exactly, with ``repr``)."""
    out = io_text.StringIO()
    writer = csv.writer(out, lineterminator="\n")  # quotes a field with a comma (an error message)
    writer.writerow(COLUMNS)
    for row in rows:
        writer.writerow([_fmt(row.get(c)) for c in COLUMNS])
    return out.getvalue()


def read_csv(path):
    """Rows of a ``study.csv`` (numbers as float/int, booleans as bool)."""
    def parse(v):
        if v in ("True", "False"):
            return v == "True"
        for cast in (int, float):
            try:
                return cast(v)
            except ValueError:
                pass
        return v if v != "" else None

    with open(path, newline="") as f:
        return [{k: parse(v) for k, v in row.items()} for row in csv.DictReader(f)]


def to_markdown(rows, *, title="Study"):
    """A Markdown table of the runs: settings, stage times (s) and deviations (% of span)."""
    head = ["run", "sweep", "level", "tol", "fit", "materialise", "k", "vertices", "fit s", "materialise s",
            "group s", "total s", "fit max %", "max %", "mean %", "surface error %", "converged (fit/mat/grp)"]
    out = ["## " + title, "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    yn = lambda b: "y" if b else "n"  # noqa: E731
    failed = [r for r in rows if r.get("error")]
    for r in rows:
        if r.get("error"):
            cells = [r["run"], r["sweep"], r["level"], "{:.0e}".format(r["tol"]), r["fit_method"],
                     r["materialise_method"], r["materials"], "-", "-", "-", "-", "{:.1f}".format(r["total_time_s"]),
                     "-", "-", "-", "-", "**failed**"]
            out.append("| " + " | ".join(str(c) for c in cells) + " |")
            continue
        cells = [r["run"], r["sweep"], r["level"], "{:.0e}".format(r["tol"]), r["fit_method"], r["materialise_method"],
                 r["materials"], r["vertices"]]
        cells += ["{:.1f}".format(r[c]) for c in ("fit_time_s", "materialise_time_s", "group_time_s", "total_time_s")]
        cells += ["{:.3g}".format(100 * r[c]) for c in ("fit_max_deviation", "max_deviation", "mean_deviation", "surface_error")]
        cells.append("/".join(yn(r[c]) for c in ("fit_converged", "materialise_converged", "grouped_converged")))
        out.append("| " + " | ".join(str(c) for c in cells) + " |")
    out += ["", "Deviations: max / mean distance of the free target vertices of the grouped, inflated membrane "
            "to the reference surface, in % of the span; surface error: the largest distance of its vertices, "
            "edge midpoints and triangle centroids. Times: wall clock per stage (s)."]
    if failed:
        out += ["", "Failed runs ({} of {}; total s: the time until the failure):".format(len(failed), len(rows)), ""]
        out += ["- run {} ({}): {}".format(r["run"], r["sweep"], r["error"]) for r in failed]
    return "\n".join(out) + "\n"


def refinement_rate(rows, column="surface_error"):
    """Observed order p of ``column`` under refinement (h halves per level): least squares of
    log2(error) against level over the baseline and resolution rows; returns (levels, errors, p)."""
    pts = sorted({(r["level"], r[column]) for r in rows
                  if r["sweep"] in ("baseline", "resolution") and not r.get("error") and r.get(column) is not None})
    levels = np.array([p[0] for p in pts], float)
    errors = np.array([p[1] for p in pts], float)
    p = float(-np.polyfit(levels, np.log2(errors), 1)[0]) if len(pts) > 1 else float("nan")
    return levels.tolist(), errors.tolist(), p
