"""PNG figures in the manner of the paper's figures 3-6 (axonometric views). SI units.

Every function draws with a private :class:`matplotlib.figure.Figure` on the Agg canvas (no
pyplot state, no display needed) and writes the PNG atomically; each returns the path written.
"""

import io as _io

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LogNorm
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection
from mpl_toolkits.mplot3d.art3d import Poly3DCollection

from .io import write_bytes_atomic

__all__ = ["plot_forcedensities", "plot_thickness", "plot_deviation", "plot_wrinkling", "plot_taut_tradeoff"]

#: Colours of the tension-field states (taut, wrinkled, slack).
STATE_COLOURS = ((0.80, 0.86, 0.92, 1.0), (0.90, 0.45, 0.15, 1.0), (0.55, 0.10, 0.10, 1.0))


def _axes(vertices, title):
    fig = Figure(figsize=(7.0, 5.0), dpi=150)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(projection="3d")
    V = np.asarray(vertices, dtype=float)
    lo, hi = V.min(axis=0), V.max(axis=0)
    size = np.maximum(hi - lo, 1e-3 * max(float((hi - lo).max()), 1e-12))
    ax.set_xlim(lo[0], lo[0] + size[0])
    ax.set_ylim(lo[1], lo[1] + size[1])
    ax.set_zlim(lo[2], lo[2] + size[2])
    ax.set_box_aspect(tuple(size))  # true proportions
    ax.view_init(elev=30, azim=-60)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(title)
    return fig, ax


def _save(fig, path, inputs=()):
    buf = _io.BytesIO()
    fig.tight_layout()
    fig.savefig(buf, format="png")
    write_bytes_atomic(buf.getvalue(), path, inputs=inputs)
    return str(path)


def _faces(vertices, faces, values, ax, cmap, norm):
    V = np.asarray(vertices, dtype=float)
    polys = [V[list(f)] for f in faces]
    colours = ScalarMappable(norm=norm, cmap=cmap).to_rgba(np.asarray(values, dtype=float))
    ax.add_collection3d(Poly3DCollection(polys, facecolors=colours, edgecolors=(0, 0, 0, 0.25), linewidths=0.2))


def _cables(vertices, cables, forces, ax):
    """Cables as thick dark-red lines, width growing with the force (N); labelled in the legend."""
    if cables is None or not len(cables):
        return
    V = np.asarray(vertices, dtype=float)
    C = np.asarray(cables, dtype=int).reshape(-1, 2)
    F = np.ones(len(C)) if forces is None else np.abs(np.asarray(forces, dtype=float))
    width = 1.0 + 3.0 * F / max(float(F.max()), 1e-300)
    ax.add_collection3d(Line3DCollection(V[C], colors="darkred", linewidths=width,
                                         label="cables (max {:.3g} kN)".format(float(F.max()) / 1e3)
                                         if forces is not None else "cables"))
    ax.legend(loc="upper left", fontsize=7)


def plot_forcedensities(path, *, vertices, edges, forcedensities, fixed=(), reactions=None, title=None):
    """Fitted network: edges coloured and sized by force density (N/m), reactions in green.

    Parameters
    ----------
    path : str
        PNG to write.
    vertices : array_like (n, 3)
        Equilibrium vertices (m).
    edges : array_like of int (m, 2)
    forcedensities : array_like (m,)
        Force densities q (N/m).
    fixed : array_like of int
        Supports, drawn as black dots.
    reactions : array_like (n, 3), optional
        Support reactions (N), drawn as green lines scaled to 10 % of the model size at the largest.

    Returns
    -------
    str
    """
    V = np.asarray(vertices, dtype=float)
    E = np.asarray(edges, dtype=int)
    q = np.asarray(forcedensities, dtype=float)
    fig, ax = _axes(V, title or "Fitted force densities")
    if q.min() > 0 and q.max() > 100 * q.min():  # wide range (ribs, creases): logarithmic colours
        norm = LogNorm(q.min(), q.max())
    else:
        norm = Normalize(q.min(), q.max() if q.max() > q.min() else q.min() + 1.0)
    sm = ScalarMappable(norm=norm, cmap="plasma_r")
    width = 0.4 + 2.0 * norm(q)
    ax.add_collection3d(Line3DCollection(V[E], colors=sm.to_rgba(q), linewidths=width))
    fixed = np.asarray(fixed, dtype=int)
    if fixed.size:
        ax.scatter(*V[fixed].T, s=3, c="k")
    if reactions is not None:
        R = np.asarray(reactions, dtype=float)[fixed] if fixed.size else np.zeros((0, 3))
        rmax = np.linalg.norm(R, axis=1).max() if len(R) else 0.0
        if rmax > 0:
            scale = 0.1 * np.ptp(V, axis=0).max() / rmax
            ends = V[fixed] - scale * R  # the reaction the support exerts on the network, drawn into it
            ax.add_collection3d(Line3DCollection(np.stack([V[fixed], ends], axis=1), colors="g", linewidths=0.8))
    fig.colorbar(sm, ax=ax, shrink=0.6, pad=0.12, label="force density q (N/m)")
    return _save(fig, path)


def plot_thickness(path, *, vertices, faces, thickness, bounds=None, title=None, cables=None, cable_forces=None):
    """Membrane faces coloured by relative thickness t / t0.

    Parameters
    ----------
    path : str
    vertices : array_like (n, 3)
        Positions to draw (m), e.g. the inflated membrane.
    faces : sequence of sequences of int
    thickness : array_like (F,)
        Relative thickness per face.
    bounds : (float, float), optional
        Colour range (default the thickness bounds of the data).
    cables : array_like of int (m, 2), optional
        Vertex pairs of the cables of a hybrid materialisation, drawn as lines.
    cable_forces : array_like (m,), optional
        Their forces (N): line width.

    Returns
    -------
    str
    """
    t = np.asarray(thickness, dtype=float)
    lo, hi = bounds if bounds is not None else (t.min(), t.max())
    fig, ax = _axes(vertices, title or "Optimised membrane thickness")
    norm = Normalize(lo, hi if hi > lo else lo + 1.0)
    _faces(vertices, faces, t, ax, "viridis", norm)
    _cables(vertices, cables, cable_forces, ax)
    fig.colorbar(ScalarMappable(norm=norm, cmap="viridis"), ax=ax, shrink=0.6, pad=0.12, label="thickness / standard membrane")
    return _save(fig, path)


def plot_wrinkling(path, *, vertices, triangles, state, direction=None, title=None):
    """FEM triangles coloured by their tension-field state, with the wrinkle direction.

    Parameters
    ----------
    path : str
    vertices : array_like (N, 3)
        Inflated positions (m).
    triangles : array_like (T, 3) of int
    state : array_like (T,) of int
        0 taut, 1 wrinkled, 2 slack.
    direction : array_like (T, 3), optional
        Unit tension direction of the wrinkled triangles (the wrinkles run along it), drawn as a
        short segment through each wrinkled triangle's centroid.

    Returns
    -------
    str
    """
    V, T = np.asarray(vertices, dtype=float), np.asarray(triangles, dtype=int)
    s = np.asarray(state, dtype=int)
    area = 0.5 * np.linalg.norm(np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]]), axis=1)
    total = float(area.sum()) or 1.0
    ratio = [float(area[s == k].sum()) / total for k in range(3)]
    fig, ax = _axes(V, title or "Tension field: wrinkled {:.1%}, slack {:.1%} of the area".format(ratio[1], ratio[2]))
    colours = [STATE_COLOURS[k] for k in s]
    ax.add_collection3d(Poly3DCollection(list(V[T]), facecolors=colours, edgecolors=(0, 0, 0, 0.15), linewidths=0.2))
    if direction is not None:
        d = np.asarray(direction, dtype=float)
        w = np.flatnonzero(s == 1)
        if len(w):
            c = V[T[w]].mean(axis=1)
            half = 0.4 * np.sqrt(area[w])[:, None] * d[w]
            ax.add_collection3d(Line3DCollection(np.stack([c - half, c + half], axis=1), colors="k", linewidths=0.5))
    for k, name in enumerate(("taut", "wrinkled", "slack")):
        ax.plot([], [], [], "s", color=STATE_COLOURS[k], label=name)
    ax.legend(loc="upper left")
    return _save(fig, path)


def plot_taut_tradeoff(rows, path, *, title="Deviation against wrinkled area", inputs=()):
    """The trade-off of the taut penalty: max deviation (% of span) against the wrinkled area of
    the grouped membrane, one point per run of a study, labelled by its ``taut_weight``.

    Parameters
    ----------
    rows : list of dict
        Study rows (:data:`compas_pneuform.study.COLUMNS`) with ``taut_weight``,
        ``wrinkled_area_ratio`` and ``max_deviation`` (fraction of the span).
    path : str

    Returns
    -------
    str
    """
    rows = sorted((r for r in rows if r.get("wrinkled_area_ratio") is not None), key=lambda r: r["taut_weight"])
    fig = Figure(figsize=(6.0, 4.2), dpi=150)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    x = [100.0 * r["wrinkled_area_ratio"] for r in rows]
    y = [100.0 * r["max_deviation"] for r in rows]
    ax.plot(x, y, "o-", color="tab:blue")
    for r, xi, yi in zip(rows, x, y):
        ax.annotate("w = {:g}".format(r["taut_weight"]), (xi, yi), textcoords="offset points", xytext=(5, 5), fontsize=8)
    ax.set_xlabel("wrinkled area of the grouped membrane (%)")
    ax.set_ylabel("max deviation (% of span)")
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    return _save(fig, path, inputs=inputs)


def plot_deviation(path, *, vertices, faces, deviation, span=None, title=None, cables=None, cable_forces=None):
    """Membrane faces coloured by the mean deviation of their vertices from the target.

    Parameters
    ----------
    path : str
    vertices : array_like (n, 3)
        Inflated positions (m).
    faces : sequence of sequences of int
    deviation : array_like (n,)
        Distance of each vertex to the target surface (m).
    span : float, optional
        Largest span (m); with it the colour bar is in percent of the span.
    cables, cable_forces : optional
        As in :func:`plot_thickness`.

    Returns
    -------
    str
    """
    d = np.asarray(deviation, dtype=float)
    per_face = np.array([d[list(f)].mean() for f in faces])
    unit, label = (100.0 / span, "deviation (% of span)") if span else (1.0, "deviation (m)")
    fig, ax = _axes(vertices, title or "Deviation from the target (max {:.3g} {})".format(
        d.max() * unit, "% of span" if span else "m"))
    norm = Normalize(0.0, max(d.max() * unit, 1e-12))
    _faces(vertices, faces, per_face * unit, ax, "magma_r", norm)
    _cables(vertices, cables, cable_forces, ax)
    fig.colorbar(ScalarMappable(norm=norm, cmap="magma_r"), ax=ax, shrink=0.6, pad=0.12, label=label)
    return _save(fig, path)


# -- studies ---------------------------------------------------------------------------------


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


def plot_study(rows, path, *, title="Study", column="max_deviation", inputs=(), known=None):
    """Plot every run: total time (s) against ``column`` (relative to span, shown in %).

    One panel per sweep (those of ``known``, ``{sweep: (setting, values)}``, first, in its order,
    then the others by name); each panel shows its own runs and the baseline (labelled with the
    swept value), and the Pareto front of *all* runs in grey. The file is written atomically.

    Returns
    -------
    dict
        ``{sweep: [(run, time_s, deviation), ...]}``: the points drawn as markers in each panel
        (the figure's own artist data); a failed run (``error`` filled) has deviation None and is
        drawn as a red cross at the top of its panel, at the time it took to fail.
    """
    known = known or {}
    sweeps = [s for s in known if any(r["sweep"] == s for r in rows)]
    sweeps += sorted({r["sweep"] for r in rows} - set(sweeps) - {"baseline"})
    if not sweeps:
        sweeps = ["baseline"]
    failed = [bool(r.get("error")) for r in rows]
    times = [float(r.get("total_time_s") or 0.0) if np.isfinite(float(r.get("total_time_s") or 0.0)) else 0.0
             for r in rows]
    devs = [float("nan") if bad or r.get(column) is None else 100.0 * r[column] for bad, r in zip(failed, rows)]
    finite = [d for d in devs if np.isfinite(d) and d > 0]
    ceiling = 2.0 * max(finite) if finite else 1.0  # failed runs are drawn at this height, as red crosses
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
        setting = known.get(sweep, ("level",))[0]
        markers = []
        for i in idx:
            if failed[i]:  # a failed run: a red cross at the top, at the time it took to fail
                (line,) = ax.plot([times[i]], [ceiling], "X", ms=9, color="C3", mec="k", zorder=4,
                                  gid="run{}-failed".format(rows[i]["run"]))
                markers.append(line)
                ax.annotate("{} failed".format(_label(rows[i], setting)), (times[i], ceiling), textcoords="offset points",
                            xytext=(5, -10), fontsize=7, color="C3")
                continue
            on_front = i in front
            (line,) = ax.plot([times[i]], [devs[i]], "o" if rows[i]["sweep"] != "baseline" else "s", ms=7,
                              mfc="C3" if on_front else "C0", mec="k", zorder=3, gid="run{}".format(rows[i]["run"]))
            markers.append(line)
            ax.annotate(_label(rows[i], setting), (times[i], devs[i]), textcoords="offset points", xytext=(5, 4),
                        fontsize=7)
        if sweep == "resolution":  # the discretisation error of the same runs, by level
            for col, style, label in (("surface_error", "x--C2", "surface error of the membrane"),
                                      ("fit_max_deviation", "+:C1", "max deviation of the fit")):
                ref = sorted((rows[i]["level"], times[i], 100.0 * rows[i][col]) for i in idx if not failed[i])
                ax.plot([r[1] for r in ref], [r[2] for r in ref], style, zorder=2, label=label)
            ax.legend(fontsize=7, loc="best")
        plotted[sweep] = [(int(rows[i]["run"]), float(m.get_xdata()[0]),
                           None if failed[i] else float(m.get_ydata()[0]) / 100.0) for i, m in zip(idx, markers)]
        ax.set_title("{} ({})".format(sweep, setting), fontsize=9)
        ax.set_xlabel("total time (s)")
        ax.set_yscale("log")
        ax.grid(True, which="both", alpha=0.3)
    for row in grid:
        row[0].set_ylabel("max deviation (% of span)")
    axes[0][0].legend(fontsize=7, loc="best")
    fig.suptitle("{}: square = baseline, red = on the Pareto front{}".format(
        title, ", red cross = failed run ({} of {})".format(sum(failed), len(rows)) if any(failed) else ""), fontsize=10)
    fig.tight_layout()
    buf = _io.BytesIO()
    fig.savefig(buf, format="png")
    write_bytes_atomic(buf.getvalue(), path, inputs=inputs)
    return plotted
