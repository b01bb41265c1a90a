"""The figure of a study: deviation against time, one panel per swept setting, Pareto front marked."""

import numpy as np

__all__ = ["pareto_front", "plot_study"]


def pareto_front(times, deviations):
    """Indices of the runs no other run beats in both time and deviation (sorted by time).

    Examples
    --------
    >>> pareto_front([1.0, 2.0, 3.0, 4.0], [0.5, 0.6, 0.2, 0.1])
    [0, 2, 3]
    """
    t, d = np.asarray(times, float), np.asarray(deviations, float)
    order = np.lexsort((d, t))
    front, best = [], np.inf
    for i in order:
        if d[i] < best:
            front.append(int(i))
            best = d[i]
    return front


def _label(row, setting):
    v = row[setting]
    return "{:.0e}".format(v) if isinstance(v, float) else str(v)


def plot_study(rows, path, *, title="Study", column="max_deviation", inputs=()):
    """Plot every run: total time (s) against ``column`` (relative to span, shown in %).

    One panel per sweep; each panel shows its own runs and the baseline (labelled with the
    swept value), and the Pareto front of *all* runs in grey. The file is written atomically.

    Returns
    -------
    dict
        ``{sweep: [(run, time_s, deviation), ...]}``: the points drawn as markers in each panel
        (the figure's own artist data).
    """
    import io as _io

    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from .io import write_bytes_atomic
    from .study import SWEEPS

    sweeps = [s for s in SWEEPS if any(r["sweep"] == s for r in rows)]
    sweeps += sorted({r["sweep"] for r in rows} - set(sweeps) - {"baseline"})
    if not sweeps:
        sweeps = ["baseline"]
    times = [r["total_time_s"] for r in rows]
    devs = [100.0 * r[column] for r in rows]
    front = pareto_front(times, devs)
    n = len(sweeps)
    ncols = min(n, 3)
    nrows = -(-n // ncols)
    fig = Figure(figsize=(4.2 * ncols, 3.6 * nrows + 0.4), dpi=130)
    FigureCanvasAgg(fig)
    grid = fig.subplots(nrows, ncols, squeeze=False, sharey=True)
    for ax in grid.ravel()[n:]:
        ax.set_visible(False)
    axes = [grid.ravel()[:n]]
    plotted = {}
    for ax, sweep in zip(axes[0], sweeps):
        ax.plot([times[i] for i in front], [devs[i] for i in front], "-", color="0.75", lw=2, zorder=1,
                label="Pareto front (all runs)")
        idx = [i for i, r in enumerate(rows) if r["sweep"] in (sweep, "baseline")]
        setting = SWEEPS.get(sweep, ("level",))[0]
        markers = []
        for i in idx:
            on_front = i in front
            (line,) = ax.plot([times[i]], [devs[i]], "o" if rows[i]["sweep"] != "baseline" else "s", ms=7,
                              mfc="C3" if on_front else "C0", mec="k", zorder=3, gid="run{}".format(rows[i]["run"]))
            markers.append(line)
            ax.annotate(_label(rows[i], setting), (times[i], devs[i]), textcoords="offset points", xytext=(5, 4),
                        fontsize=7)
        if sweep == "resolution":  # the discretisation error of the same runs, by level
            for col, style, label in (("surface_error", "x--C2", "surface error of the membrane"),
                                      ("fit_max_deviation", "+:C1", "max deviation of the fit")):
                ref = sorted((rows[i]["level"], times[i], 100.0 * rows[i][col]) for i in idx)
                ax.plot([r[1] for r in ref], [r[2] for r in ref], style, zorder=2, label=label)
            ax.legend(fontsize=7, loc="best")
        plotted[sweep] = [(int(rows[i]["run"]), float(m.get_xdata()[0]), float(m.get_ydata()[0]) / 100.0)
                          for i, m in zip(idx, markers)]
        ax.set_title("{} ({})".format(sweep, setting), fontsize=9)
        ax.set_xlabel("total time (s)")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    for row in grid:
        row[0].set_ylabel("max deviation (% of span)")
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle("{}: square = baseline, red = on the Pareto front".format(title), fontsize=10)
    fig.tight_layout()
    buf = _io.BytesIO()
    fig.savefig(buf, format="png")
    write_bytes_atomic(buf.getvalue(), path, inputs=inputs)
    return plotted
