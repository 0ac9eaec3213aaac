"""The paper reproduction: its figures drawn again and a claims table, every
number read from the Parquet results of the campaigns `make run-campaign` runs
(experiments/paper_*.toml, robustness_*.toml).

Each claim of the paper's sections 4 and 5 gets the measured numbers, a
verdict (reproduced, partly, not reproduced) and the reason, with the
thresholds stated in the reason so a reader can disagree with them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from ..campaign.samples import tiles, window_peak, window_sum
from ..errors import StudyError
from .document import Block, Bullets, Heading, Image, Para, Table, figure_png, write_document
from .figures import (
    chatter_figure,
    gust_figure,
    heading_inputs_figure,
    plane_figure,
    position_error,
    robustness_figure,
    wind_figure,
    window,
)
from .selection import one_completed
from .verdicts import REPRODUCED, THRESHOLD, Check, Claim, headline

CAMPAIGNS = ("paper_straight_line", "paper_sinusoid", "paper_baselines", "paper_sign_vs_tanh", "robustness_wind",
             "robustness_gust")
V = 12.0           # m/s, the reference speed of docs/model.md section 5
K_P = 1.0          # 1/s
EPS = 0.25         # s: the heading-rate bound gamma = 1/eps (see claim 7)


class Results:
    """The campaigns' runs tables and series, by campaign name."""

    speed, eps = V, EPS  # the scenarios' reference speed and heading-loop eps (study/vehicle.py flies others)

    def __init__(self, results_dir: Path):
        self.dir = Path(results_dir)
        missing = [c for c in CAMPAIGNS if not (self.dir / c / "runs.parquet").exists()]
        if missing:
            raise StudyError(f"{self.dir}: no results of {', '.join(missing)}; run `make run-campaign` "
                                    "(or windquad run-campaign experiments/<name>.toml) first")
        self.runs = {c: pd.read_parquet(self.dir / c / "runs.parquet") for c in CAMPAIGNS}

    def run(self, campaign: str, **where) -> pd.Series:
        return one_completed(self.runs[campaign], where, self.dir / campaign / "runs.parquet")

    def series(self, campaign: str, run: pd.Series) -> pd.DataFrame:
        return pd.read_parquet(self.dir / campaign / "timeseries" / f"{run.run_id}.parquet")


def _wind_static_error(df: pd.DataFrame) -> np.ndarray:
    return np.hypot(df["controller.w_hat_x"] - df["wind.static_x"],
                    df["controller.w_hat_y"] - df["wind.static_y"]).to_numpy()


# The windows of the steady claims: the straight line's last 5 s before and after the wind
# change at 20 s, the sinusoid's [10, 20) and [30, 60] s (the change and its transient left out)
LINE_WINDOWS = ((15.0, 20.0), (35.0, 40.0))
SINUSOID_WINDOWS = ((10.0, 20.0), (30.0, 60.0))


T_CHANGE = 20.0  # s: the static wind's change in the paper's scenarios


def _w(a: float, b: float) -> str:
    """A window as the table states it: open at the wind change, closed at the end of the run."""
    return f"[{a:g}, {b:g}) s" if b <= T_CHANGE else f"[{a:g}, {b:g}] s"


def _in(df: pd.DataFrame, a: float, b: float) -> pd.DataFrame:
    """The rows of window [a, b) ([a, b] when b is the end of the run)."""
    return window(df, a, b + 1e-9 if b >= df.time.iloc[-1] - 1e-9 else b)


def _rms(x) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def _adaptive_only(r) -> pd.Series:
    """The sinusoid's adaptive-only run under the varying wind."""
    return r.run("paper_sinusoid", wind__a_x=1.0, controller__sliding=False)


def _baselines(r, windows: list[str], sliding: list[float]) -> str:
    """Claim 5's baselines (experiments/paper_baselines.toml), when the campaign is there: the
    gain-matched adaptive-only run under the paper's heading law and under the default's psi_d''
    feed-forward, and adaptive + sliding under the feed-forward."""
    if "paper_baselines" not in r.runs:
        return ""
    k = K_P + 2.0 / 0.2  # K_p + K_s / phi, the sliding term's slope near S = 0 added

    def rms(**where) -> list[float]:
        df = r.series("paper_baselines", r.run("paper_baselines", **where))
        return _steady(df, position_error(df))

    def say(values: list[float]) -> str:
        return ", ".join(f"{v:.3f} m" for v in values)

    gm, gm_ff = rms(controller__K_p_x=k, controller__heading_ddff=False), \
        rms(controller__K_p_x=k, controller__heading_ddff=True)
    sm_ff = rms(controller__K_p_x=K_P, controller__heading_ddff=True)
    return (f"gain-matched baseline, adaptive only at K_p = K_p + K_s/phi = {k:g} 1/s, in {' and '.join(windows)}: "
            f"RMS error {say(gm)} under the paper's heading law (sliding mode against it: "
            + ", ".join(f"x{s_ / g:.2f}" for s_, g in zip(sliding, gm)) + f"); with the psi_d'' feed-forward "
            f"{say(gm_ff)}, against adaptive + sliding mode with it {say(sm_ff)} (x"
            + ", x".join(f"{s_ / g:.2f}" for s_, g in zip(sm_ff, gm_ff)) + "). Not counted in the verdict: the "
            "paper compares at equal K_p")


def claims(r: Results) -> list[Claim]:
    """The claims, in the paper's order (claim 10 is the full vehicle's: study/vehicle.py)."""
    return _straight_line_claims(r) + _sinusoid_claims(r) + [_robustness_claim(r), _chattering_claim(r),
                                                              _sliding_surface_claim(r)]


def _straight_line_claims(r) -> list[Claim]:
    """Claims 1 to 3: the straight line with a wind change at 20 s (section 4.1), each in the last
    5 s before the change and the last 5 s of the run."""
    out: list[Claim] = []
    nom = r.series("paper_straight_line", r.run("paper_straight_line", controller__adaptive=False))
    ada = r.series("paper_straight_line", r.run("paper_straight_line", controller__adaptive=True))
    winds = (((2.5, -2.0)), ((-3.0, 2.0)))   # W_o before and after the change (docs/model.md section 5)
    # -- 1: no compensation -> erroneous trajectory (fig. 5)
    tests = []
    for (a, b), (wx, wy) in zip(LINE_WINDOWS, winds):
        pred = math.hypot(wx, wy) / K_P
        mean = position_error(_in(nom, a, b)).mean()
        tests.append(Check(f"no compensation: mean error {mean:.3f} m against |W_o|/K_p = {pred:.3f} m, relative "
                          "difference", _w(a, b), abs(mean / pred - 1), "offset_tolerance"))
    tests += [Check("adaptive: mean error [m]", _w(a, b), float(position_error(_in(ada, a, b)).mean()),
                   "adaptive_offset") for a, b in LINE_WINDOWS]
    out.append(Claim(1, "4, fig. 5", "Wind without compensation gives an erroneous trajectory.", tests,
                     "the uncompensated loop settles at the offset |W_o|/K_p, the adaptive loop near 0"))
    # -- 2: estimate converges to the static wind, also after the change (fig. 6)
    es = pd.Series(_wind_static_error(ada), index=ada.index)
    tests = [Check("mean |W_hat - W_o| [m/s]", _w(a, b), float(es[_in(ada, a, b).index].mean()),
                  "estimate_converged") for a, b in LINE_WINDOWS]
    out.append(Claim(2, "4.1, fig. 6", "The estimate converges to the static wind, also after the change at 20 s.",
                     tests, "converged: the mean estimate error of each window within 2 % of |W_o|"))
    # -- 3: heading not zero, so as to compensate crosswind (fig. 7)
    tests = []
    for (a, b), (wx, wy) in zip(LINE_WINDOWS, winds):
        crab = math.atan2(-wy, r.speed - wx)
        psi = float(_in(ada, a, b)["plant.psi"].mean())
        tests.append(Check(f"mean heading {psi:.4f} rad against the crab angle {crab:.4f} rad, difference [rad]",
                          _w(a, b), abs(psi - crab), "crab_angle"))
    out.append(Claim(3, "4.1, fig. 7", "The heading is not zero: the vehicle crabs to compensate the crosswind.",
                     tests, "the heading that cancels the crosswind, atan2(-w_y, V - w_x)"))
    return out


def _steady(df: pd.DataFrame, values) -> list[float]:
    """RMS of a per-row quantity in each sinusoid window."""
    v = pd.Series(np.asarray(values, dtype=float), index=df.index)
    return [_rms(v[_in(df, a, b).index]) for a, b in SINUSOID_WINDOWS]


def _sinusoid_claims(r) -> list[Claim]:
    """Claims 4 to 7: the sinusoid under time-varying wind (section 4.2), in the windows
    [10, 20) and [30, 60] s that leave out the wind change at 20 s and its transient."""
    out: list[Claim] = []
    st_run = r.run("paper_sinusoid", wind__a_x=0.0, controller__sliding=False)
    st = r.series("paper_sinusoid", st_run)
    va_run = _adaptive_only(r)
    va = r.series("paper_sinusoid", va_run)
    sm_run = r.run("paper_sinusoid", wind__a_x=1.0, controller__sliding=True)
    sm = r.series("paper_sinusoid", sm_run)
    windows = [_w(a, b) for a, b in SINUSOID_WINDOWS]
    e = {k: _steady(df, position_error(df)) for k, df in (("st", st), ("va", va), ("sm", sm))}
    est = {k: _steady(df, _wind_static_error(df)) for k, df in (("st", st), ("va", va), ("sm", sm))}
    # -- 4: adaptive alone degraded by time-varying wind (fig. 9)
    tests = [Check(f"RMS error {e['va'][i]:.3f} m varying vs {e['st'][i]:.3f} m static only, worse by", w,
                  e["va"][i] / e["st"][i] - 1, "degraded") for i, w in enumerate(windows)]
    tests += [Check(f"RMS |W_hat - W_o| {est['va'][i]:.3f} vs {est['st'][i]:.3f} m/s, worse by", w,
                   est["va"][i] / est["st"][i] - 1, "degraded") for i, w in enumerate(windows)]
    out.append(Claim(4, "4.2, fig. 9", "Adaptive control alone is degraded by the time-varying wind "
                     "(tracking and estimation).", tests,
                     "degraded: worse than under the static wind alone, in tracking and in estimation, outside the "
                     "wind change (over t >= 5 s the change's transient dominates both runs)",
                     notes=f"over t >= 5 s: x{va_run.rms_pos_error_ss / st_run.rms_pos_error_ss:.2f} in tracking "
                           "(the change's transient in both runs)"))
    # -- 5: adaptive + sliding improves tracking considerably (figs. 10, 12), at the paper's equal K_p
    tests = [Check(f"RMS error {e['sm'][i]:.3f} m with sliding mode vs {e['va'][i]:.3f} m adaptive only, "
                  "falls by", w, 1 - e["sm"][i] / e["va"][i], "improves_tracking") for i, w in enumerate(windows)]
    notes = _baselines(r, windows, e["sm"])
    out.append(Claim(5, "4.2, figs. 10, 12", "Adaptive + sliding mode improves the tracking considerably.", tests,
                     "considerably: the RMS error falls by more than the threshold, at the paper's equal K_p",
                     notes=notes))
    # -- 6: the estimate also improves with sliding mode (fig. 10)
    tests = [Check(f"RMS |W_hat - W_o| {est['sm'][i]:.3f} m/s with sliding mode vs {est['va'][i]:.3f} without, "
                  "falls by", w, 1 - est["sm"][i] / est["va"][i], "improves_estimate") for i, w in enumerate(windows)]
    last = (float(_wind_static_error(sm)[-1]), float(_wind_static_error(va)[-1]))
    out.append(Claim(6, "4.2, fig. 10", "The estimate also improves with sliding mode, converging to the static "
                     "wind.", tests,
                     "docs/model.md section 7 expects the opposite: once the sliding term holds S near 0, "
                     "adaptation (W_hat' = Lambda S) runs at about Lambda / (K_p + K_s/phi), so the estimate "
                     "converges more slowly",
                     notes=f"at the single sample t = 60 s: {last[0]:.3f} vs {last[1]:.3f} m/s (not judged: one "
                           "sample near a peak of the adaptive-only run's oscillation)"))
    # -- 7: heading rate within its bound (fig. 11), every controller sample
    gamma = 1.0 / r.eps
    full, late, source = _peak(sm, "controller.e_r", "controller.peak_e_r", 0.0), \
        _peak(sm, "controller.e_r", "controller.peak_e_r", 1.0), _source(sm, "controller.peak_e_r")
    out.append(Claim(7, "4.2, fig. 11", "The heading rate stays within the saturation limit gamma "
                     "(assumption A2: |r - psi_d'| bounded by gamma).",
                     [Check("max |r - psi_d'| [rad/s]", "whole run", full, "heading_rate_bound", gamma),
                      Check("max |r - psi_d'| [rad/s]", "t >= 1 s", late, "heading_rate_bound", gamma)],
                     f"gamma = 1/eps = {gamma:g} rad/s (the paper gives no gamma: the bounded heading loop "
                     f"z = eps e2 + tanh(e1) -> 0 implies |e2| <= 1/eps); maxima over {source}",
                     notes=f"tau_psi saturated in {sm_run.saturation_fraction:.1%} of the controller's samples"))
    return out


def _stats(df: pd.DataFrame, stat: str) -> tuple[np.ndarray, np.ndarray] | None:
    """(time, stat_since) when the controller's every-sample statistic `stat` was recorded and its
    blocks tile the run (campaign/samples.py), else None: the recorded rows are all there is."""
    if stat not in df.columns or "controller.stat_since" not in df.columns or not df[stat].notna().any():
        return None
    t, since = df.time.to_numpy(), df["controller.stat_since"].to_numpy(dtype=float)
    return None if tiles(t, since) else (t, since)


def _source(df: pd.DataFrame, stat: str) -> str:
    return "every controller sample" if _stats(df, stat) is not None else "the recorded rows"


def _peak(df: pd.DataFrame, column: str, stat: str, t0: float) -> float:
    """max |column| for t >= t0: every controller sample when the controller reports stat, else the
    recorded rows."""
    found = _stats(df, stat)
    if found is not None:
        return window_peak(*found, df[stat].to_numpy(dtype=float), t0)
    return float(np.abs(df[column][df.time >= t0]).max())


def _tv_rate(df: pd.DataFrame, column: str, stat: str) -> float:
    """Total variation per second of a command over the sinusoid windows: every controller
    sample when the controller reports stat, else the recorded rows."""
    span = sum(b - a for a, b in SINUSOID_WINDOWS)
    found = _stats(df, stat)
    if found is not None:
        c = df[stat].to_numpy(dtype=float)
        return sum(window_sum(*found, c, a, b) for a, b in SINUSOID_WINDOWS) / span
    return sum(float(np.abs(np.diff(_in(df, a, b)[column].to_numpy())).sum()) for a, b in SINUSOID_WINDOWS) / span


def _robustness_claim(r: Results) -> Claim:
    """Claim 8: wind up to 40 % of the speed (section 5): the sweep (no wind change, t >= 5 s) and
    the paper's own sinusoid with its change, in the windows that leave the change out."""
    rw = r.runs["robustness_wind"]
    cell = rw[(rw["controller.K_s_x"] == 2.0) & (rw["controller.Lambda_x"] == 0.5)].copy()
    cell["frac"] = np.hypot(cell["wind.w0_x"], cell["wind.w0_y"]) / V
    ok = cell.status == "completed"
    cell["err"] = np.where(ok, cell.rms_pos_error_ss, np.inf)   # a run that did not complete does not hold
    within = cell[cell.frac <= 0.4 + 1e-9]
    holds = cell.err < THRESHOLD["tracking_holds"].value
    failing = cell.frac[~holds]
    max_ok = float(cell.frac[cell.frac < failing.min()].max()) if len(failing) else float(cell.frac.max())
    sm_run = r.run("paper_sinusoid", wind__a_x=1.0, controller__sliding=True)
    sm = r.series("paper_sinusoid", sm_run)
    e = _steady(sm, position_error(sm))
    tests = [Check(f"sweep, {len(within)} runs, static wind <= 40 % of V (crosswind, headwind), no change: worst RMS "
                  "error [m]", "t >= 5 s", float(within.err.max()), "tracking_holds")]
    tests += [Check("paper's sinusoid, wind change at 20 s: RMS error [m]", _w(a, b), v, "tracking_holds")
              for (a, b), v in zip(SINUSOID_WINDOWS, e)]
    beyond = cell[cell.frac > 0.4 + 1e-9]
    return Claim(8, "5", "Tracking holds under static/varying wind up to 40 % of the vehicle's speed.", tests,
                 "holds: RMS position error below the threshold in every run (K_s = 2, Lambda = 0.5, a = (1, 1) m/s)",
                 notes=f"the sweep holds up to {max_ok:.0%} of V"
                       + (f"; worst beyond 40 %: {beyond.err.max():.3f} m" if len(beyond) else "")
                       + f"; the paper's sinusoid over t >= 5 s: {sm_run.rms_pos_error_ss:.3f} m "
                         "(the change's transient included)")


def _sign_tanh(r) -> tuple[pd.DataFrame, pd.DataFrame]:
    return (r.series("paper_sign_vs_tanh", r.run("paper_sign_vs_tanh", controller__phi=0.0)),
            r.series("paper_sign_vs_tanh", r.run("paper_sign_vs_tanh", controller__phi=0.2)))


def _chattering_claim(r) -> Claim:
    """Claim 9: sign chatters, tanh does not (Remark 1), on both commands, every controller sample."""
    sg, th = _sign_tanh(r)
    where = " and ".join(_w(a, b) for a, b in SINUSOID_WINDOWS)
    tests = []
    for column, stat, unit in (("controller.tau_psi", "controller.tv_tau_psi", "N.m/s"),
                               ("controller.v_q", "controller.tv_v_q", "m/s2")):
        a, b = _tv_rate(sg, column, stat), _tv_rate(th, column, stat)
        tests.append(Check(f"total variation of {column.split('.')[1]} {a:.3g} {unit} with sign vs {b:.3g} with tanh, "
                          "factor", where, a / b, "chattering_factor"))
    return Claim(9, "3, Remark 1", "sign() in the sliding term chatters; tanh(S/phi) removes it.", tests,
                 f"chattering: total variation per second over {_source(sg, 'controller.tv_tau_psi')} (tanh: "
                 "phi = 0.2 m, the paper's)")


def _sliding_surface_claim(r) -> Claim:
    """Claim 11: under sign() the sliding surface S reaches 0 (the sliding mode of section 3)."""
    sg, th = _sign_tanh(r)
    s = {k: _steady(df, np.hypot(df["controller.s_x"], df["controller.s_y"])) for k, df in (("sg", sg), ("th", th))}
    tests = [Check("RMS |S| [m] under sign()", _w(a, b), v, "sliding_surface")
             for (a, b), v in zip(SINUSOID_WINDOWS, s["sg"])]
    return Claim(11, "3, eqs. 23-26", "Under sign() the sliding surface S = zeta - zeta_d goes to 0.", tests,
                 "S -> 0 within what a sampled sign() can hold (K_s h_c); the heading loop stands between u and "
                 "the plant's velocity, which the sliding argument takes as immediate",
                 notes="with tanh (phi = 0.2 m): " + ", ".join(f"{v:.3f} m" for v in s["th"]))


def _figures(r: Results) -> list[Block]:
    sl = {a: r.series("paper_straight_line", r.run("paper_straight_line", controller__adaptive=a))
          for a in (False, True)}
    sin = {False: r.series("paper_sinusoid", _adaptive_only(r)),
           True: r.series("paper_sinusoid", r.run("paper_sinusoid", wind__a_x=1.0, controller__sliding=True))}
    sg = r.series("paper_sign_vs_tanh", r.run("paper_sign_vs_tanh", controller__phi=0.0))
    th = r.series("paper_sign_vs_tanh", r.run("paper_sign_vs_tanh", controller__phi=0.2))
    figs = [
        ("fig5_8", "Figs. 5 and 8: straight line, no compensation against adaptive",
         plane_figure({"no compensation": sl[False], "adaptive": sl[True]}, "Straight line (figs. 5, 8)")),
        ("fig6", "Fig. 6: wind and its estimate, straight line, adaptive", wind_figure(sl[True], "Fig. 6")),
        ("fig7", "Fig. 7: heading and inputs, straight line, adaptive",
         heading_inputs_figure(sl[True], "Fig. 7", 1.0 / EPS)),
        ("fig9", "Fig. 9: wind and its estimate, sinusoid, adaptive only", wind_figure(sin[False], "Fig. 9")),
        ("fig10", "Fig. 10: wind and its estimate, sinusoid, adaptive + sliding mode",
         wind_figure(sin[True], "Fig. 10")),
        ("fig11", "Fig. 11: heading and inputs, sinusoid, adaptive + sliding mode",
         heading_inputs_figure(sin[True], "Fig. 11", 1.0 / EPS)),
        ("fig12", "Fig. 12: sinusoid tracking, adaptive only against adaptive + sliding mode",
         plane_figure({"adaptive": sin[False], "adaptive + sliding": sin[True]}, "Sinusoid (fig. 12)")),
        ("remark1", "Remark 1: chattering with sign, none with tanh", chatter_figure(sg, th)),
        ("robustness_wind", "Robustness map: static wind against K_s", robustness_figure(r.runs["robustness_wind"], V)),
        ("robustness_gust", "Robustness: gusts against K_s", gust_figure(r.runs["robustness_gust"])),
    ]
    blocks = []
    for name, caption, fig in figs:
        blocks += [Heading(3, caption), Image(figure_png(fig), f"{name}.png", caption)]
    return blocks


def _accuracy_blocks(results_dir: Path) -> list[Block]:
    """How much of what is seen is the co-simulation: the step-size study against the
    monolithic reference (`make accuracy`), when its results are there."""
    study = Path(results_dir) / "step_size_study"
    blocks: list[Block] = [Heading(2, "How much of it is the co-simulation?")]
    if not (study / "runs.parquet").exists():
        return blocks + [Para("No step-size study in the results: `make accuracy` runs it.")] + \
            _estimate_blocks(Path(results_dir), None)
    from .accuracy import observed_orders, step_errors

    errors = step_errors(study)
    orders = observed_orders(errors)
    disc = "controller.discretisation"
    keys = ([disc] if disc in orders.columns else []) + ["master.algorithm", "master.extrapolation"]
    at_default = errors[(errors["master.step"] - 0.01).abs() < 1e-12].set_index(keys)["max_pos_diff"]
    names = {0: "sample and hold", 1: "mid-step"}
    rows = [[*([names.get(int(r[disc]), str(r[disc]))] if disc in keys else []), str(r["master.algorithm"]),
             str(r["master.extrapolation"]), f"{r['order_max_pos']:.3f}", f"{r['C_max_pos']:.3g}",
             f"{at_default.get(tuple(r[k] for k in keys)):.3g}"]
            for _, r in orders.iterrows()]
    default = at_default.get(tuple(([1] if disc in keys else []) + ["gauss-seidel", "zoh"]), at_default.min())
    blocks += [
        Para("The straight line with the wind change, co-simulated at communication steps from 40 ms to 0.5 ms "
             "(controller step linked), against `windquad_cosim.study.monolithic`: the same closed loop in continuous "
             "time, solved to 1e-10 by an integrator of its own, no FMU. With the sample-and-hold controller "
             "(`controller.discretisation = 0`, the earlier default) the maximum position difference falls as "
             "C x step, first order; the "
             "mid-step controller (`discretisation = 1`, docs/model.md section 4, the default) is second order under "
             f"the default master (Gauss-Seidel, zoh; C in m/s2 then): at 10 ms {default:.2g} m at most, against "
             "the metres the claims measure. Results: `step_size_study/accuracy.md`."),
        Table([*(["controller"] if disc in keys else []), "algorithm", "extrapolation",
               "observed order (max position)", "C [m/s^p]", "max difference at 10 ms [m]"], rows,
              [False] * (len(keys)) + [True, True, True]),
    ]
    scenarios = study / "scenarios.json"
    if scenarios.exists():
        table = pd.read_json(scenarios, orient="records")
        blocks += [
            Para("The paper's two scenarios at 10 ms with the default master, before (sample and hold, the wind "
                 "stepped before the plant) and after (mid-step, the plant before the wind: the standard wiring's "
                 "`master.order`), each change alone in between; `step_size_study/accuracy.md` says why the order "
                 "matters."),
            Table(["scenario", "controller and order", "RMS [cm]", "max [cm]", "t of max [s]", "estimated RMS [cm]",
                   "estimated max [cm]"],
                  [[r["scenario"], r["controller and order"], f"{100 * r['rms_pos_diff']:.3g}",
                    f"{100 * r['max_pos_diff']:.3g}", f"{r['t_max_pos_diff']:g}", f"{100 * r['cosim_err_pos_rms']:.3g}",
                    f"{100 * r['cosim_err_pos_max']:.3g}"] for _, r in table.iterrows()],
                  [False, False, True, True, True, True, True]),
        ]
    figure = study / "accuracy.png"
    if figure.exists():
        blocks.append(Image(figure.read_bytes(), "accuracy.png", "co-simulation error against the step"))
    return blocks + _estimate_blocks(Path(results_dir), errors)


ESTIMATED_CAMPAIGNS = ("paper_straight_line", "paper_sinusoid", "paper_sign_vs_tanh")


def _estimate_blocks(results_dir: Path, study: pd.DataFrame | None) -> list[Block]:
    """Every paper run's own error estimate (master.error_estimate) against its measured
    difference to the monolithic reference, and the step-size study's, in one figure."""
    from .accuracy import BAND, estimate_check, in_band, plot_estimates

    tables, rows = {}, []
    for name in ESTIMATED_CAMPAIGNS:
        if not (results_dir / name / "manifest.json").exists():
            continue
        check = estimate_check(results_dir / name)
        tables[name] = check
        ok = in_band(check)
        swept = [c for c in check.columns if "." in c and not c.startswith("cosim_err")]
        for i, r in check.iterrows():
            what = ", ".join(f"{c.split('.')[-1]}={r[c]}" for c in swept)
            verdict = r["note"] or ("within x2" if ok[i] else "outside x2")
            rows.append([name, what, *(f"{100 * r[c]:.3g}" for c in ("cosim_err_pos_rms", "rms_pos_diff",
                                                                      "cosim_err_pos_max", "max_pos_diff")),
                         verdict])
    if not rows:
        return []
    measured = pd.concat(tables.values())
    ok = in_band(measured)
    if study is not None and study["ratio_max"].notna().any():
        tables["step_size_study (every step, algorithm, extrapolation)"] = study
    png = plot_estimates(tables, results_dir / "reproduction_estimate.png")
    return [
        Heading(3, "The error estimate of every run"),
        Para(f"Each run of {', '.join(f'`{c}`' for c in ESTIMATED_CAMPAIGNS)} estimates its own co-simulation "
             "error (`master.error_estimate = \"richardson\"`: a second pass at half the step, "
             "master/execution/richardson.py), here against its difference to the monolithic reference. "
             f"{int(ok.sum())} of {int(ok.notna().sum())} runs the reference models are within a factor of "
             f"{BAND:g} in both RMS and max; sign() (phi = 0) is not modelled by the reference."),
        Table(["campaign", "run", "estimated RMS [cm]", "measured RMS [cm]", "estimated max [cm]",
               "measured max [cm]", "estimate"], rows, [False, False, True, True, True, True, False]),
        Image(png.read_bytes(), png.name, "estimated against measured co-simulation error"),
    ]


def _controller_blocks(results_dir: Path, in_vehicle_section: bool) -> list[Block]:
    """The controller comparison on the full vehicle (study/vehicle_controllers.py), when run:
    a subsection of the full-vehicle section, or a section of its own without it."""
    from .vehicle_controllers import comparison_blocks

    blocks = comparison_blocks(results_dir)
    return blocks if in_vehicle_section or not blocks else [Heading(2, "The full vehicle"), *blocks]


def write_reproduction(results_dir: Path) -> tuple[Path, Path, list[Claim]]:
    """results_dir/reproduction.md and .html from the campaigns' results."""
    r = Results(results_dir)
    items = claims(r)
    from .vehicle import ClaimKit, vehicle_section  # the full vehicle, when its campaigns have run

    vehicle = vehicle_section(Path(results_dir), ClaimKit(Claim, _straight_line_claims, _sinusoid_claims,
                                                          _chattering_claim, _sliding_surface_claim))
    header = ["#", "paper section", "claim", "window", "measured against the threshold (margin)", "verdict", "reason"]
    if vehicle is not None:   # claim 10 with the paper's phi is counted; the vehicle tuning is not
        items.append(next(c for c in vehicle.claims[("vehicle", "paper")] if c.number == 10))
        header += ["full vehicle, paper's phi = 0.2 m", "full vehicle, tuned phi = 1 m (not counted)"]
    items.sort(key=lambda c: c.number)
    rows = []
    for c in items:
        row = [str(c.number), c.where, c.claim, c.window, c.measured, c.verdict_text, c.reason]
        if vehicle is not None:
            row += [vehicle.verdict(c.number, "paper"), vehicle.verdict(c.number, "tuned")]
        rows.append(row)
    fragile = [c for c in items if c.fragile]
    counted = ("the paper's own settings: its heading law without the psi_d'' feed-forward, claim 10 with its "
               "phi = 0.2 m on the full vehicle" if vehicle is not None else
               "the paper's own settings, its heading law; no full-vehicle results, so no claim 10")
    blocks = [
        Heading(1, "Reproduction of Escareño et al., robust-adaptive quadrotor control under 2-D wind"),
        Para(f"{headline(items, counted)}. Values of docs/model.md section 5; every number below is read from the "
             f"Parquet results in `{results_dir}/<campaign>/` of the campaigns "
             + ", ".join(f"`{c}`" for c in CAMPAIGNS) + "; `make run-campaign` runs them all again."),
        Heading(2, "Claims"),
        Para("Each claim is a set of tests, each a value in a stated window against a threshold: reproduced when "
             "every test passes, partly when some do, not reproduced when none does. The margin is the factor by "
             "which a test passes (under 1: fails). A verdict that changes with the claim's thresholds at 0.5x or "
             "2x is fragile: not settled. Every threshold is in docs/claims.md (study/verdicts.py)."
             + (" Fragile: " + "; ".join(f"claim {c.number} ({c.verdict} at 1x, {c.under_change[0]} at 0.5x, "
                                         f"{c.under_change[1]} at 2x)" for c in fragile) + "." if fragile else "")),
        Table(header, rows, [True] + [False] * (len(header) - 1),
              ["" if c.verdict == REPRODUCED and not c.fragile else "failed" for c in items]),
        # the figures right after the claims they support; how much is the co-simulation comes after
        Heading(2, "The paper's figures, drawn again"),
        Para("Each figure uses the run named in its caption; the per-campaign reports show every run: "
             + ", ".join(f"[{c}]({c}/report.html)" for c in CAMPAIGNS) + "."),
        *_figures(r),
        *_accuracy_blocks(Path(results_dir)),
        *(vehicle.blocks if vehicle is not None else []),
        *_controller_blocks(Path(results_dir), vehicle is not None),
        Heading(2, "Campaigns"),
        Bullets([f"`{c}`: {len(r.runs[c])} runs, "
                 f"{int((r.runs[c].status == 'completed').sum())} completed; report [{c}/report.html]({c}/report.html)"
                 for c in CAMPAIGNS]
                + (["`step_size_study`: report [step_size_study/report.html](step_size_study/report.html), "
                    "accuracy [step_size_study/accuracy.md](step_size_study/accuracy.md)"]
                   if (Path(results_dir) / "step_size_study" / "runs.parquet").is_file() else [])),
    ]
    md, html = write_document(Path(results_dir), "reproduction", "Reproduction of Escareño et al.", blocks)
    return md, html, items
