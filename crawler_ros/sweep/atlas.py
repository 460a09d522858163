"""``atlas.png``: motility maps of a sweep, with the closed-form thresholds where they apply.

One panel per gait (and per closed-loop setting if it is varied). Over the first two numeric
varied parameters the chosen column is a colour map (displacement: blue backward, red
forward, grey where the crawler does not move at all; contraction: 0 to 1); with one numeric
parameter, a line per panel. Varied parameters beyond those are held at their first value
(said in the title).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..model import closed_forms
from .spec import SpecError, Sweep, segments_value

#: |displacement per period| at most this, relative to the longest body of the sweep, is no
#: motion: the round-off of an exact orbit that does not move (docs/model.md, "Exact limit
#: cycles"). Not a physical threshold: the orbits are solved, not iterated to a tolerance.
ROUND_OFF = 1e-14
#: Columns mapped on a log scale (counts and ratios spanning decades).
LOG_COLUMNS = ("periods_to_periodic", "periods_run", "cost_of_transport")
#: Columns with a fixed range: the contraction is a spectral radius in [0, 1] (1: a family).
FIXED_RANGE = {"contraction": (0.0, 1.0)}
#: A varied parameter beyond the two axes with at most this many values gets panels (at most
#: MAX_PANELS in all; the others are held at their first value).
MAX_PANEL_VALUES = 6
MAX_PANELS = 16
#: pyarrow's table and column types (``pyarrow.Table``, ``ChunkedArray``): pyarrow has no
#: stubs, so they are Any to the type checker.
ArrowTable = Any
ArrowColumn = Any
DERIVED = {"displacement_per_stroke": ("displacement_per_period", "stroke_per_period")}
LABELS = {"friction_backward": "F-", "friction_forward": "F+", "amplitude": "amplitude eta tau",
          "stiffness": "k", "rest_length": "L", "segments": "N", "phase_duration": "tau"}


def _column(table: ArrowTable, column: str) -> NDArray[np.float64]:
    """A result column as floats (null -> NaN), or a derived one."""
    if column in DERIVED:
        a, b = DERIVED[column]
        with np.errstate(divide="ignore", invalid="ignore"):
            return _column(table, a) / _column(table, b)
    return np.array(table.column(column).to_numpy(zero_copy_only=False), dtype=float)


def _key(v: object) -> str:
    """A value as the text panels are matched by (lists as tuples)."""
    return str(tuple(v)) if isinstance(v, (list, tuple)) else str(v)


def _keys(col: ArrowColumn) -> np.ndarray:
    """A column's values as match keys, vectorised where the type allows."""
    import pyarrow as pa

    if pa.types.is_list(col.type):
        return np.array([_key(v) for v in col.to_pylist()])
    return np.asarray(col.to_numpy(zero_copy_only=False)).astype(str)


def _distinct(col: ArrowColumn, keys: np.ndarray) -> list[object]:
    """The distinct values of a column, in sorted order, as Python values."""
    _, first = np.unique(keys, return_index=True)
    out = [col[int(i)].as_py() for i in first]
    out = [tuple(v) if isinstance(v, list) else v for v in out]
    return sorted(out, key=lambda v: (str(type(v)), v))


def _uniform(v: object) -> float | None:
    if isinstance(v, (tuple, list)):
        return float(v[0]) if len(set(v)) == 1 else None
    if not isinstance(v, (int, float)):
        raise TypeError(f"{type(v).__name__} where a crawler value belongs")
    return float(v)


def _n(sweep: Sweep, base: Mapping[str, object]) -> int:
    """N of a panel: its own, or the sweep's crawler's."""
    n = base.get("segments")
    return segments_value(n) if n else _segments(sweep)


def _threshold_curve(sweep: Sweep, fixed: Mapping[str, object], x: str, y: str,
                     xs: Sequence[float], ys: Sequence[float]
                     ) -> tuple[list[float], list[float], str] | None:
    """Points (x, y) of the threshold in this panel: one axis must be the amplitude."""
    if "amplitude" not in (x, y) or fixed.get("closed_loop"):
        return None
    other = y if x == "amplitude" else x
    line = np.linspace(min(xs if other == x else ys), max(xs if other == x else ys), 200)
    base = {**sweep.crawler, **sweep.gait, **fixed}
    n = _n(sweep, base)
    px: list[float] = []
    py: list[float] = []
    label = ""
    for v in line:
        p = {**base, other: float(v)}
        k, length = _uniform(p["stiffness"]), _uniform(p["rest_length"])
        fp, fm = _uniform(p["friction_forward"]), _uniform(p["friction_backward"])
        if k is None or length is None or fp is None or fm is None:
            return None
        t = closed_forms.threshold(str(p.get("gait", p["name"])), n, k, fp, fm)
        amp = math.nan if t is None else t.amplitude
        label = t.formula if t is not None else label
        px.append(amp if x == "amplitude" else v)
        py.append(v if x == "amplitude" else amp)
    if not label:
        return None
    return px, py, label


def _lean_bound(sweep: Sweep, fixed: Mapping[str, object], x: str, y: str
                ) -> tuple[str, float] | None:
    """Backward motility needs F- < N F+ (docs/model.md): where an F- axis crosses it, for lean."""
    base = {**sweep.crawler, **sweep.gait, **fixed}
    if str(base.get("gait", base["name"])) != "lean" or "friction_backward" not in (x, y):
        return None
    fp = _uniform(base["friction_forward"])
    if fp is None or "friction_forward" in (x, y):
        return None
    n = _n(sweep, base)
    return ("x" if x == "friction_backward" else "y"), n * fp


def _most_segments(sweep: Sweep) -> int:
    """The largest N of the sweep (its body is at most that many of the longest segment)."""
    for a in sweep.axes:
        if a.name == "segments":
            values = ([segments_value(v) for v in a.values] if a.values is not None
                      else [int(a.high)])
            return max(values)
    return _segments(sweep)


def _segments(sweep: Sweep) -> int:
    for key in ("stiffness", "rest_length"):
        v = sweep.crawler[key]
        if isinstance(v, tuple):
            return len(v)
    return 2


#: The atlas's resolution unless asked (``--dpi``): a screen's.
DPI = 72


def draw_atlas(sweep: Sweep, results: str | Path, output: str | Path,
               column: str = "displacement_per_period", dpi: int = DPI) -> None:
    """Draw the motility maps of ``results`` (the sweep's results.parquet) into ``output``
    (its suffix picks the format) at ``dpi``."""
    try:
        import matplotlib
    except ImportError:
        raise SpecError("atlas", "needs matplotlib: pip install 'crawler_ros[plot]' "
                                 "(or --no-atlas)") from None
    import pyarrow.parquet as pq

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm, Normalize, TwoSlopeNorm

    table = pq.read_table(results)
    kinds = sweep.column_types()
    numeric = [n for n in sweep.names if kinds[n] in ("float", "int")]
    # maps: a panel per gait and closed-loop setting; lines: a panel per gait, a line each
    split: list[str] = [n for n in ("gait", "closed_loop") if n in kinds and (n == "gait" or
                                                                   len(numeric) >= 2)]
    series = [n for n in ("closed_loop",) if n in kinds and n not in split]
    keys = {n: _keys(table.column(n)) for n in sweep.names if n not in numeric[:2]}
    split += [n for n in sweep.names if n not in split + series + numeric[:2]
              and len(np.unique(keys[n])) <= MAX_PANEL_VALUES]
    panels: list[dict[str, object]] = [{}]
    for n in list(split):
        if len(panels) * len(np.unique(keys[n])) > MAX_PANELS:
            split.remove(n)  # held at its first value instead
            continue
        panels = [{**p, n: v} for p in panels for v in _distinct(table.column(n), keys[n])]
    axes_names = numeric[:2]
    rest = [n for n in sweep.names if n not in axes_names and n not in split + series]
    fixed_rest = {n: table.column(n)[0].as_py() for n in rest}
    values = _column(table, column)
    num = {n: table.column(n).to_numpy().astype(float) for n in axes_names}
    is_motion = column in ("displacement_per_period", "displacement_per_stroke")
    cols = math.ceil(math.sqrt(len(panels)))
    rows = -(-len(panels) // cols)
    fig, axs = plt.subplots(rows, cols, figsize=(3.6 * cols + 1.2, 3.0 * rows), squeeze=False,
                            layout="constrained")
    finite = values[np.isfinite(values)]
    scale = float(np.max(np.abs(finite))) if finite.size else 1.0
    lengths = [sweep.crawler["rest_length"]] + [
        v for a in sweep.axes if a.name == "rest_length" for v in
        (a.values if a.values is not None else (a.low, a.high))]
    lmax = max(max(v) if isinstance(v, tuple) else v for v in lengths)
    body = float(lmax) * _most_segments(sweep)
    # no motion: from the displacement itself, whichever motion column is drawn
    still_points = np.abs(_column(table, "displacement_per_period")) <= ROUND_OFF * body
    mappable = None
    shared: Normalize
    if is_motion:
        shared = TwoSlopeNorm(0.0, -scale - 1e-300, scale + 1e-300)
    elif column in FIXED_RANGE:
        shared = Normalize(*FIXED_RANGE[column])
    elif column in LOG_COLUMNS and finite.size and finite.min() > 0:
        shared = LogNorm(finite.min(), max(finite.max(), finite.min() * 10))
    else:
        shared = Normalize(*(finite.min(), finite.max()) if finite.size else (0, 1))
    for ax, panel in zip(axs.flat, panels):
        keep = np.ones(len(values), bool)
        for n, v in {**panel, **fixed_rest}.items():
            keep &= keys[n] == _key(v)
        idx = np.flatnonzero(keep)
        title = ", ".join(f"{n}={v}" for n, v in {**panel, **fixed_rest}.items()) or column
        ax.set_title(title, fontsize=9)
        if len(axes_names) < 2:
            x = axes_names[0] if axes_names else None
            groups: list[tuple[object, ...]] = [()] if not series else [(v,) for v in _distinct(
                table.column(series[0]), keys[series[0]])]
            for g in groups:
                sel = idx[keys[series[0]][idx] == _key(g[0])] if series else idx
                xs = num[x][sel] if x else np.arange(len(sel), dtype=float)
                order = np.argsort(xs, kind="stable")
                label = ", ".join(f"{n}={v}" for n, v in zip(series, g)) or None
                ax.plot(xs[order], values[sel][order], marker=".", lw=1.2, label=label)
            if series:
                ax.legend(loc="best", fontsize=7)
            ax.set_xlabel(LABELS.get(x or "", x or "point"))
            ax.set_ylabel(column)
            ax.grid(alpha=0.3)
            continue
        x, y = axes_names
        xs, ys = num[x][idx], num[y][idx]
        vs = values[idx]
        norm, cmap = shared, "RdBu_r" if is_motion else "viridis"
        ux, uy = np.unique(xs), np.unique(ys)
        if sweep.random_count is None and len(ux) * len(uy) == len(idx) and len(ux) > 1 < len(uy):
            grid = np.full((len(uy), len(ux)), np.nan)
            grid[np.searchsorted(uy, ys), np.searchsorted(ux, xs)] = vs
            mappable = ax.pcolormesh(ux, uy, grid, cmap=cmap, norm=norm, shading="nearest")
            if is_motion:
                still = np.full((len(uy), len(ux)), np.nan)
                still[np.searchsorted(uy, ys), np.searchsorted(ux, xs)] = np.where(
                    still_points[idx], 1.0, np.nan)
                ax.pcolormesh(ux, uy, still, cmap="Greys", vmin=0, vmax=3, shading="nearest")
        else:
            mappable = ax.scatter(xs, ys, c=vs, cmap=cmap, norm=norm, s=8)
            if is_motion:
                z = still_points[idx]
                ax.scatter(xs[z], ys[z], c="#bbbbbb", s=8)
        curve = _threshold_curve(sweep, {**panel, **fixed_rest}, x, y, xs, ys)
        if curve is not None:
            ax.plot(curve[0], curve[1], "k--", lw=1.2, label=curve[2])
            ax.legend(loc="lower right", fontsize=7)  # "best" scans every cell
            ax.set_xlim(xs.min(), xs.max())
            ax.set_ylim(ys.min(), ys.max())
        bound = _lean_bound(sweep, {**panel, **fixed_rest}, x, y)
        if bound is not None:
            (ax.axvline if bound[0] == "x" else ax.axhline)(bound[1], color="k", ls=":",
                                                            lw=1.2, label="F- = N F+")
            ax.legend(loc="lower right", fontsize=7)  # "best" scans every cell
        for name, setter in ((x, ax.set_xscale), (y, ax.set_yscale)):
            if any(a.name == name and a.log for a in sweep.axes):
                setter("log")
        ax.set_xlabel(LABELS.get(x, x))
        ax.set_ylabel(LABELS.get(y, y))
    for ax in list(axs.flat)[len(panels):]:
        ax.set_visible(False)
    if mappable is not None:
        bar = fig.colorbar(mappable, ax=axs, shrink=0.85)
        bar.set_label(column + (" (grey: no motion)" if is_motion else
                                " (1: a family of orbits)" if column == "contraction" else ""))
    fig.savefig(output, dpi=dpi)
    plt.close(fig)
