"""An independent monolithic reference of the windquad closed loop: Python and
numpy only, no FMU, no master.

The same equations as the four FMUs (docs/model.md sections 1-4), written once more
as one ODE and integrated to a tolerance far below any co-simulation error:

- plant (section 1): x' = v_a cos psi + w_x, y' = v_a sin psi + w_y, psi' = r,
  r' = sat(tau_psi, tau_max)/I_z; v_a = sat(v_q, v_max), or v_a' = (sat(v_q, v_max) - v_a)/T_v
  when T_v > 0;
- wind (section 2), deterministic part only: static W_o switching from w0 to w1
  at t_change, the sinusoid Delta_W, the 1-cosine gust on [t_g, t_g + d_g];
  turbulence (sigma_u or sigma_v > 0) is refused: it is a random sequence of the
  FMU's own generator, not something a reference can reproduce;
- reference (section 3): line, sinusoid, circle, figure-eight, the closed forms
  of fmus/models/reference/model.c;
- controller (section 4) in CONTINUOUS time, the law the discrete controller
  FMU samples at h_c:
      S = zeta - zeta_d,  u = -K_p S - W_hat - [sliding] K_s tanh(S/phi) + zeta_d'
      W_hat' = Lambda S   ([adaptive]; frozen at w_hat_*0 otherwise)
      raw = atan2(u_y, u_x), v_q = |u|  ([bidirectional]: raw + pi, -|u| when
                                          |wrap(raw - psi)| > pi/2)
      psi_d = the branch of raw nearest the filter state f (unwrapped heading)
      f' = f_d,  f_d' = omega_f^2 (psi_d - f) - 2 omega_f f_d   (command filter)
      [heading_ff]: psi_d' = f_d, psi_d'' = f_d' (0 unless heading_ddff); else both 0
      e1 = wrap(psi - raw), e2 = r - psi_d', z = eps e2 + tanh(e1)
      tau_psi = sat(I_z (psi_d'' - 2 z / eps^2), tau_max)
  The sign function (phi = 0 with sliding on) is refused: its closed loop is a
  Filippov system with sliding motion, which neither an ODE solver nor a
  comparison at O(h) would treat correctly.

The controller's I_z and tau_max and the plant's are separate parameters (as
in the FMUs); the controller saturates tau_psi with its own tau_max and the
plant again with its own, and the plant saturates v_q at v_max.

Integration: Dormand-Prince 5(4) (study/dopri5.py, rtol = atol = 1e-10; or any
method of scipy's solve_ivp by name, when scipy is installed: an independent check),
restarted at every time-known discontinuity of the right-hand side (t_change,
gust start and end), so that no step straddles a jump. State-dependent
switches (the bidirectional flip, e1 crossing +-pi in a turn-around, the
saturations' kinks) are left to the error control, which shrinks the step
across them; they do not occur in the paper's scenarios. When the loop slides
along the bidirectional flip (the heading error held at pi/2: u turns away as
fast as the heading follows, and the flip has no hysteresis, so the discrete
controller's v_q changes sign every few samples) there is no ODE solution, and
the integration fails after MAX_STEPS naming the time where it stalled.

Parameters use the co-simulation's "component.parameter" keys; every default
comes from fmus/models/*/model.toml (the single source the FMUs are built
from). Parameters that only concern the discrete implementation (controller.h_c,
controller.discretisation, plant.h_int, the turbulence's shape parameters and seed) are accepted and
ignored."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any, Mapping

import numpy as np
import pandas as pd

from ..errors import MonolithicError
from ..fmubuild.declaration import load_declaration
from ..master.execution import grid_times
from ..master.system import grid_steps
from ..paths import models_dir
from .dopri5 import IntegrationError, integrate

COMPONENTS = ("plant", "wind", "reference", "controller")
PI = math.pi
TWO_PI = 2.0 * math.pi

# Parameters of the discrete implementation (or of the turbulence, refused when
# on): they have no counterpart in the continuous reference.
IGNORED = frozenset({"controller.h_c", "controller.discretisation", "plant.h_int", "wind.h_turb", "wind.seed",
                     "wind.L_u", "wind.L_v", "wind.V_turb"})

# Columns, in the order the standard recording lists them (and a few more): the signals
# ClosedLoop evaluates, in its order.
COLUMNS = ("plant.x", "plant.y", "plant.psi", "plant.r", "plant.vx", "plant.vy", "plant.v_a",
           "reference.x_d", "reference.y_d", "reference.vx_d", "reference.vy_d", "reference.ax_d", "reference.ay_d",
           "wind.wind_x", "wind.wind_y", "wind.static_x", "wind.static_y",
           "controller.v_q", "controller.tau_psi", "controller.psi_d",
           "controller.w_hat_x", "controller.w_hat_y", "controller.s_x", "controller.s_y")


@lru_cache(maxsize=1)
def default_parameters() -> dict[str, Any]:
    """Every FMU parameter with its start value from fmus/models/<comp>/model.toml."""
    out: dict[str, Any] = {}
    for comp in COMPONENTS:
        decl = load_declaration(models_dir() / comp)
        for var in decl.of_causality("parameter"):
            out[f"{comp}.{var.name}"] = var.start
    return out


def resolve_parameters(parameters: Mapping[str, Any] | None) -> dict[str, Any]:
    """Defaults overlaid with `parameters`; unknown keys and unsupported settings raise."""
    defaults = default_parameters()
    given = dict(parameters or {})
    unknown = sorted(k for k in given if k not in defaults)
    if unknown:
        raise MonolithicError(f"unknown parameters {unknown} (the FMUs' parameters are "
                              f"{', '.join(sorted(defaults))})")
    p = {**defaults, **given}
    for key in ("wind.sigma_u", "wind.sigma_v"):
        if float(p[key]) > 0.0:
            raise MonolithicError(f"{key} = {p[key]}: the monolithic reference has no turbulence (it is a "
                                  "random sequence of the wind FMU's own generator); set it to 0")
    if bool(p["controller.sliding"]) and float(p["controller.phi"]) <= 0.0:
        raise MonolithicError(f"controller.phi = {p['controller.phi']} with sliding on: the continuous reference "
                              "needs the tanh boundary layer (phi > 0); sign(S) makes a Filippov system")
    if int(p["reference.shape"]) not in (0, 1, 2, 3):
        raise MonolithicError(f"reference.shape = {p['reference.shape']}: must be 0, 1, 2 or 3")
    return p


def _wrap(a: float) -> float:
    """to (-pi, pi], the controller's wrap()"""
    return a - TWO_PI * math.ceil((a - PI) / TWO_PI)


def _sat(u: float, limit: float) -> float:
    return max(-limit, min(limit, u))


class ClosedLoop:
    """The closed loop as one ODE. State: x, y, psi, r, v_a, W_hat_x, W_hat_y, f, f_d
    (v_a is a state only when T_v > 0; otherwise it is carried along with zero rate)."""

    N = 9

    def __init__(self, p: Mapping[str, Any]):
        g = lambda k: float(p[k])  # noqa: E731
        # plant
        self.I_z, self.tau_max_p, self.v_max, self.T_v = g("plant.I_z"), g("plant.tau_max"), g("plant.v_max"), \
            g("plant.T_v")
        self.x0 = (g("plant.x0"), g("plant.y0"), g("plant.psi0"), g("plant.r0"), g("plant.v_a0"))
        # wind
        self.w0 = (g("wind.w0_x"), g("wind.w0_y"))
        self.w1 = (g("wind.w1_x"), g("wind.w1_y"))
        self.t_change = g("wind.t_change")
        self.a = (g("wind.a_x"), g("wind.a_y"))
        self.om = (g("wind.om_x"), g("wind.om_y"))
        self.ph = (g("wind.ph_x"), g("wind.ph_y"))
        self.gust = (g("wind.gust_x"), g("wind.gust_y"))
        self.t_g, self.d_g = g("wind.t_g"), g("wind.d_g")
        # reference
        self.shape = int(p["reference.shape"])
        self.rx0, self.ry0 = g("reference.x0"), g("reference.y0")
        self.V, self.chi, self.A, self.Om, self.R = g("reference.V"), g("reference.chi"), g("reference.A"), \
            g("reference.Om"), g("reference.R")
        # controller
        self.Kp = (g("controller.K_p_x"), g("controller.K_p_y"))
        self.Lam = (g("controller.Lambda_x"), g("controller.Lambda_y"))
        self.Ks = (g("controller.K_s_x"), g("controller.K_s_y"))
        self.phi, self.eps, self.omega_f = g("controller.phi"), g("controller.eps"), g("controller.omega_f")
        self.tau_max_c, self.I_z_c = g("controller.tau_max"), g("controller.I_z")
        self.w_hat0 = (g("controller.w_hat_x0"), g("controller.w_hat_y0"))
        self.adaptive, self.sliding = bool(p["controller.adaptive"]), bool(p["controller.sliding"])
        self.heading_ff, self.bidirectional = bool(p["controller.heading_ff"]), bool(p["controller.bidirectional"])
        self.heading_ddff = bool(p.get("controller.heading_ddff", True))  # off: the paper's law, psi_d' only

    # -- the exogenous signals -----------------------------------------------------------
    def breakpoints(self) -> list[float]:
        """Times at which the right-hand side jumps (the static wind) or loses
        smoothness (the gust's ends) by construction."""
        out = [self.t_change]
        if self.gust[0] != 0.0 or self.gust[1] != 0.0:
            out += [self.t_g, self.t_g + self.d_g]
        return out

    def static(self, t: float, after: bool | None = None) -> tuple[float, float]:
        """W_o(t); `after` forces the side of t_change (None: t >= t_change, as the FMU)."""
        return self.w1 if (t >= self.t_change if after is None else after) else self.w0

    def wind(self, t: float, after: bool | None = None) -> tuple[float, float]:
        """W(t) = W_o + Delta_W + gust; `after` as in static()."""
        base = self.static(t, after)
        out = []
        for i in range(2):
            w = base[i] + self.a[i] * math.sin(self.om[i] * t + self.ph[i])
            if self.t_g <= t <= self.t_g + self.d_g:
                w += 0.5 * self.gust[i] * (1.0 - math.cos(TWO_PI * (t - self.t_g) / self.d_g))
            out.append(w)
        return out[0], out[1]

    def reference(self, t: float) -> tuple[float, float, float, float, float, float]:
        """x_d, y_d, vx_d, vy_d, ax_d, ay_d"""
        V = self.V
        px = py = vx = vy = ax = ay = 0.0
        if self.shape == 0:
            vx, vy = V * math.cos(self.chi), V * math.sin(self.chi)
            px, py = vx * t, vy * t
        elif self.shape == 1:
            px, vx = V * t, V
            py = self.A * math.sin(self.Om * t)
            vy = self.A * self.Om * math.cos(self.Om * t)
            ay = -self.A * self.Om ** 2 * math.sin(self.Om * t)
        else:
            w = V / self.R
            s, c = math.sin(w * t), math.cos(w * t)
            if self.shape == 2:
                px, py = self.R * s, self.R * (1.0 - c)
                vx, vy = V * c, V * s
                ax, ay = -V * w * s, V * w * c
            else:
                px, py = self.R * s, 0.5 * self.R * math.sin(2.0 * w * t)
                vx, vy = V * c, V * math.cos(2.0 * w * t)
                ax, ay = -V * w * s, -2.0 * V * w * math.sin(2.0 * w * t)
        return self.rx0 + px, self.ry0 + py, vx, vy, ax, ay

    # -- the controller ---------------------------------------------------------------
    def _raw(self, S0: float, S1: float, wh0: float, wh1: float, vd0: float, vd1: float, psi: float):
        """The outer loop: the raw heading atan2(u) and v_q = |u| (both flipped when flying backwards)."""
        u = []
        for i, (S, wh, vd) in enumerate(((S0, wh0, vd0), (S1, wh1, vd1))):
            ui = -self.Kp[i] * S - wh + vd
            if self.sliding:
                ui -= self.Ks[i] * math.tanh(S / self.phi)
            u.append(ui)
        v_q = math.hypot(u[0], u[1])
        raw = math.atan2(u[1], u[0])
        if self.bidirectional and abs(_wrap(raw - psi)) > PI / 2.0:
            raw = _wrap(raw + PI)
            v_q = -v_q
        return raw, v_q

    def initial_state(self, t0: float) -> np.ndarray:
        x, y, psi, r, va0 = self.x0
        xd, yd, vxd, vyd, _, _ = self.reference(t0)
        raw, v_q = self._raw(x - xd, y - yd, self.w_hat0[0], self.w_hat0[1], vxd, vyd, psi)
        psi_d = raw + TWO_PI * round((psi - raw) / TWO_PI)  # the branch nearest the plant heading
        va = va0 if self.T_v > 0.0 else _sat(v_q, self.v_max)
        return np.array([x, y, psi, r, va, self.w_hat0[0], self.w_hat0[1], psi_d, 0.0])

    def _signals(self, t: float, s, after: bool | None) -> tuple[tuple[float, ...], tuple[float, ...]]:
        """(the state derivative, every signal in COLUMNS' order) at (t, s), s a sequence of floats
        (`after`: the side of t_change, as in wind())."""
        x, y, psi, r, va_state, wh0, wh1, f, fd = s
        xd, yd, vxd, vyd, axd, ayd = self.reference(t)
        wx, wy = self.wind(t, after)
        ox, oy = self.static(t, after)
        S0, S1 = x - xd, y - yd
        raw, v_q = self._raw(S0, S1, wh0, wh1, vxd, vyd, psi)
        psi_d = raw + TWO_PI * round((f - raw) / TWO_PI)  # the branch nearest the filter state
        w = self.omega_f
        fdd = w * w * (psi_d - f) - 2.0 * w * fd
        dpsi_d, ddpsi_d = (fd, fdd if self.heading_ddff else 0.0) if self.heading_ff else (0.0, 0.0)
        e1 = _wrap(psi - raw)
        z = self.eps * (r - dpsi_d) + math.tanh(e1)
        tau = _sat(self.I_z_c * (ddpsi_d - 2.0 * z / (self.eps * self.eps)), self.tau_max_c)
        if self.T_v > 0.0:
            va = va_state
            dva = (_sat(v_q, self.v_max) - va) / self.T_v
        else:
            va, dva = _sat(v_q, self.v_max), 0.0
        c, sn = math.cos(psi), math.sin(psi)
        vx, vy = va * c + wx, va * sn + wy
        dwh = (self.Lam[0] * S0, self.Lam[1] * S1) if self.adaptive else (0.0, 0.0)
        rate = (vx, vy, r, _sat(tau, self.tau_max_p) / self.I_z, dva, dwh[0], dwh[1], fd, fdd)
        return rate, (x, y, psi, r, vx, vy, va, xd, yd, vxd, vyd, axd, ayd, wx, wy, ox, oy, v_q, tau, psi_d,
                      wh0, wh1, S0, S1)

    def rhs(self, t: float, s, after: bool | None = None) -> tuple[float, ...]:
        return self._signals(t, s.tolist() if isinstance(s, np.ndarray) else s, after)[0]


def simulate_reference(parameters: Mapping[str, Any] | None, stop_time: float, times: np.ndarray | None = None,
                       start_time: float = 0.0, method: str = "dopri5", rtol: float = 1e-10,
                       atol: float = 1e-10) -> pd.DataFrame:
    """The closed loop from start_time to stop_time, sampled at `times` (default:
    every 0.01 s), as a DataFrame with a time column and the co-simulation's
    column names ("plant.x", "controller.w_hat_x", ...; see COLUMNS). `method`:
    "dopri5" (this package's own), or a scipy solve_ivp method ("DOP853", "Radau")."""
    p = resolve_parameters(parameters)
    loop = ClosedLoop(p)
    t0, t1 = float(start_time), float(stop_time)
    if not t1 > t0:
        raise MonolithicError(f"stop_time {t1} must be after start_time {t0}")
    if times is None:
        times = t0 + 0.01 * np.arange(int(round((t1 - t0) / 0.01)) + 1)
    times = np.asarray(times, dtype=float)
    if times.ndim != 1 or np.any(np.diff(times) < 0):
        raise MonolithicError("times must be a 1-D non-decreasing array")
    slack = 1e-9 * max(1.0, abs(t1))
    if times.size and (times[0] < t0 - slack or times[-1] > t1 + slack):
        raise MonolithicError(f"times [{times[0]}, {times[-1]}] outside [{t0}, {t1}]")
    times = np.clip(times, t0, t1)

    # Segments between the right-hand side's jumps; a segment [a, b) evaluates
    # the wind with the value that holds on it (the jump belongs to the next one).
    cuts = sorted({b for b in loop.breakpoints() if t0 < b < t1})
    edges = [t0, *cuts, t1]
    state = loop.initial_state(t0)
    states = np.empty((times.size, ClosedLoop.N))
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:])):
        last = k == len(edges) - 2
        mask = (times >= a) & ((times <= b) if last else (times < b))
        # the right-hand side as it holds on the open segment (a, b): at an edge
        # where the static wind jumps the solver sees the segment's own side
        after = 0.5 * (a + b) >= loop.t_change
        segment, state = _integrate(loop.rhs, a, b, state, times[mask], method, rtol, atol, (after,))
        states[mask] = segment

    values = np.array([loop._signals(t, s, None)[1] for t, s in zip(times.tolist(), states.tolist())])
    values = values.reshape(len(times), len(COLUMNS))
    return pd.DataFrame({"time": times, **{name: values[:, i] for i, name in enumerate(COLUMNS)}})


def _integrate(f, a: float, b: float, state: np.ndarray, times: np.ndarray, method: str, rtol: float, atol: float,
               args: tuple) -> tuple[np.ndarray, np.ndarray]:
    """The states at `times` (inside [a, b]) and at b."""
    if method == "dopri5":
        try:
            at, end, _ = integrate(f, a, b, state, times, rtol=rtol, atol=atol, args=args)
        except IntegrationError as exc:
            raise MonolithicError(f"the reference's integration failed on [{a}, {b}]: {exc}") from None
        return at, end
    try:
        from scipy.integrate import solve_ivp
    except ImportError:
        raise MonolithicError(f"method {method!r} is scipy's solve_ivp, and scipy is not installed "
                              "(make extra-tune installs it); the built-in method is 'dopri5'") from None
    sol = solve_ivp(f, (a, b), state, args=args, method=method, rtol=rtol, atol=atol, dense_output=True)
    if not sol.success:
        raise MonolithicError(f"solve_ivp failed on [{a}, {b}]: {sol.message}")
    at = sol.sol(times).T if times.size else np.empty((0, state.size))
    at[times == b] = sol.y[:, -1]  # exact end values where a requested time is the segment's end
    at[times == a] = state
    return at, sol.y[:, -1].copy()


def spec_parameters(spec) -> dict[str, Any]:
    """The "component.parameter" values a SystemSpec sets (FMU defaults fill the rest)."""
    out: dict[str, Any] = {}
    for name, comp in spec.components.items():
        for key, value in comp.parameters.items():
            out[f"{name}.{key}"] = value
    return out


def recording_times(spec) -> np.ndarray:
    """The times the co-simulation's Recorder writes rows at: every
    record.interval on the master's step grid, from the start to the last full
    interval before the stop time (the same floating-point values: the decimal
    grid of master.observers.grid_times)."""
    m = spec.master
    h = float(m.step)
    every = grid_steps(spec.output_interval, h)
    total = grid_steps(m.stop_time - m.start_time, h)
    if every is None or total is None:
        raise MonolithicError(f"record.interval {spec.output_interval} and stop time {m.stop_time} must be "
                              f"multiples of master.step {h}")
    return grid_times(float(m.start_time), h, np.arange(total // every + 1) * every)


def reference_for_spec(spec, **kwargs) -> pd.DataFrame:
    """The monolithic reference of a SystemSpec (its components' parameters over
    the FMU defaults) on the spec's recording grid. The spec must use the
    standard four components with this project's FMUs (a swapped-in
    controller_pid, say, is refused)."""
    missing = [c for c in COMPONENTS if c not in spec.components]
    extra = [c for c in spec.components if c not in COMPONENTS]
    if missing or extra:
        raise MonolithicError(f"the reference models the standard windquad system; the spec has components "
                              f"{sorted(spec.components)} (missing {missing}, extra {extra})")
    swapped = [f"{c} = {spec.components[c].fmu.name}" for c in COMPONENTS if spec.components[c].fmu.stem != c]
    if swapped:
        raise MonolithicError(f"the reference models this project's FMUs (fmus/models/{{plant,wind,reference,"
                              f"controller}}); the spec swaps in {', '.join(swapped)}")
    return simulate_reference(spec_parameters(spec), float(spec.master.stop_time), recording_times(spec),
                              start_time=float(spec.master.start_time), **kwargs)
