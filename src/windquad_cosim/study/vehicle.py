"""The full-vehicle study (docs/vehicle.md section 6): the paper's controller flying the
rigid-body quadrotor through the autopilot, against its kinematic twin (the same
controller settings and the same wind on the kinematic plant, in the same co-simulation:
experiments/systems/windquad_6dof_twin.toml), every number read from the Parquet results
of the campaigns VEHICLE_CAMPAIGNS (experiments/vehicle_*.toml).

- the trim table: tilt and rotor speed in level flight at airspeed 0 to 15 m/s;
- the paper's line and sinusoid at V = 6 m/s on both plants, overlaid;
- the claims of the reproduction on the full vehicle and on its twin, with the paper's
  boundary layer phi = 0.2 m and the vehicle tuning phi = 1 m, and claim 10, the paper's
  section 2 premise "the R-plane assumption holds", quantified;
- the envelope: V x wind magnitude x wind kind, where the controller tracks and, where it
  does not, which limit is active (tilt, rotors, the heading loop's torque).

vehicle_section(results_dir, kit) gives the report's blocks and the claims, or None when the
campaigns have not been run; the reproduction lends it its claim functions (ClaimKit)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from ..campaign.metrics import compute_metrics, sideslip
from ..errors import StudyError
from .document import Block, Heading, Image, Para, Table, figure_png
from .figures import legend_outside, position_error
from .selection import journal_settings, one_completed
from .verdicts import THRESHOLD, Check, Claim

VEHICLE_CAMPAIGNS = ("vehicle_trim", "vehicle_line", "vehicle_sinusoid", "vehicle_sign_vs_tanh", "vehicle_envelope")
SPEED = 6.0            # m/s: the paper's scenarios on the vehicle (inside the envelope)
EPS = 0.35             # s: the vehicle's heading loop (systems/windquad_6dof.toml)
TAU_MAX = 0.12         # N m: the yaw authority at hover
TILT_MAX = 50.0        # deg: the autopilot's tilt limit
PHI = {"paper": 0.2, "tuned": 1.0}   # m: the paper's boundary layer and the vehicle tuning
ACTIVE = 0.05          # a limit active in more than 5 % of the rows is named as a cause
# the thresholds are study/verdicts.py's (docs/claims.md): tracking holds below HOLDS (as claim 8);
# claim 10's R-plane premise holds at a point when the vehicle stays within RPLANE_RMS of its twin,
# flies v_q within AIRSPEED_RMS and slips sideways by less than LATERAL_RMS (RMS after the transient)
HOLDS = THRESHOLD["tracking_holds"].value                 # m
RPLANE_RMS = THRESHOLD["rplane_rms"].value                # m
AIRSPEED_RMS = THRESHOLD["airspeed_rms"].value            # m/s
LATERAL_RMS = THRESHOLD["lateral_airspeed_rms"].value     # m/s
PAPER_RANGE = 0.4      # |W| / V: the paper's wind range (section 5), claim 10's points
_PAPER_TO_VEHICLE = {"paper_straight_line": "vehicle_line", "paper_sinusoid": "vehicle_sinusoid",
                     "paper_sign_vs_tanh": "vehicle_sign_vs_tanh"}
PLANTS = ("vehicle", "kinematic")   # the full vehicle, its kinematic twin


@dataclass
class ClaimKit:
    """What the reproduction lends this study: its Claim type and its claim functions
    (study/reproduction.py passes them; importing it here would close an import circle)."""

    claim: type
    straight_line: Callable     # claims 1 to 3 of a Results-like object
    sinusoid: Callable          # claims 4 to 7
    chattering: Callable        # claim 9
    sliding_surface: Callable   # claim 11


def _read_runs(results_dir: Path, campaign: str) -> pd.DataFrame:
    path = Path(results_dir) / campaign / "runs.parquet"
    if not path.exists():
        raise StudyError(f"{Path(results_dir)}: no results of {campaign}; run `make run-campaign` "
                         f"(or windquad run-campaign experiments/{campaign}.toml) first")
    return pd.read_parquet(path)


def _series(results_dir: Path, campaign: str, run_id: str) -> pd.DataFrame:
    return pd.read_parquet(Path(results_dir) / campaign / "timeseries" / f"{run_id}.parquet")


def as_kinematic(df: pd.DataFrame) -> pd.DataFrame:
    """The twin's loop under the standard names: kinematic.* as plant.*, kinematic_controller.*
    as controller.* (the full vehicle's own columns dropped), so that every metric and claim
    reads it as a kinematic run."""
    own = [c for c in df.columns if c.startswith(("plant.", "controller.", "autopilot."))]
    renamed = {c: "plant." + c.split(".", 1)[1] for c in df.columns if c.startswith("kinematic.")}
    renamed.update({c: "controller." + c.split(".", 1)[1] for c in df.columns
                    if c.startswith("kinematic_controller.")})
    return df.drop(columns=own).rename(columns=renamed)


class TwinResults:
    """The vehicle campaigns seen as the reproduction's Results (the same run, series,
    runs, speed, eps), so that its claim functions run unchanged: paper_straight_line is vehicle_line, paper_sinusoid
    vehicle_sinusoid, paper_sign_vs_tanh vehicle_sign_vs_tanh; runs of one boundary layer
    (phi, the tanh run of claim 9 included) and of one plant (the full vehicle, or the
    kinematic twin, whose metrics are computed here from its columns)."""

    def __init__(self, results_dir: Path, phi: float, plant: str = "vehicle"):
        self.dir, self.phi, self.plant = Path(results_dir), phi, plant
        self.speed, self.eps = SPEED, EPS
        self.runs = {}
        for paper, ours in _PAPER_TO_VEHICLE.items():
            runs = _read_runs(self.dir, ours)
            phis = runs["controller.phi"].to_numpy(dtype=float)
            if paper == "paper_sign_vs_tanh":
                keep = (phis == 0.0) | np.isclose(phis, phi)
            elif "controller.sliding" in runs.columns:
                keep = ~runs["controller.sliding"].astype(bool).to_numpy() | np.isclose(phis, phi)
            else:
                keep = np.ones(len(runs), dtype=bool)
            runs = runs[keep].copy()
            if plant == "kinematic":
                runs = self._kinematic_metrics(ours, runs)
            self.runs[paper] = runs

    def _kinematic_metrics(self, campaign: str, runs: pd.DataFrame) -> pd.DataFrame:
        rows = []
        for _, run in runs.iterrows():
            if run.status == "completed":
                settings = journal_settings(self.dir / campaign, run.run_id)
                settings.t_change = 20.0 if settings.t_change is None else settings.t_change
                settings.tau_max = TAU_MAX if settings.tau_max is None else settings.tau_max
                run = run.copy()
                for key, value in compute_metrics(as_kinematic(_series(self.dir, campaign, run.run_id)),
                                                  settings).items():
                    run[key] = value
            rows.append(run)
        return pd.DataFrame(rows)

    def run(self, campaign: str, **where) -> pd.Series:
        """The one completed run of campaign with the given values (comp__param=value), as Results.run."""
        if campaign == "paper_sign_vs_tanh" and where.get("controller__phi") == 0.2:
            where = {**where, "controller__phi": self.phi}   # claim 9's tanh run: this boundary layer
        return one_completed(self.runs[campaign], where, self.dir / _PAPER_TO_VEHICLE[campaign] / "runs.parquet")

    def series(self, campaign: str, run: pd.Series) -> pd.DataFrame:
        df = _series(self.dir, _PAPER_TO_VEHICLE[campaign], run.run_id)
        return as_kinematic(df) if self.plant == "kinematic" else df


# ----------------------------------------------------------------------------- the envelope

def envelope_table(results_dir: Path) -> pd.DataFrame:
    """One row per envelope run: V, wind kind and magnitude |W_o|, tuning and
    the metrics; `holds` and `cause` (why the vehicle does not track, or what limits it)."""
    runs = _read_runs(results_dir, "vehicle_envelope").copy()
    runs["V"] = runs["reference.V"].astype(float)
    runs["W"] = np.hypot(runs["wind.w0_x"], runs["wind.w0_y"]).round(2)
    runs["kind"] = np.where(runs["wind.a_x"] > 0, "varying", np.where(runs["wind.sigma_u"] > 0, "Dryden", "static"))
    runs["tuning"] = np.where(np.isclose(runs["controller.phi"], PHI["paper"]), "paper", "tuned")
    done = runs.status == "completed"
    runs["holds"] = done & (runs.rms_pos_error_ss < HOLDS)
    runs["twin_holds"] = done & (runs.kinematic_rms_pos_error_ss < HOLDS)
    runs["rplane"] = done & (runs.rms_rplane_diff < RPLANE_RMS) & (runs.rms_airspeed_error_ss < AIRSPEED_RMS) \
        & (runs.rms_lateral_airspeed_ss < LATERAL_RMS)
    runs["cause"] = [limits_cause(r) for _, r in runs.iterrows()]
    return runs


def limits_cause(r: pd.Series) -> str:
    """Why a run does not track, or the limits active in more than ACTIVE of it (needs holds, twin_holds)."""
    if r.status != "completed":
        return f"{r.status}: {r.get('message', '')}".strip(": ")
    limits = [(r.tilt_limited_fraction, "tilt limit"), (r.rotor_limited_fraction, "rotor limits"),
              (max(r.yaw_cut_fraction, r.saturation_fraction), "yaw torque")]
    named = [f"{name} {frac:.0%}" for frac, name in sorted(limits, reverse=True) if frac > ACTIVE]
    if named:
        return ", ".join(named)
    if not r.holds:
        return "none active; " + ("the kinematic twin fails too" if not r.twin_holds else "attitude lag")
    return ""


def _envelope_rows(env: pd.DataFrame, tuning: str) -> list[list[str]]:
    part = env[env.tuning == tuning].sort_values(["kind", "V", "W"])
    rows = []
    for _, r in part.iterrows():
        rows.append([r.kind, f"{r.V:g}", f"{r.W:.1f}", f"{r.W / r.V:.0%}", f"{r.rms_pos_error_ss:.3f}",
                     f"{r.kinematic_rms_pos_error_ss:.3f}", f"{r.rms_rplane_diff:.3f}", f"{r.max_rplane_diff:.2f}",
                     f"{math.degrees(r.max_tilt):.0f}", f"{r.rotor_limited_fraction:.1%}",
                     f"{math.degrees(r.max_sideslip):.0f} / {math.degrees(r.rms_sideslip_ss):.1f}",
                     f"{r.rms_airspeed_error_ss:.3f}", "yes" if r.holds else "no", r.cause])
    return rows


_ENVELOPE_HEADER = ["wind", "V [m/s]", "|W| [m/s]", "|W|/V", "RMS error [m]", "twin RMS error [m]",
                    "RMS diff to twin [m]", "max diff [m]", "max tilt [deg]", "rotors limited",
                    "side-slip max / RMS [deg]", "RMS airspeed error [m/s]", "tracks", "limits active (> 5 %)"]


def envelope_figure(env: pd.DataFrame) -> Figure:
    """RMS tracking error over V x |W|, per wind kind (columns) and tuning (rows), with the
    limit that is active most; hatched: beyond HOLDS."""
    fig = Figure(figsize=(13, 7), layout="constrained")
    ax = fig.subplots(2, 3, squeeze=False)
    for i, tuning in enumerate(("paper", "tuned")):
        for j, kind in enumerate(("static", "varying", "Dryden")):
            part = env[(env.tuning == tuning) & (env.kind == kind)]
            grid = part.pivot_table(index="W", columns="V", values="rms_pos_error_ss")
            a = ax[i, j]
            if grid.empty:  # no run of this kind and tuning completed (or none was asked for)
                a.set_axis_off()
                a.text(0.5, 0.5, f"{tuning}, {kind}: no completed runs", ha="center", va="center",
                       transform=a.transAxes)
                continue
            im = a.imshow(np.log10(grid.to_numpy()), origin="lower", aspect="auto", cmap="viridis",
                          vmin=-3, vmax=1)
            a.set_xticks(range(len(grid.columns)), [f"{v:g}" for v in grid.columns])
            a.set_yticks(range(len(grid.index)), [f"{w:.1f}" for w in grid.index])
            for (wi, w), (vi, v) in ((a_, b_) for a_ in enumerate(grid.index) for b_ in enumerate(grid.columns)):
                row = part[(part.W == w) & (part.V == v)].iloc[0]
                short = row.cause.split(",")[0].rsplit(" ", 1)[0] if row.cause else ""
                a.text(vi, wi, f"{row.rms_pos_error_ss:.2f} m\n{short}", ha="center", va="center", fontsize=7,
                       color="w" if row.rms_pos_error_ss < 1 else "k")
            a.set(xlabel="V [m/s]", ylabel="|W_o| [m/s]",
                  title=f"{kind} wind, phi = {PHI[tuning]:g} m ({tuning})")
            fig.colorbar(im, ax=a, label="log10 RMS error [m]")
    fig.suptitle("Full vehicle, envelope: RMS tracking error after 10 s, and the limit most active")
    return fig


# ----------------------------------------------------------------------------- the paper's scenarios

def overlay_figure(df: pd.DataFrame, title: str) -> Figure:
    """One run of both loops: the plane, the tracking errors and the difference, heading,
    tilt and side-slip."""
    k = as_kinematic(df)
    fig = Figure(figsize=(16, 6.4), layout="constrained")
    ax = fig.subplots(2, 3, squeeze=False)
    for a in ax.flat:
        a.grid(alpha=0.3)
    ax[0, 0].plot(df["reference.x_d"], df["reference.y_d"], "k--", lw=1, label="reference")
    ax[0, 0].plot(k["plant.x"], k["plant.y"], label="kinematic twin")
    ax[0, 0].plot(df["plant.x"], df["plant.y"], label="full vehicle")
    ax[0, 0].set(xlabel="x [m]", ylabel="y [m]", title="plane (y stretched)")
    ax[0, 1].plot(k.time, position_error(k), label="kinematic twin")
    ax[0, 1].plot(df.time, position_error(df), label="full vehicle")
    ax[0, 1].plot(df.time, np.hypot(df["plant.x"] - k["plant.x"], df["plant.y"] - k["plant.y"]), "k:",
                  label="vehicle - twin")
    ax[0, 1].set(xlabel="time [s]", ylabel="[m]", title="tracking errors and their difference")
    ax[0, 2].plot(k.time, k["plant.psi"], label="kinematic twin")
    ax[0, 2].plot(df.time, df["plant.psi"], label="full vehicle")
    ax[0, 2].plot(df.time, df["controller.psi_d"], "k:", lw=1, label="psi_d (vehicle)")
    ax[0, 2].set(xlabel="time [s]", ylabel="[rad]", title="heading")
    tilt = np.degrees(np.arccos(np.cos(df["plant.phi"]) * np.cos(df["plant.theta"])))
    ax[1, 0].plot(df.time, tilt, label="tilt")
    ax[1, 0].plot(df.time, np.degrees(df["plant.phi"]), lw=0.8, label="roll")
    ax[1, 0].axhline(TILT_MAX, color="tab:red", ls=":", lw=1)
    ax[1, 0].set(xlabel="time [s]", ylabel="[deg]", title=f"tilt, limit {TILT_MAX:g} deg dotted")
    beta = np.degrees(sideslip(df["plant.va_x"].to_numpy(), df["plant.va_y"].to_numpy(), df["plant.psi"].to_numpy()))
    ax[1, 1].plot(df.time, beta)
    ax[1, 1].set(xlabel="time [s]", ylabel="[deg]", title="side-slip beta (0 in the R-plane model)")
    ax[1, 2].plot(df.time, df["controller.v_q"], label="v_q")
    ax[1, 2].plot(df.time, df["plant.v_a"], label="v_a (along the heading)")
    ax[1, 2].plot(df.time, 10 * df["autopilot.saturated"], color="0.6", lw=0.6, label="saturated (x10)")
    ax[1, 2].set(xlabel="time [s]", ylabel="[m/s]", title="airspeed")
    for a in ax.flat:
        if a.get_legend_handles_labels()[0]:
            legend_outside(a)
    fig.suptitle(title)
    return fig


# ----------------------------------------------------------------------------- claims

@dataclass
class VehicleStudy:
    claims: dict[tuple[str, str], list]   # (plant, tuning) -> the reproduction's Claims 1 to 10
    envelope: pd.DataFrame
    blocks: list[Block]

    def verdict(self, number: int, tuning: str) -> str:
        """The full vehicle's verdict of one claim with one tuning, or "-" when it is not measured."""
        found = [c for c in self.claims[("vehicle", tuning)] if c.number == number]
        return found[0].verdict_text if found else "-"


def _envelope_claim(kit: ClaimKit, env: pd.DataFrame, tuning: str, plant: str) -> Claim:
    """Claim 8 on the envelope's line: tracking holds up to 40 % of V (every wind kind)."""
    part = env[env.tuning == tuning].copy()
    part["frac"] = (part.W / part.V).round(2)   # 3.61 / 9 is 40 %
    holds = part.holds if plant == "vehicle" else part.twin_holds
    err = part.rms_pos_error_ss if plant == "vehicle" else part.kinematic_rms_pos_error_ss
    err = err.where(part.status == "completed", np.inf)
    within = part.frac <= PAPER_RANGE + 1e-9
    failing = part.frac[~holds]
    below = part.frac[part.frac < failing.min()] if len(failing) else part.frac
    up_to = f"holds up to {below.max():.0%} of V" if len(below) else f"fails from {failing.min():.0%} of V on"
    return Claim(8, "5", "Tracking holds under static/varying wind up to 40 % of the vehicle's speed.",
                 [Check(f"envelope line, {int(within.sum())} runs with |W| <= 40 % of V (V = 3, 6, 9 m/s; static, "
                       "varying, Dryden wind): worst RMS error [m]", "t >= 10 s", float(err[within].max()),
                       "tracking_holds")],
                 "holds: RMS position error after the transient below the threshold in every run with "
                 "|W| <= 40 % of V", notes=f"{up_to}; {int((~holds).sum())} of {len(part)} runs fail")


def _rplane_claim(env: pd.DataFrame, tuning: str, line: pd.Series, sinus: pd.Series) -> Claim:
    """Claim 10, the paper's section 2 premise, on the envelope's points inside the paper's wind range
    (|W| <= 40 % of V), side-slip included; the paper's two scenarios (wind at 53-60 % of V) said beside."""
    part = env[(env.tuning == tuning) & ((env.W / env.V).round(2) <= PAPER_RANGE)]
    done = part.status == "completed"

    def worst(column: str) -> float:
        return float(part[column].where(done, np.inf).max()) if len(part) else math.nan

    tests = [Check(f"{len(part)} envelope points with |W| <= 40 % of V: worst RMS plane-position difference to "
                  "the kinematic twin [m]", "t >= 10 s", worst("rms_rplane_diff"), "rplane_rms"),
             Check("worst RMS airspeed error v_q - v_a [m/s]", "t >= 10 s", worst("rms_airspeed_error_ss"),
                  "airspeed_rms"),
             Check("worst RMS lateral airspeed (side-slip) [m/s]", "t >= 10 s", worst("rms_lateral_airspeed_ss"),
                  "lateral_airspeed_rms")]
    outside = env[(env.tuning == tuning) & ~env.rplane]
    where = ", ".join(sorted({f"V = {r.V:g}, |W| = {r.W:.1f} ({r.kind})" for _, r in outside.iterrows()})[:6])
    notes = (f"the paper's line and sinusoid at V = 6 m/s, wind 53-60 % of V, t >= 5 s (not judged: outside the "
             f"range): RMS difference to the twin {line.rms_rplane_diff:.3f}, {sinus.rms_rplane_diff:.3f} m; RMS "
             f"airspeed error {line.rms_airspeed_error_ss:.3f}, {sinus.rms_airspeed_error_ss:.3f} m/s; RMS lateral "
             f"airspeed {line.rms_lateral_airspeed_ss:.3f}, {sinus.rms_lateral_airspeed_ss:.3f} m/s; altitude within "
             f"{max(line.max_altitude_deviation, sinus.max_altitude_deviation):.3f} m. Whole envelope: holds at "
             f"{int(env[env.tuning == tuning].rplane.sum())} of {int((env.tuning == tuning).sum())} points"
             + (f"; fails at {where}" if where else ""))
    return Claim(10, "2", "The R-plane assumption holds: attitude and altitude are fast enough for the vehicle "
                 "to fly at the commanded airspeed along its heading (the kinematic model).", tests,
                 "holds inside the paper's wind range: near the kinematic twin, at the commanded airspeed, without "
                 "side-slip", notes=notes)


def _claims(kit: ClaimKit, results_dir: Path, env: pd.DataFrame) -> dict[tuple[str, str], list]:
    out = {}
    for tuning, phi in PHI.items():
        for plant in PLANTS:
            r = TwinResults(results_dir, phi, plant)
            items = kit.straight_line(r) + kit.sinusoid(r) + [_envelope_claim(kit, env, tuning, plant),
                                                              kit.chattering(r), kit.sliding_surface(r)]
            if plant == "vehicle":
                v = TwinResults(results_dir, phi, "vehicle")
                line = v.run("paper_straight_line", controller__adaptive=True)
                sinus = v.run("paper_sinusoid", wind__a_x=1.0, controller__sliding=True)
                items.append(_rplane_claim(env, tuning, line, sinus))
            out[(plant, tuning)] = items
    return out


def _trim_rows(results_dir: Path) -> list[list[str]]:
    runs = _read_runs(results_dir, "vehicle_trim").sort_values("plant.v_a0")
    rows = []
    for _, r in runs.iterrows():
        if r.status != "completed":
            rows.append([f"{r['plant.v_a0']:g}", "-", "-", "-", str(r.status)])
            continue
        first = _series(results_dir, "vehicle_trim", r.run_id).iloc[0]
        tilt = math.degrees(math.acos(math.cos(first["plant.phi"]) * math.cos(first["plant.theta"])))
        om = [first[f"plant.omega_{i}"] for i in range(1, 5)]
        rows.append([f"{r['plant.v_a0']:g}", f"{tilt:.1f}", f"{min(om):.0f} - {max(om):.0f}",
                     "inside" if tilt < TILT_MAX else "beyond the tilt limit", ""])
    return rows


def vehicle_section(results_dir: Path, kit: ClaimKit) -> VehicleStudy | None:
    """The report's full-vehicle section, or None when no vehicle campaign has results."""
    results_dir = Path(results_dir)
    if not any((results_dir / c / "runs.parquet").exists() for c in VEHICLE_CAMPAIGNS):
        return None
    env = envelope_table(results_dir)
    claims = _claims(kit, results_dir, env)
    blocks: list[Block] = [
        Heading(2, "The full vehicle: does the R-plane assumption hold?"),
        Para("The paper's controller, unchanged, flying the rigid-body Hummingbird (`quadrotor`) through the "
             "`autopilot` (docs/vehicle.md), next to its kinematic twin: the same controller settings (I_z = "
             f"7.03e-3 kg m^2, tau_max = {TAU_MAX} N m, eps = {EPS} s, in both controllers and the kinematic plant) "
             "and the same wind sample for sample, in one co-simulation "
             "(`experiments/systems/windquad_6dof_twin.toml`). The kinematic reproduction above flies the paper's "
             "V = 12 m/s with its own heading settings (I_z = 1, tau_max = 50, eps = 0.25): the twin isolates what "
             "the vehicle changes from what the heading settings change. Campaigns: "
             + ", ".join(f"`{c}`" for c in VEHICLE_CAMPAIGNS) + "."),
        Heading(3, "Trim: the tilt a level flight needs"),
        Para("Parasitic and rotor drag grow with the square of the airspeed; at 15 m/s they are of the order of "
             "the weight. The paper's V = 12 m/s with its wind after the change (-3, 2) m/s is an airspeed of "
             f"15.1 m/s, beyond the {TILT_MAX:g} deg tilt limit even in steady flight: the paper's scenarios are "
             f"flown at V = {SPEED:g} m/s, where the largest airspeed is 9.2 m/s (about 28 deg)."),
        Table(["airspeed [m/s]", "trim tilt [deg]", "rotor speeds [rad/s]", "envelope", "status"],
              _trim_rows(results_dir), [True, True, True, False, False]),
    ]
    blocks += _claims_blocks(claims)
    blocks += _scenario_blocks(results_dir)
    blocks += _envelope_blocks(env)
    return VehicleStudy(claims, env, blocks)


def _claims_blocks(claims: dict[tuple[str, str], list]) -> list[Block]:
    numbers = [c.number for c in claims[("vehicle", "paper")]]
    rows = []
    for n in numbers:
        cells = [str(n), next(c.claim for c in claims[("vehicle", "paper")] if c.number == n)]
        for tuning in PHI:
            for plant in PLANTS:
                found = [c for c in claims[(plant, tuning)] if c.number == n]
                cells.append(f"{found[0].verdict}: {found[0].measured}" if found else "-")
        rows.append(cells)
    reasons = [f"claim {c.number}: {c.reason}" for c in claims[("vehicle", "paper")]]
    return [
        Heading(3, f"The claims at V = {SPEED:g} m/s: full vehicle and kinematic twin, two tunings"),
        Para("The paper's outer loop has the gain K_p + K_s / phi near the reference: 11 1/s with its boundary "
             "layer phi = 0.2 m, faster than a rigid body behind an attitude loop (and a tilt limit) can follow; "
             "the vehicle tuning widens the boundary layer to phi = 1 m (3 1/s) and keeps K_s = 2 m/s >= a, the "
             "sliding condition. Claims 1 to 4 use no sliding term and are the same runs in both tunings; claim 8 "
             "is measured on the envelope below; claim 10 is the paper's section 2 premise."),
        Table(["#", "claim", "vehicle, phi = 0.2 m (paper)", "twin, phi = 0.2 m", "vehicle, phi = 1 m (tuned)",
               "twin, phi = 1 m"], rows, [True, False, False, False, False, False]),
        Para("Thresholds: " + "; ".join(reasons) + "."),
    ]


def _scenario_blocks(results_dir: Path) -> list[Block]:
    blocks: list[Block] = [Heading(3, "The paper's line and sinusoid on both plants")]
    line = TwinResults(results_dir, PHI["paper"])
    picks = [("vehicle_line", line.run("paper_straight_line", controller__adaptive=True),
              "Straight line, adaptive (figs. 5-8), V = 6 m/s")]
    for tuning, phi in PHI.items():
        r = TwinResults(results_dir, phi)
        picks.append(("vehicle_sinusoid", r.run("paper_sinusoid", wind__a_x=1.0, controller__sliding=True),
                      f"Sinusoid, adaptive + sliding (figs. 10-12), V = 6 m/s, phi = {phi:g} m ({tuning})"))
    for i, (campaign, run, title) in enumerate(picks):
        fig = overlay_figure(_series(results_dir, campaign, run.run_id), title)
        blocks += [Para(f"{title}: RMS difference to the twin {run.rms_rplane_diff:.3f} m (max "
                        f"{run.max_rplane_diff:.2f} m), tilt up to {math.degrees(run.max_tilt):.0f} deg, autopilot "
                        f"tilt-limited {run.tilt_limited_fraction:.1%} and rotor-limited "
                        f"{run.rotor_limited_fraction:.1%} of the time, side-slip up to "
                        f"{math.degrees(run.max_sideslip):.0f} deg (RMS {math.degrees(run.rms_sideslip_ss):.1f} deg "
                        f"after 5 s), altitude within {run.max_altitude_deviation:.3f} m."),
                   Image(figure_png(fig), f"vehicle_overlay_{i}.png", title)]
    blocks.append(Para("The side-slip peaks at the wind change (t = 20 s): the ground velocity of a body with mass "
                       "is continuous, so a step in the wind steps the air-relative velocity, here by about 42 deg "
                       "off the heading, at once; the autopilot's no-side-slip loop removes it in about 0.4 s "
                       "(tilt-limited while it does). The R-plane model has beta = 0 by construction; its ground "
                       "velocity jumps instead. docs/vehicle.md section 5."))
    return blocks


def _envelope_blocks(env: pd.DataFrame) -> list[Block]:
    blocks: list[Block] = [
        Heading(3, "The envelope: forward speed x wind magnitude x wind kind"),
        Para(f"The line along +x for 20 s in a sustained wind from the direction of the paper's second one, "
             "(-3, 2) m/s (a headwind with a crosswind part), scaled by k = 0.5, 1, 1.5 (|W_o| = 1.8, 3.6, 5.4 m/s), "
             "alone (static), with the paper's time-varying part a = k (1, 1) m/s (varying), or with Dryden "
             f"turbulence sigma = k m/s. Tracks: RMS error after 10 s (the adaptation) below {HOLDS} m. The limits "
             f"active in more than {ACTIVE:.0%} of the "
             "run are named: the tilt limit, a rotor command outside [0, omega_max], the yaw torque (tau_psi at "
             "tau_max, or cut by the mixer)."),
        Image(figure_png(envelope_figure(env)), "vehicle_envelope.png", "envelope"),
    ]
    for tuning in PHI:
        part = env[env.tuning == tuning]
        blocks += [Heading(4, f"phi = {PHI[tuning]:g} m ({tuning}): tracks at {int(part.holds.sum())} of "
                              f"{len(part)} points (the kinematic twin at {int(part.twin_holds.sum())})"),
                   Table(_ENVELOPE_HEADER, _envelope_rows(env, tuning),
                         [False] + [True] * 11 + [False, False],
                         ["" if h else "failed" for h in part.sort_values(["kind", "V", "W"]).holds])]
    return blocks
