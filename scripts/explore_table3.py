#!/usr/bin/env python3
"""Study for issue 4: which physical mechanism can give the paper's Table 3 overshoot trend?

Paper (Table 3, 1-DOF, Ki 0.3): Kp 7.5 no set-point overshoot (43 s / 72 s), Kp 15 3.4 K (48 s / 207 s), 2-DOF Kp 10
none; target here: Kp 15 within 2.4-4.4 K while Kp 7.5 < 0.3 K and 2-DOF < 0.1 K, with >= 14 of the 17 figures
inside the issue's tolerances (counted by :func:`within`, the rule of docs/controller.md), one protocol for all cases.

Two parts:

1. ``linear``: the plant linearised at its no-load steady state (finite differences of ``model.plant.rates``,
   states T_E, T_C, diode, mount), discretised with a zero-order hold at the controller period, closed with the
   discrete PI of ``control.pi`` (u = Kp e + I, I += Ki e Ts). Reports per Kp the local plant gain, the phase margin
   and crossover of the loop, the damping of the oscillatory closed-loop mode, the linear step overshoot (%) and
   the 0.5 W / 18 s pulse peak, for the shipped plant and for extra lags (diode lag, actuator delay).
2. ``closed``: the real closed-loop core (``control.table3.run_case`` with the calibrated plant; plant parameters
   overridden in memory only, ``config/plant.yaml`` untouched) for each configuration of a family: the 17-figure
   count and the three set-point overshoots. Families: ``protocol`` (step size / direction x anti-windup),
   ``sensor_lag`` (``sensor.mount_time_constant_s``), ``delay`` (a transport delay of the current: computation /
   DDS update), ``slew`` (drive amplitude slew-rate limit, invisible to the anti-windup), ``drive_lag`` (first-order
   amplitude-envelope lag of the drive), ``combo`` (lag + anti-windup + step combinations).

Usage: ``PYTHONPATH=. nice -n 10 python scripts/explore_table3.py [linear] [closed [FAMILY ...]]``
(default: everything, about 6 min on one core; a family of 12 configurations takes about 1 min).

Result (docs/controller.md, "Mechanism study"): no configuration meets the target. Lags erode the Kp 15 phase margin
first (shipped 42 / 28 deg for Kp 7.5 / 15 at 141 K) but also make the small-signal disturbance responses ring; in
parallel form every integrator behaviour gives Kp 7.5 the larger wind-up overshoot; only a Kp-scaled integral limit
(standard form u = Kp (e + S), S <= S_max) gives the paper's trend, at most about 1.9 K at Kp 15 with Kp 7.5 < 0.3 K
(best: S_max 3.25 K, 16 of 17, overshoots 0.22 / 1.68 / 0.00 K).
"""

from __future__ import annotations

import argparse
import contextlib
import math
import sys
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import scipy.linalg as sla

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cryocooler_ros.control.params import load_controller_params  # noqa: E402
from cryocooler_ros.control.pi import PIController  # noqa: E402
from cryocooler_ros.control.table3 import (  # noqa: E402
    CASES,
    METRICS,
    PAPER_TABLE3,
    Table3Setup,
    _holding_current_a,
    run_case,
)
from cryocooler_ros.model import cycle  # noqa: E402
from cryocooler_ros.model.params import PlantParams  # noqa: E402
from cryocooler_ros.model.plant import Plant, rates  # noqa: E402
from cryocooler_ros.model.steady_state import current_for_cold_tip, steady_operating_point  # noqa: E402

PULSE_W, PULSE_S = 0.5, 18.0


# -- tolerance rule (issue 4 / docs/controller.md) ----------------------------------------------------------------
def within(case: str, response: str, metric: str, paper: float | None, model: float | None) -> bool | None:
    """Is one figure inside its tolerance? None where the paper gives none."""
    if paper is None:
        return None
    if model is None or not math.isfinite(model):
        return False
    if metric == "overshoot_k":
        return {"1dof_kp7.5": model < 0.3, "1dof_kp15": abs(model - 3.4) <= 1.0, "2dof_kp10": model < 0.1}[case]
    if metric == "peak_k":
        return 0.3 <= model <= 1.0 if case == "2dof_kp10" else abs(model - paper) <= 0.2
    return abs(model - paper) <= 0.4 * paper


# -- linear analysis ------------------------------------------------------------------------------------------------
def linearise(pp: PlantParams, cold_tip_k: float) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """``(I_hold, A, B_current, B_load)`` of the plant at the no-load steady state holding ``cold_tip_k``."""
    g = cycle.geometry(pp)
    i_hold = current_for_cold_tip(pp, cold_tip_k)
    op = steady_operating_point(pp, i_hold)
    x0 = np.array([op.cold_tip_k, op.hot_tip_k, op.cold_tip_k, op.cold_tip_k])

    def f(x: np.ndarray, i: float, q: float) -> np.ndarray:
        return np.array(rates(pp, g, tuple(x), i, q))

    a = np.zeros((4, 4))
    for j in range(4):
        dx = np.zeros(4)
        dx[j] = 1e-4
        a[:, j] = (f(x0 + dx, i_hold, 0.0) - f(x0 - dx, i_hold, 0.0)) / 2e-4
    b = ((f(x0, i_hold + 1e-5, 0.0) - f(x0, i_hold - 1e-5, 0.0)) / 2e-5).reshape(4, 1)
    bq = ((f(x0, i_hold, 1e-4) - f(x0, i_hold, 0.0)) / 1e-4).reshape(4, 1)
    return i_hold, a, b, bq


def _zoh(a: np.ndarray, b: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    n = a.shape[0]
    m = np.zeros((n + 1, n + 1))
    m[:n, :n], m[:n, n:] = a * ts, b * ts
    e = sla.expm(m)
    return e[:n, :n], e[:n, n:]


def linear_loop(pp: PlantParams, cold_tip_k: float, kp: float, *, ki: float = 0.3, scale_a: float = 0.075,
                ts: float = 1.2, delay: int = 0) -> dict[str, float]:
    """Phase margin, crossover, oscillatory-mode damping, linear step overshoot and pulse peak of the 1-DOF loop.

    ``delay``: whole samples of transport delay between the PI and the drive.
    """
    _, a, b, bq = linearise(pp, cold_tip_k)
    ad, bd = _zoh(a, b, ts)
    _, bqd = _zoh(a, bq, ts)
    c = np.array([[0.0, 0.0, 1.0, 0.0]])
    kpa, kia = kp * scale_a, ki * scale_a
    gain = float(-(c @ np.linalg.solve(a, b))[0, 0])
    # frequency response of L(z) = C(z) P(z) z^-delay (sign: warmer -> more current -> colder, so -P is used)
    w = np.logspace(-3, math.log10(math.pi / ts * 0.999), 4000)
    z = np.exp(1j * w * ts)
    pz = np.array([-(c @ np.linalg.solve(zz * np.eye(4) - ad, bd))[0, 0] for zz in z])
    cz = kpa + kia * ts / (z - 1.0)
    loop = cz * pz * z ** (-delay)
    mag = np.abs(loop)
    k = np.flatnonzero((mag[:-1] >= 1.0) & (mag[1:] < 1.0))
    wc = float(w[k[-1]]) if k.size else math.nan
    pm = float(180.0 + np.degrees(np.angle(loop[k[-1]]))) if k.size else math.nan
    pm = pm - 360.0 if pm > 180.0 else pm  # phase beyond -180 deg wraps: negative margin, unstable
    # closed loop in state space: x (4), integral, delay line (delay samples of current)
    n = 4 + 1 + delay
    acl = np.zeros((n, n))
    bcl = np.zeros(n)
    bqc = np.zeros(n)
    # u_k = kpa (y_k - r) + I_k ; applied current = u_{k-delay}
    applied_col = 4 if delay == 0 else 5 + delay - 1
    if delay == 0:
        acl[:4, :4] = ad + bd @ (kpa * c)
        acl[:4, 4] = bd[:, 0]
        bcl[:4] = -kpa * bd[:, 0]
    else:
        acl[:4, :4] = ad
        acl[:4, applied_col] = bd[:, 0]
        acl[5, :4] = kpa * c[0]
        acl[5, 4] = 1.0
        bcl[5] = -kpa
        for j in range(6, 5 + delay):
            acl[j, j - 1] = 1.0
    acl[4, :4] = kia * ts * c[0]
    acl[4, 4] = 1.0
    bcl[4] = -kia * ts
    bqc[:4] = bqd[:, 0]
    s = np.log(np.linalg.eigvals(acl).astype(complex)) / ts
    osc = [(-p.real / abs(p), abs(p.imag)) for p in s if abs(p.imag) > 1e-3]
    zeta, wd = min(osc) if osc else (math.nan, math.nan)
    sel = np.zeros(n)
    sel[2] = 1.0
    x = np.zeros(n)
    y = []
    for _ in range(600):
        y.append(sel @ x)
        x = acl @ x + bcl
    xq = np.zeros(n)
    yq = []
    for kk in range(300):
        yq.append(sel @ xq)
        xq = acl @ xq + bqc * (PULSE_W if kk * ts < PULSE_S else 0.0)
    return {"gain_k_per_a": gain, "pm_deg": pm, "wc_rad_s": wc, "zeta": zeta, "wd_rad_s": wd,
            "step_os_pct": 100.0 * (max(y) - 1.0), "pulse_peak_k": float(max(yq))}


def run_linear() -> None:
    pp = PlantParams.load()
    print("== linear loop (ZOH, Ts 1.2 s, 0.075 A/unit, Ki 0.3): plant gain, PM, crossover, damping, step OS, "
          "0.5 W/18 s pulse peak")
    variants: list[tuple[str, PlantParams, int]] = [("shipped (diode lag 3 s)", pp, 0)]
    for tau in (0.2, 6.0, 10.0):
        variants.append((f"diode lag {tau:g} s", pp.with_values(sensor__mount_time_constant_s=tau), 0))
    variants.append(("+1 sample delay", pp, 1))
    variants.append(("+2 sample delay", pp, 2))
    for label, p, d in variants:
        for t in (141.0, 151.0, 161.0):
            for kp in (7.5, 10.0, 15.0):
                r = linear_loop(p, t, kp, delay=d)
                print(f"{label:<24} {t:5.0f} K Kp {kp:4.1f}: K {r['gain_k_per_a']:7.1f} K/A  PM {r['pm_deg']:5.1f} deg"
                      f" at {r['wc_rad_s']:.3f} rad/s  zeta {r['zeta']:.2f} (wd {r['wd_rad_s']:.3f})  "
                      f"OS {r['step_os_pct']:5.1f} %  pulse {r['pulse_peak_k']:.2f} K", flush=True)


# -- closed loop on the real core -----------------------------------------------------------------------------------
class DriveWrapper:
    """The plant behind a drive that delays, slew-limits or lags the commanded current (the controller's anti-windup
    only sees its own clamp). Times from construction; the current command is a piecewise-constant input."""

    def __init__(self, plant: Plant, *, delay_s: float = 0.0, slew_a_per_s: float = math.inf,
                 lag_s: float = 0.0, initial_a: float = 0.0) -> None:
        self.plant, self.delay_s, self.slew, self.lag_s = plant, delay_s, slew_a_per_s, lag_s
        self.t = 0.0
        self.queue: list[tuple[float, float]] = [(-math.inf, initial_a)]
        self.applied = initial_a

    def advance(self, dt_s: float, current_a: float, load_w: float) -> None:
        self.queue.append((self.t + self.delay_s, current_a))
        while len(self.queue) > 1 and self.queue[1][0] <= self.t + 1e-9:
            self.queue.pop(0)
        target = self.queue[0][1]
        if self.lag_s > 0:
            target = self.applied + (target - self.applied) * (1.0 - math.exp(-dt_s / self.lag_s))
        step = max(-self.slew * dt_s, min(self.slew * dt_s, target - self.applied))
        self.applied = self.applied + step
        self.plant.advance(dt_s, self.applied, load_w)
        self.t += dt_s

    def telemetry(self) -> Mapping[str, float]:
        return self.plant.telemetry()


@dataclass(frozen=True)
class Config:
    """One configuration: controller overrides, plant overrides, protocol, drive wrapper, integrator clamp.

    ``clamp``: ``("output", 0)`` clamps the stored integral to the output range after every update (a common
    firmware limit); ``("kelvin", S)`` clamps it to ``Kp·[0, S]`` (the ISA form u = Kp (e + S), with the integral
    state S = ∫e/τi stored in kelvin and limited to S_max; the only clamp whose range grows with Kp).
    """

    label: str
    controller: tuple[tuple[str, Any], ...] = ()
    plant: tuple[tuple[str, Any], ...] = ()
    setup: tuple[tuple[str, Any], ...] = ()
    drive: tuple[tuple[str, float], ...] = ()
    clamp: tuple[str, float] | None = None


@contextlib.contextmanager
def integral_clamp(clamp: tuple[str, float] | None) -> Iterator[None]:
    """Patch :meth:`PIController.update` for the duration: clamp the stored integral after each update."""
    if clamp is None:
        yield
        return
    kind, s_max = clamp
    original = PIController.update

    def update(self: PIController, measurement_k: float, setpoint_k: float, dt_s: float) -> float:
        u = original(self, measurement_k, setpoint_k, dt_s)
        lo, hi = self.limits if kind == "output" else (0.0, self.gains.kp * s_max)
        self._integral = min(max(self._integral, lo), hi)
        return u

    PIController.update = update  # type: ignore[method-assign]
    try:
        yield
    finally:
        PIController.update = original  # type: ignore[method-assign]


def evaluate(cfg: Config) -> dict[str, Any]:
    """All three cases on the core; the 17-figure count, the overshoots and the misses."""
    params = dict(load_controller_params())
    params.update(dict(cfg.controller))
    pp = PlantParams.load()
    if cfg.plant:
        pp = pp.with_values(**dict(cfg.plant))
    setup = Table3Setup(**dict(cfg.setup))
    drive = dict(cfg.drive)
    got: dict[tuple[str, str, str], float] = {}
    with integral_clamp(cfg.clamp):
        for case in CASES:
            _one(case, params, pp, setup, drive, got)
    count = 0
    misses = []
    for (case, resp, metric), v in got.items():
        ok = within(case, resp, metric, PAPER_TABLE3[case][(resp, metric)], v)
        count += bool(ok)
        if ok is False:
            misses.append(f"{case} {resp[:4]} {metric}={v:.3g}")
    os3 = tuple(got[(c, "setpoint", "overshoot_k")] for c in CASES)
    target = 2.4 <= os3[1] <= 4.4 and os3[0] < 0.3 and os3[2] < 0.1
    return {"count": count, "overshoots": os3, "target": target, "misses": misses, "figures": got}


def _one(case: str, params: dict[str, Any], pp: PlantParams, setup: Table3Setup, drive: dict[str, float],
         got: dict[tuple[str, str, str], float]) -> None:
    if drive:
        i_hold = _holding_current_a(pp, setup.initial_setpoint_k, min(params["drive.current_max_a"],
                                                                      pp.drive__max_current_a))
        plant = DriveWrapper(Plant(pp, initial_cold_tip_k=setup.initial_setpoint_k), initial_a=i_hold, **drive)
        res = run_case(case, params, pp, setup, plant=plant, holding_current_a=i_hold)
    else:
        res = run_case(case, params, pp, setup)
    si, di = res["setpoint_info"], res["disturbance_info"]
    vals = {("setpoint", "peak_time_s"): si["peak_time_s"], ("setpoint", "overshoot_k"): si["overshoot_k"],
            ("setpoint", "settling_s"): si["settling_time_s"], ("disturbance", "peak_time_s"): di["peak_time_s"],
            ("disturbance", "peak_k"): di["peak_k"], ("disturbance", "settling_s"): di["settling_time_s"]}
    for key in METRICS:
        got[(case, *key)] = vals[key]


def _steps(aw: str, extra: tuple[tuple[str, Any], ...] = ()) -> list[Config]:
    out = []
    for t0, step in ((151.0, -10.0), (151.0, -5.0), (151.0, 5.0), (151.0, 10.0), (141.0, 10.0)):
        out.append(Config(f"aw {aw}, {t0:g} K {step:+g} K", (("antiwindup.strategy", aw), *extra),
                          setup=(("initial_setpoint_k", t0), ("step_k", step))))
    return out


def families() -> dict[str, Callable[[], list[Config]]]:
    def protocol() -> list[Config]:
        return [*_steps("conditional"), *_steps("none"), *_steps("back_calculation")]

    def sensor_lag() -> list[Config]:
        out = []
        for tau in (0.2, 1.0, 6.0, 10.0):
            for step in (-10.0, 10.0):
                out.append(Config(f"diode lag {tau:g} s, 151 K {step:+g} K", plant=(("sensor.mount_time_constant_s",
                                                                                      tau),),
                                  setup=(("step_k", step),)))
        return out

    def delay() -> list[Config]:
        return [Config(f"current delay {d:g} s, {step:+g} K", drive=(("delay_s", d),), setup=(("step_k", step),))
                for d in (1.2, 2.4) for step in (-10.0, 10.0)]

    def slew() -> list[Config]:
        return [Config(f"slew {r:g} A/s, aw {aw}, {step:+g} K", (("antiwindup.strategy", aw),),
                       drive=(("slew_a_per_s", r),), setup=(("step_k", step),))
                for r in (0.02, 0.05, 0.1) for aw in ("conditional", "none") for step in (-10.0, 10.0)]

    def drive_lag() -> list[Config]:
        return [Config(f"drive lag {lag:g} s, {step:+g} K", drive=(("lag_s", lag),), setup=(("step_k", step),))
                for lag in (2.0, 5.0) for step in (-10.0, 10.0)]

    def combo() -> list[Config]:
        out = []
        for tau in (6.0, 10.0):
            for aw in ("none", "back_calculation"):
                for step in (-10.0, 10.0):
                    out.append(Config(f"diode lag {tau:g} s, aw {aw}, {step:+g} K", (("antiwindup.strategy", aw),),
                                      plant=(("sensor.mount_time_constant_s", tau),), setup=(("step_k", step),)))
        return out

    def integrator() -> list[Config]:
        out = [Config(f"I clamped to output range, {step:+g} K", (("antiwindup.strategy", "none"),),
                      setup=(("step_k", step),), clamp=("output", 0.0)) for step in (-10.0, 10.0)]
        out += [Config(f"I clamped to Kp*[0, {sm:g} K] (ISA), -10 K", (("antiwindup.strategy", "none"),),
                       clamp=("kelvin", sm)) for sm in (3.5, 4.0, 4.5, 5.0)]
        return out

    def isa() -> list[Config]:
        """ISA-form clamp S <= S_max; S_max = u_max / Kp_min (the integral spans the drive range at Kp 7.5) is the
        natural firmware choice; 3.2-3.3 K make Kp 7.5's limit equal to its 141 K holding current (a coincidence)."""
        out = []
        grid = {0.055: (2.2 / 0.055 / 7.5, 4.51), 0.065: (2.2 / 0.065 / 7.5, 3.815),
                0.075: (2.2 / 0.075 / 7.5, 3.2, 3.25, 3.3, 3.4, 5.5), 0.085: (2.2 / 0.085 / 7.5,)}
        for scale, values in grid.items():
            for sm in values:
                out.append(Config(f"ISA clamp {sm:.3g} K, {scale:g} A/unit, -10 K",
                                  (("antiwindup.strategy", "none"), ("drive.gain_a_per_unit", scale)),
                                  clamp=("kelvin", round(sm, 3))))
        nat = round(2.2 / 0.075 / 7.5, 3)
        out.append(Config(f"ISA clamp {nat:g} K + delay 1.2 s, -10 K", (("antiwindup.strategy", "none"),),
                          drive=(("delay_s", 1.2),), clamp=("kelvin", nat)))
        out.append(Config(f"ISA clamp {nat:g} K + slew 0.1 A/s, -10 K", (("antiwindup.strategy", "none"),),
                          drive=(("slew_a_per_s", 0.1),), clamp=("kelvin", nat)))
        out.append(Config(f"ISA clamp {nat:g} K, -5 K", (("antiwindup.strategy", "none"),),
                          setup=(("step_k", -5.0),), clamp=("kelvin", nat)))
        # larger steps (more holding current to carry), S_max just above Kp 7.5's new holding current
        pp = PlantParams.load()
        for step, i_max in ((-12.0, 2.2), (-14.0, 2.2), (-14.0, 2.6), (-10.0, 2.6)):
            hold = _holding_current_a(pp, 151.0 + step, pp.drive__max_current_a)
            sm = round((hold + 0.06) / (7.5 * 0.075), 3)
            out.append(Config(f"ISA clamp {sm:g} K, {step:+g} K, limit {i_max:g} A",
                              (("antiwindup.strategy", "none"), ("drive.current_max_a", i_max)),
                              setup=(("step_k", step),), clamp=("kelvin", sm)))
        return out

    return {"integrator": integrator, "isa": isa, "protocol": protocol, "sensor_lag": sensor_lag, "delay": delay,
            "slew": slew, "drive_lag": drive_lag, "combo": combo}


def run_closed(names: list[str]) -> None:
    fam = families()
    print("== closed loop on the core: count of 17 | overshoot Kp 7.5 / Kp 15 / 2-DOF (K) | target met | misses")
    for name in names or list(fam):
        for cfg in fam[name]():
            r = evaluate(cfg)
            o = r["overshoots"]
            print(f"[{name}] {cfg.label:<44} {r['count']:2d}/17 | {o[0]:5.2f} {o[1]:5.2f} {o[2]:5.2f} | "
                  f"{'YES' if r['target'] else 'no '} | {'; '.join(r['misses'])}", flush=True)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("parts", nargs="*", help="linear | closed [FAMILY ...] (default: all)")
    args = ap.parse_args(argv)
    parts = args.parts or ["linear", "closed"]
    if "linear" in parts:
        run_linear()
    if "closed" in parts:
        i = parts.index("closed")
        run_closed([p for p in parts[i + 1:] if p in families()])
    return 0


if __name__ == "__main__":
    sys.exit(main())
