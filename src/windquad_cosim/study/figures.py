"""The figures of the study reports, drawn on matplotlib Figure objects (never
through pyplot); document.figure_png turns one into an Image block.

The campaign report's: every main metric against a swept parameter, and the
time series of one run (trajectory, tracking error, wind and its estimate,
heading, heading rate, v_q and tau_psi; docs/model.md section 5). The reproduction's:
the paper's figures 5 to 12, Remark 1 and the robustness maps."""

from __future__ import annotations

import math
import textwrap
from pathlib import PurePath

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import FuncFormatter

from ..campaign.metrics import wrap
from .document import DPI, fmt, is_missing

# ----------------------------------------------------------------------------- series

def window(df: pd.DataFrame, t0: float, t1: float) -> pd.DataFrame:
    """The rows with t0 <= time < t1."""
    return df[(df.time >= t0) & (df.time < t1)]


def position_error(df: pd.DataFrame) -> np.ndarray:
    """|zeta - zeta_d| at every row."""
    return np.hypot(df["plant.x"] - df["reference.x_d"], df["plant.y"] - df["reference.y_d"]).to_numpy()


# ----------------------------------------------------------------------------- campaign report

def fmu_name(value) -> str:
    """An FMU by its stem (build/fmus/fmi2/controller_pid.fmu -> controller_pid): short labels."""
    text = str(value)
    return PurePath(text).stem if text.endswith(".fmu") else text


def is_categorical(s: pd.Series) -> bool:
    """Whether a parameter column is drawn as categories rather than on an axis: booleans,
    words, integer codes with few values (reference.shape) and numbers with at most 3 values."""
    if pd.api.types.is_bool_dtype(s):
        return True
    values = s.dropna()
    if pd.api.types.is_numeric_dtype(s):
        distinct = values.nunique()
        return distinct <= 3 or (pd.api.types.is_integer_dtype(s) and distinct <= 12)
    if values.map(lambda v: isinstance(v, (bool, np.bool_))).any():
        return True
    return pd.to_numeric(values, errors="coerce").isna().any()


def _categories(s: pd.Series) -> list:
    return sorted(s.unique(), key=lambda v: (str(type(v)), v if isinstance(v, (int, float, bool, np.bool_, np.number))
                                             else str(v)))


# tick labels without a separate offset or power-of-ten text (it would collide with titles)
COMPACT = FuncFormatter(lambda v, _pos: "0" if v == 0 else f"{v:.4g}")


def legend_outside(ax, **kw) -> None:
    """The axes' legend to its right, outside the data (the figure's layout makes room)."""
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0, frameon=False, **kw)


# a trajectory whose extents differ more than this is drawn with axes not to scale (said on them)
MAX_EQUAL_RATIO = 4.0


def plane_axes(ax, x_extent: float, y_extent: float, xlabel: str, ylabel: str, fontsize: float | None = 8) -> str:
    """Equal axes for a trajectory of comparable extents; for a long flat one (720 m x 20 m)
    each axis at its own scale, said on the y axis, so the deviation shows. Returns the title note."""
    ax.set_xlabel(xlabel, fontsize=fontsize)
    wide = max(x_extent, y_extent) > MAX_EQUAL_RATIO * max(min(x_extent, y_extent), 1e-9)
    if wide:
        ax.set_ylabel(f"{ylabel}, not to scale with x", fontsize=fontsize)
        return "axes not to scale"
    ax.set_ylabel(ylabel, fontsize=fontsize)
    ax.set_aspect("equal", adjustable="datalim")
    return "equal axes"


def _extent(*arrays) -> float:
    values = np.concatenate([np.asarray(a, dtype=float) for a in arrays if a is not None] or [np.zeros(1)])
    values = values[np.isfinite(values)]
    return float(values.max() - values.min()) if values.size else 0.0


def _no_data(ax, text: str = "no data") -> None:
    ax.text(0.5, 0.5, text, ha="center", va="center", transform=ax.transAxes, color="0.5")


def metric_figure(done: pd.DataFrame, param: str, metrics: list[str], titles: dict[str, str],
                  group: str | None = None, order: list | None = None, xlabel: str | None = None) -> Figure:
    """One panel per metric against param (completed runs); titles: the panel title of each metric.

    group: a column (a swept FMU: the controller) drawn as one series per value, each in its
    colour, side by side on a categorical axis. A panel says how many runs have no value.
    order: param's values as categories in this order (a design key of several columns, its
    values as '(a, b)' labels); xlabel: the x axis' label (default: param)."""
    ncols = min(4, len(metrics))
    nrows = math.ceil(len(metrics) / ncols)
    long_ticks = param.endswith(".fmu") or bool(order)  # rotated tick labels need room below
    legend_room = 0.4 if group and group != param else 0.0
    height = (2.7 + (0.6 if long_ticks else 0)) * nrows + 0.6 + legend_room
    fig = Figure(figsize=(3.3 * ncols, height), dpi=DPI)
    fig.subplots_adjust(left=0.06, right=0.985, bottom=(1.0 if long_ticks else 0.5) / height,
                        top=1 - (0.55 + legend_room) / height, hspace=0.85 if long_ticks else 0.55, wspace=0.28)
    axes = fig.subplots(nrows, ncols, squeeze=False).ravel()
    s = done[param]
    keep = ~s.map(is_missing)
    s = s[keep]
    categorical = is_categorical(s) or param.endswith(".fmu") or bool(order)
    if categorical:
        cats = [v for v in order if v in set(s)] if order else _categories(s)
        pos = {c: i for i, c in enumerate(cats)}
        x = s.map(pos).to_numpy(dtype=float)
    else:
        x = pd.to_numeric(s).to_numpy(dtype=float)
    group = group if group and group != param and group in done.columns else None
    labels = done.loc[keep, group].map(fmu_name).to_numpy() if group else np.array(["all"] * len(s))
    names = list(dict.fromkeys(labels))
    width = 0.7 / len(names) if categorical else 0.0
    # a fixed seed, so the same results give the same figure
    jitter = np.random.default_rng(0).uniform(-0.3, 0.3, len(x)) * (width if group else 0.5) if categorical else 0
    repeated = len(np.unique(x)) < len(x)
    log_x = (not categorical and len(x) and np.all(x > 0) and x.max() / x.min() >= 100)
    for ax, metric in zip(axes, metrics):
        y = pd.to_numeric(done.loc[keep, metric], errors="coerce").to_numpy(dtype=float)
        ok = np.isfinite(y)
        ax.set_title(titles.get(metric, metric), fontsize=9)
        ax.tick_params(labelsize=8)
        ax.yaxis.set_major_formatter(COMPACT)
        ax.grid(True, alpha=0.3)
        if not ok.any():
            _no_data(ax, "no value in any run")
        for gi, name in enumerate(names):
            sel = ok & (labels == name)
            if not sel.any():
                continue
            color = f"C{gi % 10}" if group else "C0"
            shift = (gi - (len(names) - 1) / 2) * width if categorical else 0.0
            xs = x[sel] + shift
            ax.scatter(xs + (jitter[sel] if categorical else 0), y[sel], s=18, alpha=0.7, color=color,
                       edgecolors="none", label=name if group else None)
            if repeated:  # median per value when values repeat (grids, replicates)
                med = pd.Series(y[sel]).groupby(xs).median()
                if categorical:
                    half = (width if group else 0.5) / 2
                    ax.hlines(med.to_numpy(), med.index - half, med.index + half,
                              color=color if group else "C1", lw=1.5)
                else:
                    ax.plot(med.index, med.to_numpy(), color=color if group else "C1", lw=1.2, alpha=0.9)
        if (~ok).any() and ok.any():
            ax.text(0.98, 0.97, f"no value in {int((~ok).sum())} of {len(y)} runs", transform=ax.transAxes,
                    ha="right", va="top", fontsize=7, color="C3", zorder=5,
                    bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1))
        if categorical:
            ax.set_xticks(range(len(cats)), [fmu_name(c) if param.endswith(".fmu") else fmt(c) for c in cats],
                          rotation=(90 if order and len(cats) > 6 else 30) if long_ticks else 0,
                          ha="right" if long_ticks and not (order and len(cats) > 6) else "center")
            ax.set_xlim(-0.5, len(cats) - 0.5)
        elif log_x:
            ax.set_xscale("log")
        ax.set_xlabel(xlabel or param, fontsize=8)
    for ax in axes[len(metrics):]:
        ax.set_visible(False)
    if group:
        handles, names_shown = axes[0].get_legend_handles_labels()
        for ax in axes[1:len(metrics)]:
            if len(handles) == len(names):
                break
            handles, names_shown = ax.get_legend_handles_labels()
        fig.legend(handles, names_shown, loc="upper center", ncol=len(names), fontsize=8,
                   bbox_to_anchor=(0.5, 1 - 0.42 / height), frameon=False)
    note = ("; a short bar: median per value" if group else ", orange: median per value") if repeated else ""
    note += f"; one colour per {group}" if group else ""
    fig.suptitle(f"Metrics against {xlabel or param} ({len(s)} completed runs{note})", fontsize=11)
    return fig


def _series(df: pd.DataFrame, name: str) -> np.ndarray | None:
    return df[name].to_numpy(dtype=float) if name in df.columns else None


def _plot_lines(ax, t, lines: list[tuple[np.ndarray | None, str, dict]], ylabel: str, title: str) -> None:
    ax.set_title(title, fontsize=9)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.set_xlabel("time [s]", fontsize=8)
    ax.tick_params(labelsize=8)
    ax.yaxis.set_major_formatter(COMPACT)
    ax.grid(True, alpha=0.3)
    drawn = [(v, label, kw) for v, label, kw in lines if v is not None]
    if not drawn:
        _no_data(ax, "not recorded")
        return
    absent = [label for v, label, _ in lines if v is None]
    if absent:
        ax.set_title(f"{title} ({', '.join(absent)}: not recorded)", fontsize=9)
    for v, label, kw in drawn:
        ax.plot(t, v, label=label, lw=1.1, **kw)
    legend_outside(ax)


def _error_plane(ax, t, x, y, xd, yd) -> None:
    """The position error as a vector in the plane, (x - x_d, y - y_d), coloured by time: the
    deviation that equal axes on a long trajectory leave invisible, at its own scale."""
    ax.set_title("position error in the plane (x - x_d, y - y_d), its own scale", fontsize=9)  # if not drawn
    ax.set_xlabel("x - x_d [m]", fontsize=8)
    ax.set_ylabel("y - y_d [m]", fontsize=8)
    ax.tick_params(labelsize=8)
    ax.grid(True, alpha=0.3)
    if any(v is None for v in (x, y, xd, yd)):
        _no_data(ax, "not recorded")
        return
    ex, ey = x - xd, y - yd
    ax.plot(ex, ey, color="0.75", lw=0.6, zorder=1)
    points = ax.scatter(ex, ey, c=t, s=4, cmap="viridis", zorder=2)
    ax.plot(ex[:1], ey[:1], "o", color="C3", ms=4, label="start", zorder=3)
    ax.plot(ex[-1:], ey[-1:], "s", color="k", ms=4, label="end", zorder=3)
    ax.axhline(0, color="0.5", lw=0.6)
    ax.axvline(0, color="0.5", lw=0.6)
    ax.set_aspect("equal", adjustable="datalim")
    ax.figure.colorbar(points, ax=ax, label="time [s]", fraction=0.05, pad=0.02)
    # the markers named in the title, not in a legend over the data (the colour bar is to the right)
    ax.set_title("position error in the plane (x - x_d, y - y_d), its own scale;\nred dot: start, black square: end",
                 fontsize=9)


def run_figure(df: pd.DataFrame, title: str, tau_max: float | None, tau_max_note: str) -> Figure:
    """The time series of one run; a series not recorded is said so in its panel."""
    # margins by hand, wide enough for the legends right of each panel (a layout engine would double
    # the time to draw the figure)
    fig = Figure(figsize=(13.5, 15), dpi=DPI)
    gs = fig.add_gridspec(5, 2, height_ratios=[1.4, 1, 1, 1, 1], left=0.055, right=0.875, bottom=0.035,
                          top=0.925, hspace=0.42, wspace=0.4)
    t = df["time"].to_numpy(dtype=float)
    x, y, xd, yd = (_series(df, n) for n in ("plant.x", "plant.y", "reference.x_d", "reference.y_d"))

    ax = fig.add_subplot(gs[0, 0])
    ax.tick_params(labelsize=8)
    ax.grid(True, alpha=0.3)
    if xd is not None and yd is not None:
        ax.plot(xd, yd, "--", color="0.35", lw=1.2, label="reference (x_d, y_d)")
    if x is not None and y is not None:
        ax.plot(x, y, color="C0", lw=1.2, label="quadrotor (x, y)")
        ax.plot(x[:1], y[:1], "o", color="C0", ms=4, label="start")
    scale = plane_axes(ax, _extent(x, xd), _extent(y, yd), "x (east) [m]", "y (north) [m]")
    ax.set_title(f"trajectory in the plane ({scale})", fontsize=9)
    if ax.lines:
        legend_outside(ax)
    else:
        _no_data(ax, "not recorded")
    _error_plane(fig.add_subplot(gs[0, 1]), t, x, y, xd, yd)

    ax = fig.add_subplot(gs[1, 0])
    e = np.hypot(x - xd, y - yd) if all(v is not None for v in (x, y, xd, yd)) else None
    _plot_lines(ax, t, [(e, "|zeta - zeta_d|", {"color": "C3"})], "position error [m]", "tracking error")

    ax = fig.add_subplot(gs[1, 1])
    lines = [(_series(df, "plant.r"), "r", {"color": "C2"})]
    if "controller.e_r" in df.columns:  # recorded by newer controllers: the paper's bounded psi_2 (A2)
        lines.append((_series(df, "controller.e_r"), "e_r = r - psi_d'", {"color": "C5", "ls": "--"}))
    _plot_lines(ax, t, lines, "heading rate [rad/s]", "heading rate r")

    for col, axis in enumerate("xy"):
        ax = fig.add_subplot(gs[2, col])
        _plot_lines(ax, t, [(_series(df, f"wind.wind_{axis}"), f"wind_{axis}", {"color": "0.3"}),
                            (_series(df, f"controller.w_hat_{axis}"), f"estimate w_hat_{axis}",
                             {"color": "C1", "ls": "--"})],
                    "wind [m/s]", f"wind and its estimate, {axis} axis")

    psi, psi_d = _series(df, "plant.psi"), _series(df, "controller.psi_d")
    ax = fig.add_subplot(gs[3, 0])
    _plot_lines(ax, t, [(psi, "psi", {"color": "C0"}), (psi_d, "psi_d (command)", {"color": "C1", "ls": "--"})],
                "heading [rad]", "heading and its command (as recorded)")
    ax = fig.add_subplot(gs[3, 1])
    err = wrap(psi - psi_d) if psi is not None and psi_d is not None else None
    _plot_lines(ax, t, [(err, "wrap(psi - psi_d)", {"color": "C4"})], "heading error [rad]",
                "heading error, wrapped to (-pi, pi]")

    ax = fig.add_subplot(gs[4, 0])
    _plot_lines(ax, t, [(_series(df, "controller.v_q"), "v_q", {"color": "C0"})], "v_q [m/s]",
                "speed command v_q")
    ax = fig.add_subplot(gs[4, 1])
    tau = _series(df, "controller.tau_psi")
    _plot_lines(ax, t, [(tau, "tau_psi", {"color": "C0"})], "tau_psi [N.m]", "yaw torque tau_psi")
    if tau is not None and tau_max is not None and math.isfinite(tau_max):
        for sign in (1, -1):
            ax.axhline(sign * tau_max, color="C3", lw=0.8, ls=":",
                       label=f"\u00b1tau_max = {tau_max:g}{tau_max_note}" if sign > 0 else None)
        legend_outside(ax)

    fig.suptitle(title, fontsize=11)
    return fig


# ----------------------------------------------------------------------------- the paper's figures

def _paper_grid(rows: int, cols: int, height: float = 3.0) -> tuple[Figure, np.ndarray]:
    fig = Figure(figsize=(5.2 * cols, height * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, squeeze=False))
    for ax in axes.flat:
        ax.grid(alpha=0.3)
    return fig, axes


def wind_figure(df: pd.DataFrame, title: str) -> Figure:
    """Wind, its static part and the estimate, per axis (figs. 6, 9, 10)."""
    fig, ax = _paper_grid(1, 2)
    for a, axis in zip(ax[0], ("x", "y")):
        a.plot(df.time, df[f"wind.wind_{axis}"], color="0.3", lw=1, label=f"w_{axis}")
        a.plot(df.time, df[f"wind.static_{axis}"], color="0.6", ls=":", lw=1, label="static part")
        a.plot(df.time, df[f"controller.w_hat_{axis}"], color="tab:orange", ls="--", label=f"w_hat_{axis}")
        a.set(xlabel="time [s]", ylabel="wind [m/s]", title=f"{axis} axis")
    fig.legend(handles=[Line2D([], [], color="0.3", lw=1, label="wind w"),
                        Line2D([], [], color="0.6", ls=":", lw=1, label="its static part W_o"),
                        Line2D([], [], color="tab:orange", ls="--", label="estimate w_hat")],
               loc="outside lower center", ncol=3, fontsize=8, frameon=False)
    fig.suptitle(title)
    return fig


def heading_inputs_figure(df: pd.DataFrame, title: str, gamma: float) -> Figure:
    """Heading, heading rate against the bound gamma, v_q and tau_psi (figs. 7, 11)."""
    fig, ax = _paper_grid(2, 2)
    ax[0, 0].plot(df.time, df["plant.psi"], label="psi")
    ax[0, 0].plot(df.time, df["controller.psi_d"], ls="--", label="psi_d")
    ax[0, 0].set(xlabel="time [s]", ylabel="heading [rad]", title="heading")
    legend_outside(ax[0, 0])
    ax[0, 1].plot(df.time, df["plant.r"], label="r")
    if "controller.e_r" in df:
        ax[0, 1].plot(df.time, df["controller.e_r"], ls="--", label="r - psi_d'")
    for s in (1, -1):
        ax[0, 1].axhline(s * gamma, color="tab:red", ls=":", lw=1)
    ax[0, 1].set(xlabel="time [s]", ylabel="rate [rad/s]", title="heading rate, bound gamma = 1/eps dotted")
    legend_outside(ax[0, 1])
    ax[1, 0].plot(df.time, df["controller.v_q"])
    ax[1, 0].set(xlabel="time [s]", ylabel="v_q [m/s]", title="speed command")
    ax[1, 1].plot(df.time, df["controller.tau_psi"])
    ax[1, 1].set(xlabel="time [s]", ylabel="tau_psi [N.m]", title="yaw torque")
    fig.suptitle(title)
    return fig


def plane_figure(series: dict[str, pd.DataFrame], title: str) -> Figure:
    """Trajectories against the reference and their tracking errors (figs. 5, 8, 12)."""
    fig, ax = _paper_grid(1, 2)
    first = next(iter(series.values()))
    ax[0, 0].plot(first["reference.x_d"], first["reference.y_d"], color="k", ls="--", lw=1, label="reference")
    for label, df in series.items():
        ax[0, 0].plot(df["plant.x"], df["plant.y"], label=label)
        ax[0, 1].plot(df.time, position_error(df), label=label)
    xs = [df[c] for df in series.values() for c in ("plant.x", "reference.x_d")]
    ys = [df[c] for df in series.values() for c in ("plant.y", "reference.y_d")]
    scale = plane_axes(ax[0, 0], _extent(*xs), _extent(*ys), "x [m]", "y [m]", fontsize=None)
    ax[0, 0].set_title(f"trajectory ({scale})")
    ax[0, 1].set(xlabel="time [s]", ylabel="|zeta - zeta_d| [m]", title="tracking error")
    # one legend for both panels, below them: it covered the trajectory (fig. 12)
    handles, labels = ax[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncol=len(labels), fontsize=8, frameon=False)
    fig.suptitle(title)
    return fig


def chatter_figure(sg: pd.DataFrame, th: pd.DataFrame) -> Figure:
    """tau_psi with sign() against tanh() in the sliding term (Remark 1)."""
    fig, ax = _paper_grid(1, 2)
    for a, (label, df) in zip(ax[0], (("sign (phi = 0)", sg), ("tanh (phi = 0.2 m)", th))):
        w = window(df, 30, 35)
        a.plot(w.time, w["controller.tau_psi"], lw=0.8)
        a.set(xlabel="time [s]", ylabel="tau_psi [N.m]", title=label)
    ax[0, 1].sharey(ax[0, 0])  # the same y scale: the chattering compares by eye
    fig.suptitle("Remark 1: yaw torque with sign against tanh in the sliding term (30-35 s, the same y scale)")
    return fig


def robustness_figure(rw: pd.DataFrame, speed: float) -> Figure:
    """Maps of the errors over static wind (as a fraction of speed) and K_s."""
    done = rw[(rw.status == "completed") & (rw["controller.Lambda_x"] == 0.5)].copy()
    done["frac"] = np.hypot(done["wind.w0_x"], done["wind.w0_y"]) / speed
    done["dir"] = np.where(done["wind.w0_x"] < 0, "headwind", "crosswind")
    fig, ax = _paper_grid(2, 2, 3.2)
    for j, direction in enumerate(("crosswind", "headwind")):
        part = done[(done.dir == direction) | (done.frac == 0)]
        for i, metric, label in ((0, "rms_pos_error_ss", "RMS position error after 5 s [m]"),
                                 (1, "rms_wind_estimate_static_error", "RMS |W_hat - W_o| after 5 s [m/s]")):
            grid = part.pivot_table(index="controller.K_s_x", columns="frac", values=metric)
            im = ax[i, j].imshow(grid.to_numpy(), aspect="auto", origin="lower", cmap="viridis",
                                 extent=(-0.05, grid.columns.max() + 0.05, -0.5, len(grid.index) - 0.5))
            ax[i, j].set_yticks(range(len(grid.index)), [f"{k:g}" for k in grid.index])
            ax[i, j].axvline(0.4, color="w", ls="--", lw=1)
            ax[i, j].set(xlabel="static wind / V", ylabel="K_s [m/s]", title=f"{direction}: {label}")
            fig.colorbar(im, ax=ax[i, j], label=label.split(" after")[0] + label[label.rindex(" ["):])
    fig.suptitle("Robustness (Lambda = 0.5, sinusoid with a = (1, 1) m/s); dashed: 40 % of V")
    return fig


def gust_figure(rg: pd.DataFrame) -> Figure:
    """Peak error and settling time against the gust amplitude, per K_s."""
    done = rg[rg.status == "completed"]
    fig, ax = _paper_grid(1, 2)
    for ks, part in done.groupby("controller.K_s_x"):
        part = part.sort_values("wind.gust_y")
        ax[0, 0].plot(part["wind.gust_y"], part["max_pos_error_ss"], marker="o", label=f"K_s = {ks:g}")
        ax[0, 1].plot(part["wind.gust_y"], part["settling_time"], marker="o", label=f"K_s = {ks:g}")
    never = done[done["settling_time"].isna()]
    note = ""
    if len(never):  # said under the panel, where the points are missing
        note = "\n" + "\n".join(textwrap.wrap("no point: never back within 0.2 m before the run ends, for " + "; ".join(
            f"K_s = {ks:g} at {', '.join(f'{g:g}' for g in part['wind.gust_y'])} m/s"
            for ks, part in never.groupby("controller.K_s_x")), 70))
    ax[0, 0].set(xlabel="gust amplitude [m/s]", ylabel="max error after 5 s [m]", title="peak tracking error")
    ax[0, 1].set(ylabel="settling time [s]", title="back within 0.2 m after the gust")
    ax[0, 1].set_xlabel("gust amplitude [m/s]" + note, fontsize=9 if note else None)
    handles, labels = ax[0, 0].get_legend_handles_labels()  # the same K_s in both panels: one legend
    fig.legend(handles, labels, loc="outside right upper", fontsize=8, frameon=False)
    fig.suptitle("1-cosine crosswind gust of 2 s at t = 30 s")
    return fig


# ----------------------------------------------------------------------------- several runs overlaid

# the panels of overlay_figure when no variable is named: (column or "position_error", label)
OVERLAY_PANELS = (("position_error", "|zeta - zeta_d| [m]"), ("controller.w_hat_x", "w_hat_x [m/s]"),
                  ("controller.w_hat_y", "w_hat_y [m/s]"), ("plant.psi", "psi [rad]"),
                  ("controller.v_q", "v_q [m/s]"), ("controller.tau_psi", "tau_psi [N.m]"))


def overlay_figure(series: dict[str, pd.DataFrame], title: str, variables: list[str] | None = None) -> Figure:
    """Several runs on one figure, one colour each (windquad plot, windquad compare): the
    trajectory in the plane and, against time, the tracking error, the wind estimate (with
    the wind dotted), the heading and the inputs; or the variables asked for."""
    panels = [(v, v) for v in variables] if variables else list(OVERLAY_PANELS)
    plane = not variables
    rows = math.ceil(len(panels) / 2) + (1 if plane else 0)
    fig = Figure(figsize=(11, 2.9 * rows + 0.8), dpi=DPI, layout="constrained")
    gs = fig.add_gridspec(rows, 2)
    if plane:
        ax = fig.add_subplot(gs[0, 0])
        first = next(iter(series.values()))
        if {"reference.x_d", "reference.y_d"} <= set(first.columns):
            ax.plot(first["reference.x_d"], first["reference.y_d"], "--", color="0.35", lw=1, label="reference")
        for i, (label, df) in enumerate(series.items()):
            if {"plant.x", "plant.y"} <= set(df.columns):
                ax.plot(df["plant.x"], df["plant.y"], color=f"C{i % 10}", lw=1.1, label=label)
        xs = [df[c] for df in series.values() for c in ("plant.x", "reference.x_d") if c in df.columns]
        ys = [df[c] for df in series.values() for c in ("plant.y", "reference.y_d") if c in df.columns]
        scale = plane_axes(ax, _extent(*xs), _extent(*ys), "x [m]", "y [m]", fontsize=None)
        ax.set_title(f"trajectory ({scale})")
        ax.grid(alpha=0.3)
        ax = fig.add_subplot(gs[0, 1])
        for i, (label, df) in enumerate(series.items()):
            if {"plant.x", "reference.x_d", "plant.y", "reference.y_d"} <= set(df.columns):
                ax.plot(df["plant.x"] - df["reference.x_d"], df["plant.y"] - df["reference.y_d"],
                        color=f"C{i % 10}", lw=1, label=label)
        ax.set(xlabel="x - x_d [m]", ylabel="y - y_d [m]", title="position error in the plane, its own scale")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    for k, (name, label) in enumerate(panels):
        ax = fig.add_subplot(gs[k // 2 + (1 if plane else 0), k % 2])
        ax.grid(alpha=0.3)
        ax.set(xlabel="time [s]", ylabel=label, title=label)
        ax.yaxis.set_major_formatter(COMPACT)
        drawn = False
        for i, (run, df) in enumerate(series.items()):
            if name == "position_error":
                if not {"plant.x", "reference.x_d", "plant.y", "reference.y_d"} <= set(df.columns):
                    continue
                values = position_error(df)
            elif name in df.columns:
                values = pd.to_numeric(df[name], errors="coerce").to_numpy(dtype=float)
            else:
                continue
            ax.plot(df["time"], values, color=f"C{i % 10}", lw=1, label=run)
            wind = "wind.wind_" + name[-1] if name.startswith("controller.w_hat_") else None
            if wind and wind in df.columns:
                ax.plot(df["time"], df[wind], color=f"C{i % 10}", lw=0.8, ls=":")
            drawn = True
        if not drawn:
            _no_data(ax, "not recorded")
        elif name.startswith("controller.w_hat_"):
            ax.set_title(f"{label} (dotted: the wind)")
    # one legend for the figure, below it: every panel draws the runs in the same colours
    handles = [Line2D([], [], color=f"C{i % 10}", lw=1.5, label=run) for i, run in enumerate(series)]
    if plane:
        handles.insert(0, Line2D([], [], color="0.35", ls="--", lw=1, label="reference"))
    longest = max(len(h.get_label()) for h in handles)
    fig.legend(handles=handles, loc="outside lower center", ncol=max(1, min(3, len(handles), 120 // (longest + 8))),
               fontsize=8, frameon=False)
    fig.suptitle(title)
    return fig
