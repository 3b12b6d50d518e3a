#!/usr/bin/env python3
"""Calibrate the plant's free effective parameters to the paper's data and write them into config/plant.yaml.

Reproducible: deterministic ``scipy.optimize.least_squares`` (trust-region reflective, bounded, at most
``--max-nfev`` evaluations of a ~0.4 s objective) from the values currently in the YAML (or ``--from-defaults``),
in log-parameter space. Fitted (6 in all, see ``FREE``):

- the steady-state curve of Table 1 (4 points) is shaped by ``motor.coil_length_m``, ``cycle.compressor_bore_m``,
  ``cold_tip.leak_area_m2`` and ``regenerator.film_conductance_w_per_k`` (the matrix-gas hA of the NTU
  regenerator; 4, the issue's limit);
- Table 2 (3 peaks) and the Fig. 7 cool-down (1 time) add ``cold_tip.heat_capacity_j_per_k`` and
  ``motor.coil_resistance_ohm`` (the resistance sets which current draws the cool-down's 7.27 W; it touches Table 1
  only through the hot-tip temperature).

Residuals (one joint least-squares problem): Table 1 rows in units of ``SCALE_T1_K``, Table 2 peaks in
``SCALE_T2_K``, the cool-down time in ``SCALE_COOLDOWN_MIN``, and the *monotonicity constraint*: on a grid of
cold-tip temperatures from the coldest reachable tip (``drive.max_current_a``) to ambient, at loads
``FOLD_LOADS_W``, the inverse load line ``I(T_E)`` (:func:`current_for_cold_tip`) must fall with ``T_E`` at least as
steeply as ``1 / MAX_SLOPE_K_PER_A``; every grid point that violates it adds a residual ``FOLD_WEIGHT * (dI/dT *
MAX_SLOPE + 1)``. A fold of the load line (two stable states for one current, a jump in T(I)) is therefore heavily
penalised, and so is a knee steeper than ``MAX_SLOPE_K_PER_A``.

Every other parameter stays at its nominal (paper) or stated assumed value.

Usage: ``PYTHONPATH=. python scripts/calibrate_plant.py [--yaml config/plant.yaml] [--dry-run] [--max-nfev N]``
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from cryocooler_ros.errors import CryocoolerError  # noqa: E402
from cryocooler_ros.model import validation  # noqa: E402
from cryocooler_ros.model.params import PlantParams  # noqa: E402
from cryocooler_ros.model.steady_state import load_line_fold  # noqa: E402

FREE = ("motor.coil_length_m", "cycle.compressor_bore_m", "cold_tip.leak_area_m2",
        "regenerator.film_conductance_w_per_k", "cold_tip.heat_capacity_j_per_k", "motor.coil_resistance_ohm")
BOUNDS = {"motor.coil_length_m": (5.0, 2000.0), "cycle.compressor_bore_m": (0.005, 0.2),
          "cycle.displacer_stroke_ratio": (0.05, 20.0), "cold_tip.leak_area_m2": (1e-5, 5e-3),
          "cold_tip.heat_capacity_j_per_k": (0.1, 100.0),
          "regenerator.film_conductance_w_per_k": (1.0, 1e4), "motor.coil_resistance_ohm": (1.0, 6.0),
          "cycle.phase_angle_deg": (20.0, 160.0), "cycle.compression_gap_m": (2e-4, 0.05)}
SCALE_T1_K = 0.05
SCALE_T2_K = 0.03
SCALE_COOLDOWN_MIN = 0.5
MAX_SLOPE_K_PER_A = 1000.0
FOLD_LOADS_W = (0.0, 0.5)
FOLD_POINTS = 200
FOLD_WEIGHT = 20.0
PENALTY = 100.0
N_RESIDUALS = len(validation.TABLE1) + len(validation.TABLE2) + 1 + FOLD_POINTS * len(FOLD_LOADS_W)


def with_free(base: PlantParams, x: np.ndarray, free: tuple[str, ...] = FREE) -> PlantParams:
    """``base`` with the free parameters set to ``exp(x)`` (unchecked: the bounds keep them in range)."""
    return base.replace_unchecked(**{k.replace(".", "__"): float(math.exp(v)) for k, v in zip(free, x, strict=True)})


def fold_residuals(p: PlantParams) -> np.ndarray:
    """The monotonicity constraint's residuals (zero where the inverse load line falls steeply enough)."""
    out = [np.maximum(0.0, load_line_fold(p, q, FOLD_POINTS) * MAX_SLOPE_K_PER_A + 1.0) for q in FOLD_LOADS_W]
    return FOLD_WEIGHT * np.concatenate(out)


def residuals(x: np.ndarray, base: PlantParams, free: tuple[str, ...] = FREE) -> np.ndarray:
    """Scaled residual vector: Table 1, Table 2, cool-down, monotonicity constraint."""
    p = with_free(base, x, free)
    try:
        t1 = [r["error_k"] / SCALE_T1_K for r in validation.table1(p)]
        t2 = [r["error_k"] / SCALE_T2_K for r in validation.table2(p)]
        cd = validation.cooldown(p)
        c = (cd["model_min"] - cd["paper_min"]) / SCALE_COOLDOWN_MIN if math.isfinite(cd["model_min"]) else PENALTY
        fold = fold_residuals(p)
    except (CryocoolerError, ValueError, ZeroDivisionError, OverflowError):
        return np.full(N_RESIDUALS, PENALTY)
    return np.array([*t1, *t2, c, *fold])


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
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--yaml", type=Path, default=ROOT / "config" / "plant.yaml")
    ap.add_argument("--from-defaults", action="store_true", help="start from the code defaults")
    ap.add_argument("--max-nfev", type=int, default=60, help="bound on objective evaluations (~0.4 s each)")
    ap.add_argument("--dry-run", action="store_true", help="fit and print, do not write the YAML")
    args = ap.parse_args(argv)
    base = PlantParams.defaults() if args.from_defaults else PlantParams.load(args.yaml)
    flat = base.to_dict()
    lo = np.log([BOUNDS[k][0] for k in FREE])
    hi = np.log([BOUNDS[k][1] for k in FREE])
    x0 = np.clip(np.log([flat[k] for k in FREE]), lo + 1e-9, hi - 1e-9)
    t0 = time.perf_counter()
    res = least_squares(residuals, x0, args=(base,), bounds=(lo, hi), diff_step=1e-4, max_nfev=args.max_nfev,
                        xtol=1e-10, ftol=1e-10)
    fitted = {k: float(math.exp(v)) for k, v in zip(FREE, res.x, strict=True)}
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
