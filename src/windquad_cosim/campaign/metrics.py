"""Metrics of one run, computed from its recorded series (columns named
component.variable, as the standard wiring records them).

Series are sampled at the recording interval; a metric can only see what was
recorded. The maxima, saturation fraction and chattering of the controller's
outputs come from every controller sample instead, where the controller reports
its statistics (controller.n_samples, ... per block of samples: fmus/shared/heading.c,
campaign/samples.py); from the recorded rows when it does not.

METRICS names, gives the unit of and defines every metric; docs/metrics.md is
generated from it (metrics_markdown, write_metrics_doc) and a test keeps the
committed file equal to what they generate."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Union

import numpy as np
import pyarrow as pa

from .samples import tiles, window_fraction, window_peak, window_sum

if TYPE_CHECKING:
    import pandas as pd

# a run's series: read back (pandas) or just recorded (Arrow, without pandas in the workers)
Series = Union["pd.DataFrame", pa.Table]


@dataclass(frozen=True)
class Metric:
    """One metric of a run: its column name in runs.parquet, unit, definition,
    and the part of the run it looks at."""

    name: str
    unit: str
    description: str
    window: str = "whole run"


# e = |zeta - zeta_d| (plant.x, plant.y against reference.x_d, reference.y_d); the transient
# window is MetricSettings.transient; t_change is the static wind's change.
METRICS = (
    Metric("rms_pos_error", "m", "RMS of the position error e = |(x, y) - (x_d, y_d)|"),
    Metric("max_pos_error", "m", "largest position error e"),
    Metric("rms_pos_error_ss", "m", "RMS of the position error e once the transient is over", "t >= transient"),
    Metric("max_pos_error_ss", "m", "largest position error e once the transient is over", "t >= transient"),
    Metric("final_pos_error", "m", "position error e at the last recorded time: a single sample, not a mean",
           "last row"),
    Metric("settling_time", "s", "time after the wind change until e stays within settle_tol for the rest of "
           "the run (0 if it never leaves it; NaN if it never settles)", "t >= t_change"),
    Metric("final_wind_estimate_error", "m/s", "|W_hat - W| at the last recorded time (a single sample): the "
           "estimate (controller.w_hat_x, w_hat_y) against the full wind (wind.wind_x, wind_y)", "last row"),
    Metric("rms_wind_estimate_error", "m/s", "RMS of |W_hat - W|, the estimate against the full wind",
           "t >= transient"),
    Metric("final_wind_estimate_static_error", "m/s", "|W_hat - W_o| at the last recorded time (a single "
           "sample): the estimate against the static wind (wind.static_x, static_y), the part the adaptive law "
           "can estimate", "last row"),
    Metric("rms_wind_estimate_static_error", "m/s", "RMS of |W_hat - W_o|, the estimate against the static wind",
           "t >= transient"),
    Metric("rms_heading_error", "rad", "RMS of the heading error wrap(psi - psi_d) into (-pi, pi]",
           "t >= transient"),
    Metric("max_heading_rate", "rad/s", "largest |r|, the heading rate of the plant"),
    Metric("max_heading_rate_error", "rad/s", "largest |e_r| = |r - psi_d'|, the controller's heading-rate "
           "error (the paper's bounded psi_2 tilde), over every controller sample (controller.peak_e_r); over "
           "the recorded rows when the controller does not report it or was not recorded at its "
           "controller.stat_interval"),
    Metric("rms_tau_psi", "N.m", "RMS of the yaw torque command tau_psi"),
    Metric("rms_v_q", "m/s", "RMS of the forward airspeed command v_q"),
    Metric("saturation_fraction", "1", "fraction of the controller's samples with |tau_psi| at tau_max "
           "(controller.n_tau_saturated / n_samples); of the recorded rows when the controller does not report "
           "them"),
    Metric("tau_total_variation_rate", "N.m/s", "chattering: total variation of tau_psi over every controller "
           "sample, sum |tau_k - tau_(k-1)| (controller.tv_tau_psi), per second of the run; over the recorded "
           "rows when the controller does not report it"),
    Metric("v_q_total_variation_rate", "m/s2", "chattering of the airspeed command: total variation of v_q "
           "over every controller sample (controller.tv_v_q), per second; v_q takes the sliding term directly"),
    # the full vehicle (docs/vehicle.md): NaN for the kinematic plant, which records none of these columns
    Metric("max_tilt", "rad", "largest tilt of the body z axis from vertical, acos(cos phi cos theta) of "
           "plant.phi, plant.theta, once the start-up transient is over (full vehicle)", "t >= transient"),
    Metric("max_altitude_deviation", "m", "largest |z - z(0)| of plant.z: how well the autopilot holds the "
           "start altitude (full vehicle)"),
    Metric("tilt_limited_fraction", "1", "fraction of the recorded rows with the autopilot's tilt limit active "
           "(autopilot.tilt_limited)"),
    Metric("rotor_limited_fraction", "1", "fraction of the recorded rows with a rotor command outside "
           "[0, omega_max] before the yaw cut (autopilot.rotor_limited)"),
    Metric("yaw_cut_fraction", "1", "fraction of the recorded rows in which the mixer kept less than 99 % of "
           "tau_psi (autopilot.yaw_moment against controller.tau_psi): the heading loop short of torque"),
    Metric("max_sideslip", "rad", "largest |beta|, beta = atan2(va . e_l, va . e_f) the angle of the horizontal "
           "air-relative velocity (plant.va_x, va_y) off the heading psi; the R-plane model has beta = 0. A step "
           "in the wind steps beta at once (docs/vehicle.md section 5)"),
    Metric("rms_sideslip_ss", "rad", "RMS of the side-slip beta once the transient is over", "t >= transient"),
    Metric("rms_airspeed_error_ss", "m/s", "RMS of v_q - v_a, the commanded airspeed (controller.v_q) against "
           "the airspeed along the heading (plant.v_a); 0 on the kinematic plant without lag", "t >= transient"),
    Metric("max_rplane_diff", "m", "largest plane-position difference |(x, y) - (x_k, y_k)| between the plant "
           "and its kinematic twin (kinematic.x, kinematic.y: the same controller and wind on the kinematic "
           "plant, systems/windquad_6dof_twin.toml)"),
    Metric("rms_rplane_diff", "m", "RMS of the plane-position difference to the kinematic twin once the "
           "transient is over (the window of rms_airspeed_error_ss)", "t >= transient"),
    Metric("rms_lateral_airspeed_ss", "m/s", "RMS of the lateral airspeed va . e_l (plant.va_x, va_y across "
           "the heading psi): the side-slip as a speed, 0 in the R-plane model", "t >= transient"),
    Metric("kinematic_rms_pos_error_ss", "m", "RMS of the kinematic twin's position error |(x_k, y_k) - "
           "(x_d, y_d)| once the transient is over", "t >= transient"),
)
METRIC_NAMES = tuple(m.name for m in METRICS)

# What each metric needs recorded (component.variable): a run without one of them gets
# NaN for the metric, and metric_notes says which is missing. The wind-estimate metrics
# also need the estimate to move: one that stays constant over the whole run (a
# controller that keeps the template's w_hat outputs at 0) counts as no estimate.
_E = ("plant.x", "plant.y", "reference.x_d", "reference.y_d")
_W_HAT = ("controller.w_hat_x", "controller.w_hat_y")
_WIND = ("wind.wind_x", "wind.wind_y")
_STATIC = ("wind.static_x", "wind.static_y")
NEEDS: dict[str, tuple[str, ...]] = {
    "rms_pos_error": _E, "max_pos_error": _E, "rms_pos_error_ss": _E, "max_pos_error_ss": _E,
    "final_pos_error": _E, "settling_time": _E,
    "final_wind_estimate_error": _W_HAT + _WIND, "rms_wind_estimate_error": _W_HAT + _WIND,
    "final_wind_estimate_static_error": _W_HAT + _WIND + _STATIC,
    "rms_wind_estimate_static_error": _W_HAT + _WIND + _STATIC,
    "rms_heading_error": ("plant.psi", "controller.psi_d"),
    "max_heading_rate": ("plant.r",),
    "max_heading_rate_error": ("controller.e_r",),
    "rms_tau_psi": ("controller.tau_psi",), "rms_v_q": ("controller.v_q",),
    "saturation_fraction": ("controller.tau_psi",), "tau_total_variation_rate": ("controller.tau_psi",),
    "v_q_total_variation_rate": ("controller.v_q",),
    "max_tilt": ("plant.phi", "plant.theta"), "max_altitude_deviation": ("plant.z",),
    "tilt_limited_fraction": ("autopilot.tilt_limited",), "rotor_limited_fraction": ("autopilot.rotor_limited",),
    "yaw_cut_fraction": ("controller.tau_psi", "autopilot.yaw_moment"),
    "max_sideslip": ("plant.psi", "plant.va_x", "plant.va_y"),
    "rms_sideslip_ss": ("plant.psi", "plant.va_x", "plant.va_y"),
    "rms_lateral_airspeed_ss": ("plant.psi", "plant.va_x", "plant.va_y"),
    "rms_airspeed_error_ss": ("controller.v_q", "plant.v_a"),
    "max_rplane_diff": ("plant.x", "plant.y", "kinematic.x", "kinematic.y"),
    "rms_rplane_diff": ("plant.x", "plant.y", "kinematic.x", "kinematic.y"),
    "kinematic_rms_pos_error_ss": ("kinematic.x", "kinematic.y", "reference.x_d", "reference.y_d"),
}
# metrics a controller may report from every one of its samples (_every_sample_metrics): these
# columns replace the recorded rows' NEEDS when the controller records them
_BLOCKS = ("controller.stat_since", "controller.n_samples")
SAMPLED = {"saturation_fraction": (*_BLOCKS, "controller.n_tau_saturated"),
           "tau_total_variation_rate": (*_BLOCKS, "controller.tv_tau_psi"),
           "v_q_total_variation_rate": (*_BLOCKS, "controller.tv_v_q"),
           "max_heading_rate_error": (*_BLOCKS, "controller.peak_e_r")}
NEEDS_ESTIMATE = tuple(name for name, needs in NEEDS.items() if set(_W_HAT) <= set(needs))

# The co-simulation error estimate of a run with master.error_estimate = "richardson"
# (master/execution/richardson.py): E(t) = (y_h - y_{h/2}) 2^p / (2^p - 1) for each recorded column,
# p = master.error_order. Measured when the run is simulated (the series does not carry the
# second pass), so they are never re-measured; NaN without the estimate.
ESTIMATE_METRICS = (
    Metric("cosim_err_pos_max", "m", "estimated co-simulation error of the position: largest |E_x, E_y| over "
           "the recorded rows, against the co-simulation's h -> 0 limit (Richardson, master/execution/richardson.py)"),
    Metric("cosim_err_pos_rms", "m", "estimated co-simulation error of the position: RMS of |E_x, E_y|"),
    Metric("cosim_err_w_hat_max", "m/s", "estimated co-simulation error of the wind estimate: largest "
           "|E_w_hat_x, E_w_hat_y|"),
    Metric("cosim_err_w_hat_rms", "m/s", "estimated co-simulation error of the wind estimate: RMS of "
           "|E_w_hat_x, E_w_hat_y|"),
    Metric("cosim_err_psi_max", "rad", "estimated co-simulation error of the heading psi: largest |E_psi|"),
    Metric("cosim_err_psi_rms", "rad", "estimated co-simulation error of the heading psi: RMS of E_psi"),
)
ESTIMATE_NAMES = tuple(m.name for m in ESTIMATE_METRICS)
METRIC_BY_NAME = {m.name: m for m in METRICS + ESTIMATE_METRICS}


DEFAULT_TAU_MAX = 50.0  # N.m: the saturation level when neither the controller nor the plant has a tau_max


@dataclass
class MetricSettings:
    transient: float = 5.0       # s: "_ss" metrics and the wind-estimate RMS skip this start
    settle_tol: float = 0.2      # m: position error band for the settling time
    t_change: float | None = None  # s: the static wind's change; None: the run's wind.t_change
    tau_max: float | None = None   # N.m: saturation level; None: the run's controller.tau_max (else plant.tau_max)
    extra: list[str] = field(default_factory=list)  # generic metrics "f(comp.var[, t0[, t1]])" (extra_metrics.py)


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles into (-pi, pi]."""
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def _col(df: Series, name: str) -> np.ndarray | None:
    """A column as float64 (NaN where null), or None when it was not recorded."""
    if isinstance(df, pa.Table):
        if name not in df.column_names:
            return None
        column = df.column(name)
        if column.type != pa.float64():
            column = column.cast(pa.float64(), safe=False)  # an integer above 2**53 rounded, as pandas does
        return column.to_numpy()
    return df[name].to_numpy(dtype=float) if name in df.columns else None


def compute_metrics(df: Series, settings: MetricSettings | None = None) -> dict[str, float]:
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
    if all(v is not None for v in (wx, wy, hx, hy)) and not constant_estimate(hx, hy):
        ew = np.hypot(hx - wx, hy - wy)
        out.update(final_wind_estimate_error=float(ew[-1]), rms_wind_estimate_error=_rms(ew[ss]))
        sx, sy = _col(df, "wind.static_x"), _col(df, "wind.static_y")
        if sx is not None and sy is not None:  # against W_o, the part the adaptive law can estimate
            es = np.hypot(hx - sx, hy - sy)
            out.update(final_wind_estimate_static_error=float(es[-1]), rms_wind_estimate_static_error=_rms(es[ss]))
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
    span = t[-1] - t[0]
    if tau is not None:
        out["rms_tau_psi"] = _rms(tau)
        tau_max = DEFAULT_TAU_MAX if settings.tau_max is None else settings.tau_max
        out["saturation_fraction"] = float(np.mean(np.abs(tau) >= tau_max * (1 - 1e-9)))
        out["tau_total_variation_rate"] = float(np.abs(np.diff(tau)).sum() / span) if span > 0 else math.nan
    if vq is not None:
        out["rms_v_q"] = _rms(vq)
    out.update(_every_sample_metrics(df, t, span))
    out.update(_vehicle_metrics(df, settings, ss))
    return out


def constant_estimate(hx: np.ndarray, hy: np.ndarray) -> bool:
    """Whether a wind estimate stays where it started for the whole run: no estimate."""
    return bool(len(hx)) and bool(np.all(hx == hx[0]) and np.all(hy == hy[0]))


def _has(df: Series, name: str) -> bool:
    """Whether the column was recorded with values (an optional "x?" the FMU lacks is all NaN)."""
    values = _col(df, name)
    return values is not None and not bool(np.isnan(values).all())


def metric_notes(df: Series, metrics: dict[str, float], settings: MetricSettings | None = None) -> str:
    """Why the metrics that are NaN are NaN, one clause per reason, e.g. "no controller.w_hat_x,
    controller.w_hat_y recorded (an output the controller does not have): final_wind_estimate_error,
    rms_wind_estimate_error"; "" when every metric has a value or the reasons are not the run's columns."""
    reasons: dict[str, list[str]] = {}
    if not _has(df, "time") or len(df) == 0:
        return "no rows recorded: every metric is NaN"
    hx, hy = _col(df, "controller.w_hat_x"), _col(df, "controller.w_hat_y")
    flat = hx is not None and hy is not None and constant_estimate(hx, hy)
    transient = (settings or MetricSettings()).transient
    early = not bool((_col(df, "time") >= transient).any())  # nothing after the transient to measure
    for name in METRIC_NAMES:
        value = metrics.get(name)
        if value is None or not math.isnan(value):
            continue
        missing = [c for c in NEEDS.get(name, ()) if not _has(df, c)]
        if missing:
            why = f"no {', '.join(missing)} recorded"
            if any(c.startswith("controller.") for c in missing):
                why += " (an output the controller does not have)"
        elif early and METRIC_BY_NAME[name].window == "t >= transient":
            why = f"the run ends before the transient ({transient:g} s, [metrics] transient) is over"
        elif flat and name in NEEDS_ESTIMATE:
            why = (f"the wind estimate controller.w_hat_x, w_hat_y stays ({hx[0]:g}, {hy[0]:g}) over the whole run: "
                   "counted as no estimate")
        elif name == "settling_time":
            why = "the error never stays within settle_tol after t_change (or the run ends before it)"
        else:
            continue
        reasons.setdefault(why, []).append(name)
    return "; ".join(f"{why}: {', '.join(names)}" for why, names in reasons.items())


def _every_sample_metrics(df: Series, t: np.ndarray, span: float) -> dict[str, float]:
    """The controller's maxima, saturation and chattering from its every-sample statistics
    (fmus/shared/heading.c), where it reports them and the rows tile the run with their
    blocks (recorded at controller.stat_interval): they replace the recorded rows' values."""
    out: dict[str, float] = {}
    since, n = _col(df, "controller.stat_since"), _col(df, "controller.n_samples")
    if since is None or n is None or np.isnan(n).all() or tiles(t, since):
        return out
    n_sat = _col(df, "controller.n_tau_saturated")
    if n_sat is not None:
        out["saturation_fraction"] = window_fraction(t, since, n_sat, n)
    for column, metric in (("controller.tv_tau_psi", "tau_total_variation_rate"),
                           ("controller.tv_v_q", "v_q_total_variation_rate")):
        tv = _col(df, column)
        if tv is not None:
            out[metric] = window_sum(t, since, tv) / span if span > 0 else math.nan
    peak = _col(df, "controller.peak_e_r")
    if peak is not None:
        out["max_heading_rate_error"] = window_peak(t, since, peak)
    return out


def _fraction(flag: np.ndarray | None) -> float:
    return float(np.mean(flag > 0.5)) if flag is not None else math.nan


def _vehicle_metrics(df: Series, settings: MetricSettings, ss: np.ndarray) -> dict[str, float]:
    """The full vehicle's metrics (docs/vehicle.md), each where its columns were recorded."""
    out: dict[str, float] = {}
    phi, theta = _col(df, "plant.phi"), _col(df, "plant.theta")
    if phi is not None and theta is not None and ss.any():  # after the start-up, which sets it otherwise
        out["max_tilt"] = float(np.arccos(np.clip(np.cos(phi[ss]) * np.cos(theta[ss]), -1.0, 1.0)).max())
    z = _col(df, "plant.z")
    if z is not None:
        out["max_altitude_deviation"] = float(np.abs(z - z[0]).max())
    out["tilt_limited_fraction"] = _fraction(_col(df, "autopilot.tilt_limited"))
    out["rotor_limited_fraction"] = _fraction(_col(df, "autopilot.rotor_limited"))
    tau, kept = _col(df, "controller.tau_psi"), _col(df, "autopilot.yaw_moment")
    if tau is not None and kept is not None:
        out["yaw_cut_fraction"] = float(np.mean(np.abs(kept) < 0.99 * np.abs(tau)))
    psi, vax, vay = _col(df, "plant.psi"), _col(df, "plant.va_x"), _col(df, "plant.va_y")
    if psi is not None and vax is not None and vay is not None:
        beta = sideslip(vax, vay, psi)
        out.update(max_sideslip=float(np.abs(beta).max()), rms_sideslip_ss=_rms(beta[ss]),
                   rms_lateral_airspeed_ss=_rms((-vax * np.sin(psi) + vay * np.cos(psi))[ss]))
    vq, va = _col(df, "controller.v_q"), _col(df, "plant.v_a")
    if vq is not None and va is not None:
        out["rms_airspeed_error_ss"] = _rms((vq - va)[ss])
    x, y, xk, yk = (_col(df, n) for n in ("plant.x", "plant.y", "kinematic.x", "kinematic.y"))
    if all(v is not None for v in (x, y, xk, yk)):
        d = np.hypot(x - xk, y - yk)
        out.update(max_rplane_diff=float(d.max()), rms_rplane_diff=_rms(d[ss]))
    xd, yd = _col(df, "reference.x_d"), _col(df, "reference.y_d")
    if all(v is not None for v in (xk, yk, xd, yd)):
        out["kinematic_rms_pos_error_ss"] = _rms(np.hypot(xk - xd, yk - yd)[ss])
    return out


def sideslip(va_x: np.ndarray, va_y: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """The side-slip beta [rad]: the angle of the horizontal air-relative velocity
    off the heading e_f = (cos psi, sin psi), positive to the left (towards e_l)."""
    c, s = np.cos(psi), np.sin(psi)
    return np.arctan2(-va_x * s + va_y * c, va_x * c + va_y * s)


_ESTIMATED_PAIRS = (("pos", "plant.x", "plant.y"), ("w_hat", "controller.w_hat_x", "controller.w_hat_y"))
_ESTIMATED_PSI = "plant.psi"
# the recorded columns whose pointwise error estimate estimate_metrics reads
ESTIMATE_NEEDS = (*(c for _, a, b in _ESTIMATED_PAIRS for c in (a, b)), _ESTIMATED_PSI)


def estimate_metrics(errors) -> dict[str, float]:
    """The cosim_err_* summary of a pointwise estimate ({column: E(t)}, master/execution/richardson.py)."""
    out = {name: math.nan for name in ESTIMATE_NAMES}
    get = errors.get
    for what, a, b in _ESTIMATED_PAIRS:
        ea, eb = get(a), get(b)
        if ea is not None and eb is not None and len(ea):
            e = np.hypot(ea, eb)
            out[f"cosim_err_{what}_max"], out[f"cosim_err_{what}_rms"] = float(e.max()), _rms(e)
    e = get(_ESTIMATED_PSI)
    if e is not None and len(e):
        out["cosim_err_psi_max"], out["cosim_err_psi_rms"] = float(np.abs(e).max()), _rms(e)
    return out


METRICS_DOC = Path("docs") / "metrics.md"  # relative to the project root


def metrics_markdown() -> str:
    """docs/metrics.md: the table of every metric (name, unit, definition,
    window) and the settings that shape them, generated from METRICS."""
    defaults = MetricSettings()
    notes = {"transient": "s: the start of the run the `t >= transient` metrics skip",
             "settle_tol": "m: the position-error band of `settling_time`",
             "t_change": "s: the time of the static wind's change (default: the run's wind.t_change)",
             "tau_max": "N.m: the saturation level of `saturation_fraction` (default: the run's "
                        "controller.tau_max; for a controller without one the plant's, said in `notes`)",
             "extra": "generic metrics of any recorded variable, `f(comp.var[, t0[, t1]])` (below)"}
    lines = [
        "# Metrics",
        "",
        "<!-- generated by windquad_cosim.campaign.metrics.write_metrics_doc from METRICS; do not edit -->",
        "",
        "Every run of a campaign gets these columns in `runs.parquet`, computed from its recorded series",
        "(`src/windquad_cosim/campaign/metrics.py`). e is the position error |(x, y) - (x_d, y_d)| of",
        "`plant.x`, `plant.y` against `reference.x_d`, `reference.y_d`; W_hat is the controller's wind",
        "estimate (`controller.w_hat_x`, `w_hat_y`), W the wind (`wind.wind_x`, `wind_y`) and W_o its static",
        "part (`wind.static_x`, `static_y`). A metric whose columns were not recorded, or of a run that did",
        "not complete, is NaN. Unit `1` is a dimensionless fraction. Each metric declares the columns it needs",
        "(`NEEDS`); a completed run's `notes` column says why a metric is NaN: a column it lacks (an output its",
        "controller does not have), or a wind estimate that stays constant over the whole run, which counts as",
        "no estimate (docs/controllers.md).",
        "",
        "| metric | unit | definition | window |",
        "| --- | --- | --- | --- |",
        *(f"| `{m.name}` | {m.unit} | {_cell(m.description)} | {m.window} |" for m in METRICS),
        "",
        "A run with `master.error_estimate = \"richardson\"` (`--error-estimate`) also gets the estimate of",
        "its co-simulation error, from a second pass at half the step (every `master.step_parameters` entry",
        "halved too): E(t) = (y_h - y_h/2) 2^p / (2^p - 1) on the recording grid, p = `master.error_order`.",
        "",
        "| metric | unit | definition | window |",
        "| --- | --- | --- | --- |",
        *(f"| `{m.name}` | {m.unit} | {_cell(m.description)} | {m.window} |" for m in ESTIMATE_METRICS),
        "",
        "The windows come from the experiment's `[metrics]` table (MetricSettings):",
        "",
        "| setting | default | meaning |",
        "| --- | --- | --- |",
        *(f"| `{f.name}` | {getattr(defaults, f.name)} | {notes[f.name]} |" for f in fields(MetricSettings)),
        "",
        *extra_markdown(),
    ]
    return "\n".join(lines)


def extra_markdown() -> list[str]:
    from .extra_metrics import markdown

    return markdown()


def _cell(text: str) -> str:
    return text.replace("|", "\\|")  # a bar inside a Markdown table cell


def write_metrics_doc(path: Path | str) -> Path:
    """Write metrics_markdown() to path (the project's is docs/metrics.md)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(metrics_markdown())
    return path
