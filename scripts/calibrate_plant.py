#!/usr/bin/env python3
"""Calibrate the plant's free effective parameters to the paper's data and write them into config/plant.yaml.

Reproducible: deterministic ``scipy.optimize.least_squares`` (trust-region reflective) from the values currently in
the YAML (or ``--from-defaults``), in log-parameter space with bounds. Fitted (5 in all):

- Table 1 (steady state, 4 points) depends on ``motor.coil_length_m``, ``cycle.compressor_bore_m``,
  ``cycle.displacer_stroke_ratio`` and ``cold_tip.leak_area_m2`` (4; only three combinations are identifiable
  from Table 1 alone: the absolute scale of lift and leak is fixed by the dynamics);
- Table 2 and the Fig. 7 cool-down add ``cold_tip.heat_capacity_j_per_k`` (1) and pin the absolute scale.

Residuals: Table 1 rows in K / 0.1 K, Table 2 peaks in K / 0.05 K, cool-down time in min / 1 min.
Every other parameter stays at its nominal (paper) or stated assumed value.

Usage: ``PYTHONPATH=. python scripts/calibrate_plant.py [--yaml config/plant.yaml] [--dry-run]``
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

FREE = ("motor.coil_length_m", "cycle.compressor_bore_m", "cycle.displacer_stroke_ratio", "cold_tip.leak_area_m2",
        "cold_tip.heat_capacity_j_per_k")
BOUNDS = {"motor.coil_length_m": (5.0, 2000.0), "cycle.compressor_bore_m": (0.005, 0.2),
          "cycle.displacer_stroke_ratio": (0.05, 20.0), "cold_tip.leak_area_m2": (1e-5, 5e-3),
          "cold_tip.heat_capacity_j_per_k": (0.1, 100.0)}
SCALE_T1_K = 0.1
SCALE_T2_K = 0.05
SCALE_COOL_MIN = 1.0
PENALTY = 50.0


def with_free(base: PlantParams, x: np.ndarray) -> PlantParams:
    """``base`` with the free parameters set to ``exp(x)`` (unchecked: the bounds keep them in range)."""
    return base.replace_unchecked(**{k.replace(".", "__"): float(math.exp(v)) for k, v in zip(FREE, x, strict=True)})


def residuals(base: PlantParams, x: np.ndarray) -> np.ndarray:
    """Scaled residual vector (Table 1, Table 2, cool-down)."""
    p = with_free(base, x)
    try:
        t1 = [r["error_k"] / SCALE_T1_K for r in validation.table1(p)]
        t2 = [r["error_k"] / SCALE_T2_K for r in validation.table2(p)]
        cd = validation.cooldown(p)
        c = (cd["model_min"] - cd["paper_min"]) / SCALE_COOL_MIN
        if not math.isfinite(c):
            c = PENALTY
    except (CryocoolerError, ValueError, ZeroDivisionError):
        return np.full(8, PENALTY)
    return np.array([*t1, *t2, c])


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
    ap.add_argument("--max-nfev", type=int, default=400)
    ap.add_argument("--dry-run", action="store_true", help="fit and print, do not write the YAML")
    args = ap.parse_args(argv)
    base = PlantParams.defaults() if args.from_defaults else PlantParams.load(args.yaml)
    flat = base.to_dict()
    x0 = np.log([flat[k] for k in FREE])
    lo = np.log([BOUNDS[k][0] for k in FREE])
    hi = np.log([BOUNDS[k][1] for k in FREE])
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    t0 = time.perf_counter()
    res = least_squares(lambda x: residuals(base, x), x0, bounds=(lo, hi), x_scale=1.0, diff_step=1e-4,
                        max_nfev=args.max_nfev, xtol=1e-10, ftol=1e-10)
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
    if not args.dry_run:
        write_yaml(args.yaml, fitted)
        check = PlantParams.load(args.yaml)
        print(f"wrote {args.yaml} (reloaded: {all(math.isclose(getattr(check, k.replace('.', '__')), v, rel_tol=1e-5) for k, v in fitted.items())})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
