"""Metrics of one run, computed from its recorded series (columns named
component.variable, as the standard wiring records them).

Series are sampled at the recording interval; a metric can only see what was
recorded (the chattering measure, in particular, wants record.interval equal
to the controller step)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

METRIC_NAMES = (
    "rms_pos_error", "max_pos_error", "rms_pos_error_ss", "max_pos_error_ss", "final_pos_error",
    "settling_time", "final_west_error", "rms_west_error", "final_west_static_error", "rms_west_static_error",
    "rms_heading_error", "max_heading_rate",
    "max_heading_rate_error", "rms_tau_psi", "rms_v_q", "saturation_fraction", "tau_total_variation_rate",
)


@dataclass
class MetricSettings:
    transient: float = 5.0       # s: "_ss" metrics and the wind-estimate RMS skip this start
    settle_tol: float = 0.2      # m: position error band for the settling time
    t_change: float | None = None  # s: the static wind's change; None: the run's wind.t_change
    tau_max: float | None = None   # N.m: saturation level; None: the run's controller.tau_max


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles into (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def _col(df: pd.DataFrame, name: str) -> np.ndarray | None:
    return df[name].to_numpy(dtype=float) if name in df.columns else None


def compute_metrics(df: pd.DataFrame, settings: MetricSettings | None = None) -> dict[str, float]:
    """Every metric of METRIC_NAMES that the recorded columns allow; NaN for the others."""
    settings = settings or MetricSettings()
    out = {name: math.nan for name in METRIC_NAMES}
    t = _col(df, "time")
    if t is None or len(t) == 0:
        return out
    x, y, xd, yd = (_col(df, n) for n in ("plant.x", "plant.y", "reference.x_d", "reference.y_d"))
    ss = t >= settings.transient
    if all(v is not None for v in (x, y, xd, yd)):
        e = np.hypot(x - xd, y - yd)
        out.update(rms_pos_error=_rms(e), max_pos_error=float(e.max()), final_pos_error=float(e[-1]),
                   rms_pos_error_ss=_rms(e[ss]), max_pos_error_ss=float(e[ss].max()) if ss.any() else math.nan)
        t_change = 20.0 if settings.t_change is None else settings.t_change
        after = t >= t_change
        if after.any() and t[-1] > t_change:
            outside = np.nonzero(after & (e > settings.settle_tol))[0]
            if len(outside) == 0:
                out["settling_time"] = 0.0
            elif outside[-1] < len(t) - 1:
                out["settling_time"] = float(t[outside[-1] + 1] - t_change)
            # else: never settled within the run -> NaN
    wx, wy, hx, hy = (_col(df, n) for n in ("wind.wind_x", "wind.wind_y", "controller.w_hat_x",
                                             "controller.w_hat_y"))
    if all(v is not None for v in (wx, wy, hx, hy)):
        ew = np.hypot(hx - wx, hy - wy)
        out.update(final_west_error=float(ew[-1]), rms_west_error=_rms(ew[ss]))
        sx, sy = _col(df, "wind.static_x"), _col(df, "wind.static_y")
        if sx is not None and sy is not None:  # against W_o, the part the adaptive law can estimate
            es = np.hypot(hx - sx, hy - sy)
            out.update(final_west_static_error=float(es[-1]), rms_west_static_error=_rms(es[ss]))
    psi, psi_d = _col(df, "plant.psi"), _col(df, "controller.psi_d")
    if psi is not None and psi_d is not None:
        out["rms_heading_error"] = _rms(wrap(psi - psi_d)[ss])
    r = _col(df, "plant.r")
    if r is not None:
        out["max_heading_rate"] = float(np.abs(r).max())
    e_r = _col(df, "controller.e_r")  # r - psi_d', the paper's psi_2 tilde (assumption A2)
    if e_r is not None:
        out["max_heading_rate_error"] = float(np.abs(e_r).max())
    tau, vq = _col(df, "controller.tau_psi"), _col(df, "controller.v_q")
    if tau is not None:
        out["rms_tau_psi"] = _rms(tau)
        tau_max = 50.0 if settings.tau_max is None else settings.tau_max
        out["saturation_fraction"] = float(np.mean(np.abs(tau) >= tau_max * (1 - 1e-9)))
        span = t[-1] - t[0]
        out["tau_total_variation_rate"] = float(np.abs(np.diff(tau)).sum() / span) if span > 0 else math.nan
    if vq is not None:
        out["rms_v_q"] = _rms(vq)
    return out
