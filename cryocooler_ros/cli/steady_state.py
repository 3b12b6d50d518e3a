"""``cryocooler steady-state``: the plant's steady operating point for a current and load (the load line)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

NAME = "steady-state"
HELP = "steady cold-tip temperature, input power and stroke of the plant for a motor current and a load"


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the subcommand's options."""
    parser.add_argument("--current-a", type=float, required=True, help="coil-current amplitude (A)")
    parser.add_argument("--load-w", type=float, default=0.0, help="detector load at the cold tip (W)")
    parser.add_argument("--params", type=Path, default=None, help="plant params file (default: shipped plant.yaml)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def run(args: argparse.Namespace) -> int:
    """Print the operating point; RangeError (exit 2 via the umbrella) for inputs out of range."""
    from ..model.params import PlantParams
    from ..model.steady_state import steady_state

    r = steady_state(PlantParams.load(args.params), args.current_a, args.load_w)
    keys = ("current_a", "load_w", "cold_tip_k", "input_power_w", "stroke_m")
    if args.json:
        print(json.dumps({k: r[k] for k in keys}))
    else:
        print(f"current {r['current_a']:.3f} A, load {r['load_w']:.3f} W: cold tip {r['cold_tip_k']:.2f} K, "
              f"input power {r['input_power_w']:.2f} W, stroke {r['stroke_m'] * 1e3:.3f} mm")
    return 0
