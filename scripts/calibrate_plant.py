#!/usr/bin/env python3
"""Calibrate the plant's free effective parameters to the paper's data and write them into config/plant.yaml.

Reproducible: deterministic ``scipy.optimize.least_squares`` (trust-region reflective, bounded, at most
``--max-nfev`` evaluations of a ~1 s objective) from the values currently in the YAML (or ``--from-defaults``),
in log-parameter space. Fitted: 8 plant parameters (``FREE``) and the controller's output scaling ``GAIN_KEY``:

- the steady-state curve of Table 1 (4 points) is shaped by ``motor.coil_length_m``, ``cycle.compressor_bore_m``,
  ``cold_tip.leak_area_m2`` and ``regenerator.film_conductance_w_per_k`` (the matrix-gas hA of the NTU
  regenerator; 4, the issue's limit);
- Table 2 (3 peaks), the Fig. 7 cool-down (1 time) and the Table 3 proxy (2 peaks) add
  ``cold_tip.heat_capacity_j_per_k`` (C_E), ``motor.coil_resistance_ohm`` (which current draws the cool-down's
  7.27 W; it touches Table 1 only through the hot tip), ``cold_tip.mount_heat_capacity_j_per_k`` (C_M) and
  ``cold_tip.mount_conductance_w_per_k`` (G_m; neither changes a no-load steady state), and the controller's
  ``drive.gain_a_per_unit`` (printed; set it in config/controller.yaml after a full ``table3_rows`` check).

Residuals (one joint least-squares problem): Table 1 rows in units of ``SCALE_T1_K``, Table 2 peaks in
``SCALE_T2_K``, the cool-down time in ``SCALE_COOLDOWN_MIN``, the *power bound* (input power above
``MAX_INPUT_POWER_W`` at each Table 1 point, in ``SCALE_POWER_W``), the *Table 3 proxy* (the 1-DOF Kp 7.5 / 15
disturbance peaks against 1.0 / 0.5 K, in ``SCALE_T3_K``; :func:`t3_proxy_peaks`, same metric as ``table3``) and the
*monotonicity constraint*: on a grid of
cold-tip temperatures from the coldest reachable tip (``drive.max_current_a``) to ambient, at loads
``FOLD_LOADS_W``, the inverse load line ``I(T_E)`` (:func:`current_for_cold_tip`) must fall with ``T_E`` at least as
steeply as ``1 / MAX_SLOPE_K_PER_A``; every grid point that violates it adds a residual ``FOLD_WEIGHT * (dI/dT *
MAX_SLOPE + 1)``. A fold of the load line (two stable states for one current, a jump in T(I)) is therefore heavily
penalised, and so is a knee steeper than ``MAX_SLOPE_K_PER_A``.

Every other parameter stays at its nominal (paper) or stated assumed value.

Usage: ``PYTHONPATH=. python scripts/calibrate_plant.py [--yaml config/plant.yaml] [--dry-run] [--max-nfev N]
[--gain A_PER_UNIT] [--scale-t3 K]``
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import re
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cryocooler_ros.control.params import load_controller_params  # noqa: E402
from cryocooler_ros.errors import CryocoolerError  # noqa: E402
from cryocooler_ros.model import validation  # noqa: E402
from cryocooler_ros.model.params import PlantParams  # noqa: E402
from cryocooler_ros.model.steady_state import load_line_fold, steady_operating_point  # noqa: E402

LEAK_SHAPER = {"linear": "cold_tip.leak_area_m2", "radiation": "cold_tip.radiation_emissivity_area_m2"}
"""The base-load shaper fitted for each ``cold_tip.leak_model`` (one of the four Table 1 shapers)."""


def free_for(leak_model: str) -> tuple[str, ...]:
    """The fitted plant parameters for a base-load model (the leak shaper replaces, never adds)."""
    return ("motor.coil_length_m", "cycle.compressor_bore_m", LEAK_SHAPER[leak_model],
            "regenerator.film_conductance_w_per_k", "cold_tip.heat_capacity_j_per_k", "motor.coil_resistance_ohm",
            "cold_tip.mount_heat_capacity_j_per_k", "cold_tip.mount_conductance_w_per_k")


FREE = free_for("radiation")
BOUNDS = {"motor.coil_length_m": (5.0, 2000.0), "cycle.compressor_bore_m": (0.005, 0.2),
          "cycle.displacer_stroke_ratio": (0.05, 20.0), "cold_tip.leak_area_m2": (1e-5, 5e-3),
          "cold_tip.radiation_emissivity_area_m2": (1e-5, 2e-2),
          "cold_tip.heat_capacity_j_per_k": (0.1, 100.0),
          "regenerator.film_conductance_w_per_k": (1.0, 1e4), "motor.coil_resistance_ohm": (1.0, 6.0),
          "cycle.phase_angle_deg": (20.0, 160.0), "cycle.compression_gap_m": (2e-4, 0.05),
          "cold_tip.mount_heat_capacity_j_per_k": (0.2, 10.0), "cold_tip.mount_conductance_w_per_k": (0.05, 5.0)}
GAIN_KEY = "drive.gain_a_per_unit"
"""Controller output scaling (A per drive unit), fitted with the plant via the Table 3 proxy (controller.yaml)."""
GAIN_BOUNDS = (0.005, 0.1)
MAX_INPUT_POWER_W = 15.0
"""Input-power bound at the four Table 1 points: about twice the cool-down's 7.27 W warm-start input (the stroke
grows as the gas spring softens on cooling), i.e. the same 7 W-class machine; the unbounded fit drew 27-51 W."""
SCALE_POWER_W = 0.01
SCALE_T3_K = 0.05
T3_PROXY = (("1dof_kp7.5", 1.0), ("1dof_kp15", 0.5))
HOT_SETTLE_TAU = 8.0
T3_SETTLE_S = 200.0
"""Table 3 proxy: the two 1-DOF disturbance peaks (K) the paper gives, on a short run (:func:`t3_proxy_peaks`)."""
SCALE_T1_K = 0.05
SCALE_T2_K = 0.03
SCALE_COOLDOWN_MIN = 0.5
MAX_SLOPE_K_PER_A = 1000.0
FOLD_LOADS_W = (0.0, 0.5)
FOLD_POINTS = 200
FOLD_WEIGHT = 20.0
PENALTY = 100.0
N_RESIDUALS = (2 * len(validation.TABLE1) + len(validation.TABLE2) + 1 + len(T3_PROXY)
               + FOLD_POINTS * len(FOLD_LOADS_W))


def with_free(base: PlantParams, x: np.ndarray, free: tuple[str, ...] = FREE) -> PlantParams:
    """``base`` with the free parameters set to ``exp(x)`` (unchecked: the bounds keep them in range)."""
    return base.replace_unchecked(**{k.replace(".", "__"): float(math.exp(v)) for k, v in zip(free, x, strict=True)})


def fold_residuals(p: PlantParams) -> np.ndarray:
    """The monotonicity constraint's residuals (zero where the inverse load line falls steeply enough)."""
    out = [np.maximum(0.0, load_line_fold(p, q, FOLD_POINTS) * MAX_SLOPE_K_PER_A + 1.0) for q in FOLD_LOADS_W]
    return FOLD_WEIGHT * np.concatenate(out)


def t3_proxy_peaks(p: PlantParams, gain_a_per_unit: float) -> list[float]:
    """Disturbance peaks (K) of the 1-DOF Table 3 cases on a short run: the plant starts at the no-load steady state
    of the step's end point (141 K), closed loop there, then the protocol's 0.5 W pulse (same metric as table3)."""
    from cryocooler_ros.control.closed_loop import piecewise, simulate
    from cryocooler_ros.control.controller import CryoController
    from cryocooler_ros.control.metrics import disturbance_info
    from cryocooler_ros.control.params import ControllerConfig, load_controller_params
    from cryocooler_ros.control.table3 import CASES, Table3Setup, _holding_current_a
    from cryocooler_ros.model.plant import Plant

    setup = Table3Setup()
    t1 = setup.initial_setpoint_k + setup.step_k
    out = []
    for case, _ in T3_PROXY:
        flat = dict(load_controller_params())
        flat.update(CASES[case])
        flat[GAIN_KEY] = gain_a_per_unit
        cfg = ControllerConfig.from_params(flat)
        i_hold = _holding_current_a(p, t1, min(cfg.current_max_a, p.drive__max_current_a))
        plant = Plant(p, initial_cold_tip_k=t1)
        ctl = CryoController(dataclasses.replace(cfg, startup_mode="off"))
        ctl.set_open_loop(i_hold)
        # open loop until the hot tip (started at ambient) has settled: HOT_SETTLE_TAU time constants C_H / G_rej
        hot_tau_s = p.hot_tip__heat_capacity_j_per_k / p.hot_tip__rejection_conductance_w_per_k
        simulate(plant, ctl, duration_s=HOT_SETTLE_TAU * hot_tau_s, substeps=1)
        ctl.set_closed_loop(t1)
        simulate(plant, ctl, duration_s=T3_SETTLE_S, substeps=1)
        pulse = piecewise([(0.0, setup.load_w), (setup.pulse_s, 0.0)])
        dist = simulate(plant, ctl, duration_s=120.0, load_w=pulse, substeps=setup.substeps)
        out.append(float(disturbance_info(dist["t_s"], dist["sensor_k"], reference=t1,
                                          band_k=setup.band_fraction * abs(setup.step_k))["peak_k"]))
    return out


def power_residuals(p: PlantParams) -> list[float]:
    """Input power above ``MAX_INPUT_POWER_W`` at the Table 1 points, scaled (zero when within the bound)."""
    return [max(0.0, steady_operating_point(p, i).input_power_w - MAX_INPUT_POWER_W) / SCALE_POWER_W
            for i, *_ in validation.TABLE1]


def residuals(x: np.ndarray, base: PlantParams, free: tuple[str, ...] = FREE) -> np.ndarray:
    """Scaled residual vector: Table 1, Table 2, cool-down, power bound, Table 3 proxy, monotonicity constraint.

    ``x`` holds the log plant parameters of ``free`` followed by the log controller output scaling."""
    p = with_free(base, x[:-1], free)
    try:
        t1 = [r["error_k"] / SCALE_T1_K for r in validation.table1(p)]
        pw = power_residuals(p)
        t3 = [(m - paper) / SCALE_T3_K for m, (_, paper) in zip(t3_proxy_peaks(p, math.exp(x[-1])), T3_PROXY,
                                                                strict=True)]
        t2 = [r["error_k"] / SCALE_T2_K for r in validation.table2(p)]
        cd = validation.cooldown(p)
        c = (cd["model_min"] - cd["paper_min"]) / SCALE_COOLDOWN_MIN if math.isfinite(cd["model_min"]) else PENALTY
        fold = fold_residuals(p)
    except (CryocoolerError, ValueError, ZeroDivisionError, OverflowError):
        return np.full(N_RESIDUALS, PENALTY)
    return np.array([*t1, *t2, c, *pw, *t3, *fold])


def write_yaml(path: Path, values: dict[str, float]) -> None:
    """Replace the value of each calibrated key in the YAML text, keeping comments and layout."""
    text = path.read_text(encoding="utf-8")
    for dotted, value in values.items():
        section, key = dotted.split(".")
        pat = re.compile(rf"(^    {section}:\n(?:^      .*\n)*?^      {key}: )([^\s#]+)", re.MULTILINE)
        text, n = pat.subn(lambda m, v=value: m.group(1) + f"{v:.6g}", text)
        if n != 1:
            raise SystemExit(f"calibrate_plant: cannot find {dotted} in {path}")
    path.write_text(text, encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    global SCALE_T3_K
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--yaml", type=Path, default=ROOT / "config" / "plant.yaml")
    ap.add_argument("--from-defaults", action="store_true", help="start from the code defaults")
    ap.add_argument("--max-nfev", type=int, default=60, help="bound on objective evaluations (~1 s each)")
    ap.add_argument("--gain", type=float, default=None, help="start value of drive.gain_a_per_unit (A/unit)")
    ap.add_argument("--scale-t3", type=float, default=SCALE_T3_K, help="Table 3 proxy residual scale (K)")
    ap.add_argument("--dry-run", action="store_true", help="fit and print, do not write the YAML")
    args = ap.parse_args(argv)
    SCALE_T3_K = args.scale_t3
    base = PlantParams.defaults() if args.from_defaults else PlantParams.load(args.yaml)
    flat = base.to_dict()
    free = free_for(base.cold_tip__leak_model)
    lo = np.log([*(BOUNDS[k][0] for k in free), GAIN_BOUNDS[0]])
    hi = np.log([*(BOUNDS[k][1] for k in free), GAIN_BOUNDS[1]])
    gain0 = args.gain if args.gain is not None else float(load_controller_params()[GAIN_KEY])
    x0 = np.clip(np.log([*(flat[k] for k in free), gain0]), lo + 1e-9, hi - 1e-9)
    t0 = time.perf_counter()
    res = least_squares(residuals, x0, args=(base, free), bounds=(lo, hi), diff_step=1e-4, max_nfev=args.max_nfev,
                        xtol=1e-10, ftol=1e-10)
    fitted = {k: float(math.exp(v)) for k, v in zip(free, res.x[:-1], strict=True)}
    gain = float(math.exp(res.x[-1]))
    p = PlantParams.from_dict({**flat, **fitted})
    print(f"least_squares: {res.message} nfev={res.nfev} cost={res.cost:.4g} ({time.perf_counter() - t0:.1f} s)")
    for k, v in fitted.items():
        print(f"  {k} = {v:.6g}")
    for r in validation.table1(p):
        print(f"  table1 {r['current_a']:.2f} A: paper {r['paper_k']:.2f} model {r['model_k']:.2f} "
              f"error {r['error_k']:+.3f} K")
    for r in validation.table2(p):
        print(f"  table2 {r['load_w']:.4f} W: paper {r['paper_peak_k']:.2f} model {r['model_peak_k']:.2f} "
              f"error {r['error_k']:+.3f} K")
    print(f"  {GAIN_KEY} = {gain:.4g} (controller.yaml; proxy 1-DOF disturbance peaks "
          f"{', '.join(f'{v:.3f}' for v in t3_proxy_peaks(p, gain))} K vs paper 1.0 / 0.5 K)")
    for i, *_ in validation.TABLE1:
        print(f"  input power at {i:.2f} A: {steady_operating_point(p, i).input_power_w:.2f} W "
              f"(bound {MAX_INPUT_POWER_W:g} W)")
    cd = validation.cooldown(p)
    print(f"  cooldown: paper {cd['paper_min']:.1f} min, model {cd['model_min']:.2f} min at "
          f"{cd['input_power_w']:.2f} W ({cd['current_a']:.3f} A)")
    worst = max(float(np.max(load_line_fold(p, q, FOLD_POINTS))) for q in FOLD_LOADS_W)
    print(f"  load line: max dI/dT_E = {worst:+.3e} A/K (must be < 0: no fold); "
          f"steepest allowed -dT/dI = {MAX_SLOPE_K_PER_A:g} K/A")
    if not args.dry_run:
        write_yaml(args.yaml, fitted)
        check = PlantParams.load(args.yaml)
        same = all(math.isclose(getattr(check, k.replace(".", "__")), v, rel_tol=1e-5) for k, v in fitted.items())
        print(f"wrote {args.yaml} (reloaded and identical: {same})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
