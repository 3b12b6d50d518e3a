"""The plant's parameters: one :class:`ParamSpec` tuple (:data:`PLANT_PARAMS`) and a frozen :class:`PlantParams`.

The values live in ``config/plant.yaml`` (node ``plant_simulator``). Values marked *calibrated* there are written by
``scripts/calibrate_plant.py``; the paper's nominal value is given next to each in the YAML comment and in
``docs/plant_model.md``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields, replace
from typing import Any

from ..config import config_path, read_yaml
from ..errors import ConfigError
from ..paramspec import ParamSpec, flatten, validate_params

__all__ = ["CALIBRATED", "FOREIGN_PREFIXES", "NODE_NAME", "PLANT_PARAMS", "PlantParams", "plant_section"]

NODE_NAME = "plant_simulator"
#: Keys of the ``plant_simulator`` section that belong to the node shell (simulation clock, fault injection,
#: lock-step), not to the physics: :meth:`PlantParams.load` drops them before validation.
FOREIGN_PREFIXES: tuple[str, ...] = ("sim.", "fault.", "lockstep")

_P = ParamSpec
PLANT_PARAMS: tuple[ParamSpec, ...] = (
    # --- linear motor and piston, eq 1 -------------------------------------------------------------------------
    _P("motor.moving_mass_kg", "float", 1.0, "moving mass M of eq 1 (paper: 1 kg)", "kg", 1e-3, 100.0),
    _P("motor.damping_n_s_per_m", "float", 0.116, "mechanical damping D of eq 1 (paper: 0.116)", "N s/m", 0.0, 1e4),
    _P("motor.spring_n_per_m", "float", 40000.0, "mechanical spring K of eq 1 (paper: 40000)", "N/m", 1.0, 1e7),
    _P("motor.flux_density_t", "float", 0.25, "air-gap flux density B (paper: 0.25 T)", "T", 1e-3, 5.0),
    _P("motor.coil_length_m", "float", 150.0, "coil wire length lambda in the gap (calibrated)", "m", 1.0, 1e4),
    _P("motor.coil_resistance_ohm", "float", 1.5, "coil resistance (calibrated; not in the paper)", "ohm", 0.0, 100.0),
    # --- drive --------------------------------------------------------------------------------------------------
    _P("drive.frequency_hz", "float", 50.0, "AC drive frequency (paper: 50 Hz)", "Hz", 1.0, 500.0, read_only=True),
    _P("drive.max_current_a", "float", 3.0, "largest accepted coil-current amplitude", "A", 0.1, 20.0),
    _P("drive.max_load_w", "float", 10.0, "largest accepted detector load", "W", 0.0, 1000.0),
    _P("drive.max_stroke_m", "float", 1.8e-3, "over-stroke protection: the drive lowers the coil current so that the "
       "piston stroke amplitude stays at or below this (the piston must not reach the compression-space head, "
       "cycle.compression_gap_m away)", "m", 1e-5, 0.05),
    # --- ideal Stirling cycle, eqs 2-10 --------------------------------------------------------------------------
    _P("cycle.charge_pressure_pa", "float", 2.0e6, "helium charge pressure at charge_temperature_k (paper: 20 bar)",
       "Pa", 1e4, 1e8),
    _P("cycle.charge_temperature_k", "float", 300.0, "temperature at which the charge pressure is given", "K",
       1.0, 500.0),
    _P("cycle.compressor_bore_m", "float", 0.045, "compression piston diameter (calibrated; not in the paper)",
       "m", 1e-3, 0.5),
    _P("cycle.compressor_length_m", "float", 0.06, "compressor length (paper: 0.06 m; sets the piston's travel limit)",
       "m", 1e-4, 1.0),
    _P("cycle.compression_gap_m", "float", 0.002, "mean compression-space clearance incl. transfer line (assumed)",
       "m", 1e-5, 0.5),
    _P("cycle.expander_length_m", "float", 0.082, "expander / cold-finger length (paper: 0.082 m)", "m", 1e-3, 1.0),
    _P("cycle.expander_diameter_m", "float", 0.013, "expander diameter (paper: 0.013 m)", "m", 1e-3, 0.2),
    _P("cycle.expansion_gap_m", "float", 0.005, "mean expansion-space length (assumed)", "m", 1e-5, 0.5),
    _P("cycle.displacer_stroke_ratio", "float", 1.0, "expander stroke / compressor stroke (calibrated; nominal 1)",
       "", 1e-3, 100.0),
    _P("cycle.phase_angle_deg", "float", 90.0, "expansion-volume phase lead over compression (textbook 90 deg)",
       "deg", 1.0, 179.0),
    _P("cycle.gas_constant_j_per_mol_k", "float", 8.314462618, "molar gas constant R", "J/(mol K)", 8.0, 8.7),
    _P("cycle.gas_cp_j_per_mol_k", "float", 20.786, "helium molar heat capacity at constant pressure",
       "J/(mol K)", 1.0, 100.0),
    # --- regenerator, eqs 4-6, 8-10 ---------------------------------------------------------------------------
    _P("regenerator.effectiveness", "float", 0.98, "regenerator effectiveness epsilon (paper: 0.98)", "", 0.0, 1.0),
    _P("regenerator.effectiveness_model", "str", "constant", "constant: eps = effectiveness; ntu: eps = NTU/(1+NTU) "
       "from the film conductance and the shuttled charge", "", choices=("constant", "ntu")),
    _P("regenerator.film_conductance_w_per_k", "float", 50.0, "matrix-gas film conductance hA (ntu model)", "W/K",
       1e-3, 1e6),
    _P("regenerator.porosity", "float", 0.6, "void fraction of the cold finger holding gas (assumed)", "", 0.01,
       0.99),
    _P("regenerator.matrix_heat_capacity_j_per_k", "float", 20.0, "matrix heat capacity M_r*C_pr (assumed)",
       "J/K", 1e-3, 1e5),
    # --- cold tip, eq 7 --------------------------------------------------------------------------------------
    _P("cold_tip.heat_capacity_j_per_k", "float", 3.0, "effective cold-tip heat capacity (calibrated)", "J/K",
       1e-3, 1e5),
    _P("cold_tip.mount_heat_capacity_j_per_k", "float", 0.0, "heat capacity of the cold-finger / detector-mount "
       "node that carries the detector and the diode (0 = single node: mount = tip)", "J/K", 0.0, 1e5),
    _P("cold_tip.mount_conductance_w_per_k", "float", 1.0, "conductance between the expansion-space tip node and "
       "the mount node", "W/K", 1e-4, 1e4),
    _P("cold_tip.h_w_per_m2_k", "float", 50.481, "base-load convection coefficient h (paper: 50.481)",
       "W/(m^2 K)", 0.0, 1e4),
    _P("cold_tip.leak_area_m2", "float", 1.6e-4, "effective base-load area A_s (calibrated; nominal pi*d*L)",
       "m^2", 0.0, 10.0),
    _P("cold_tip.leak_model", "str", "linear", "base load: linear = h A_s (T_ab - T_E) (paper eq 7); radiation = "
       "sigma eps_A (T_ab^4 - T_E^4) (vacuum dewar)", "", choices=("linear", "radiation")),
    _P("cold_tip.radiation_emissivity_area_m2", "float", 2.0e-3, "effective emissivity x cold area eps*A of the "
       "radiative base load (radiation model; calibrated)", "m^2", 0.0, 1.0),
    _P("cold_tip.ambient_k", "float", 300.0, "ambient / base-load temperature T_ab (paper: 300 K)", "K", 1.0, 500.0),
    _P("cold_tip.initial_k", "float", 300.0, "cold-tip temperature at start", "K", 1.0, 500.0),
    # --- hot tip, eq 3 ---------------------------------------------------------------------------------------
    _P("hot_tip.rejection_conductance_w_per_k", "float", 2.0, "hot end to sink conductance (assumed)", "W/K",
       1e-3, 1e4),
    _P("hot_tip.heat_capacity_j_per_k", "float", 50.0, "hot-end heat capacity (assumed)", "J/K", 1e-3, 1e6),
    # --- diode sensor ----------------------------------------------------------------------------------------
    _P("sensor.mount_time_constant_s", "float", 3.0, "diode mount thermal time constant (assumed)", "s", 0.0,
       600.0),
    _P("sensor.excitation_a", "float", 1.0e-5, "diode excitation current (DT-670 curve: 10 uA)", "A", 1e-7, 1e-3),
    _P("sensor.curve_file", "str", "dt670_curve.csv", "DT-670 curve points in config/", ""),
    _P("sensor.noise_enabled", "bool", True, "add readout voltage noise", ""),
    _P("sensor.noise_rms_v", "float", 2.0e-5, "readout voltage noise, rms", "V", 0.0, 0.1),
    _P("sensor.adc_bits", "int", 16, "ADC resolution (0 = no quantisation)", "bit", 0, 32),
    _P("sensor.adc_full_scale_v", "float", 2.0, "ADC input range [0, full scale]", "V", 0.1, 20.0),
    _P("sensor.seed", "int", 670, "seed of the sensor noise generator", "", 0, 2**31 - 1),
    # --- numerics --------------------------------------------------------------------------------------------
    _P("simulation.max_step_s", "float", 0.6, "largest fast-path (ETDRK4) sub-step", "s", 1e-3, 10.0),
    _P("simulation.max_dt_s", "float", 3600.0, "largest accepted advance() interval", "s", 1e-3, 1e6),
    # --- validation protocol (how the paper's experiments are re-run) ------------------------------------------
    _P("validation.cooldown_input_power_w", "float", 7.27, "cool-down input power (paper Fig. 7: 7.27 W)", "W",
       0.1, 100.0),
    _P("validation.cooldown_band_k", "float", 1.0, "cool-down ends within this of the final temperature", "K",
       0.01, 50.0),
    _P("validation.pulse_duration_s", "float", 45.0, "load-pulse duration (paper Table 2: 45 s)", "s", 0.1, 1e4),
)

#: Parameters written by ``scripts/calibrate_plant.py`` (dotted name -> nominal value or None if not given).
CALIBRATED: dict[str, float | None] = {
    "motor.coil_length_m": None,
    "cycle.compressor_bore_m": None,
    "cold_tip.radiation_emissivity_area_m2": None,
    "regenerator.film_conductance_w_per_k": None,
    "cold_tip.heat_capacity_j_per_k": None,
    "motor.coil_resistance_ohm": None,
    "cold_tip.mount_heat_capacity_j_per_k": None,
    "cold_tip.mount_conductance_w_per_k": None,
}
"""(``cold_tip.leak_area_m2``, nominal ``pi d L`` = 3.349e-3 m^2, is the base-load shaper of the ``linear`` model.)"""


def plant_section(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The flat dotted ``plant_simulator: ros__parameters`` of a params file without the node-shell keys.

    Keys starting with one of :data:`FOREIGN_PREFIXES` and ``use_sim_time`` are dropped; everything else is
    returned for validation against :data:`PLANT_PARAMS` (so an unknown physics key is still refused).
    """
    data = read_yaml(path)
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping of node names, got {type(data).__name__}")
    section = data.get(NODE_NAME, data.get("/" + NODE_NAME, data.get("/**")))
    if not isinstance(section, dict) or not isinstance(section.get("ros__parameters"), dict):
        raise ConfigError(f"{path}: no '{NODE_NAME}: ros__parameters:' mapping")
    flat = flatten(section["ros__parameters"])
    return {k: v for k, v in flat.items() if k != "use_sim_time" and not k.startswith(FOREIGN_PREFIXES)}


def _attr(name: str) -> str:
    return name.replace(".", "__")


@dataclass(frozen=True)
class PlantParams:
    """Validated plant parameters. Attribute names are the dotted names with ``.`` replaced by ``__``.

    Build with :meth:`from_dict` (flat dotted dict, every key required) or :meth:`load` (params file).
    """

    motor__moving_mass_kg: float
    motor__damping_n_s_per_m: float
    motor__spring_n_per_m: float
    motor__flux_density_t: float
    motor__coil_length_m: float
    motor__coil_resistance_ohm: float
    drive__frequency_hz: float
    drive__max_current_a: float
    drive__max_load_w: float
    drive__max_stroke_m: float
    cycle__charge_pressure_pa: float
    cycle__charge_temperature_k: float
    cycle__compressor_bore_m: float
    cycle__compressor_length_m: float
    cycle__compression_gap_m: float
    cycle__expander_length_m: float
    cycle__expander_diameter_m: float
    cycle__expansion_gap_m: float
    cycle__displacer_stroke_ratio: float
    cycle__phase_angle_deg: float
    cycle__gas_constant_j_per_mol_k: float
    cycle__gas_cp_j_per_mol_k: float
    regenerator__effectiveness: float
    regenerator__effectiveness_model: str
    regenerator__film_conductance_w_per_k: float
    regenerator__porosity: float
    regenerator__matrix_heat_capacity_j_per_k: float
    cold_tip__heat_capacity_j_per_k: float
    cold_tip__mount_heat_capacity_j_per_k: float
    cold_tip__mount_conductance_w_per_k: float
    cold_tip__h_w_per_m2_k: float
    cold_tip__leak_area_m2: float
    cold_tip__leak_model: str
    cold_tip__radiation_emissivity_area_m2: float
    cold_tip__ambient_k: float
    cold_tip__initial_k: float
    hot_tip__rejection_conductance_w_per_k: float
    hot_tip__heat_capacity_j_per_k: float
    sensor__mount_time_constant_s: float
    sensor__excitation_a: float
    sensor__curve_file: str
    sensor__noise_enabled: bool
    sensor__noise_rms_v: float
    sensor__adc_bits: int
    sensor__adc_full_scale_v: float
    sensor__seed: int
    simulation__max_step_s: float
    simulation__max_dt_s: float
    validation__cooldown_input_power_w: float
    validation__cooldown_band_k: float
    validation__pulse_duration_s: float

    @classmethod
    def from_dict(cls, flat: dict[str, Any], *, require_all: bool = True) -> PlantParams:
        """Validate a flat dotted dict against :data:`PLANT_PARAMS` (ConfigError/RangeError naming the key)."""
        checked = validate_params(flat, PLANT_PARAMS, require_all=require_all, where="plant parameters")
        return cls(**{_attr(k): v for k, v in checked.items()})

    @classmethod
    def load(cls, path: str | os.PathLike[str] | None = None) -> PlantParams:
        """Read node ``plant_simulator`` from a params file (default: the shipped ``config/plant.yaml``)."""
        path = config_path("plant.yaml") if path is None else path
        checked = validate_params(plant_section(path), PLANT_PARAMS, where=str(path))
        return cls(**{_attr(k): v for k, v in checked.items()})

    @classmethod
    def defaults(cls) -> PlantParams:
        """The code defaults (uncalibrated; for tests of the physics only)."""
        return cls.from_dict({s.name: s.default for s in PLANT_PARAMS})

    def to_dict(self) -> dict[str, Any]:
        """Flat dotted dict (the inverse of :meth:`from_dict`)."""
        return {f.name.replace("__", "."): getattr(self, f.name) for f in fields(self)}

    def with_values(self, **dotted: Any) -> PlantParams:
        """A validated copy with some values changed; keys are dotted names given with ``__`` for ``.``."""
        flat = self.to_dict()
        for k, v in dotted.items():
            flat[k.replace("__", ".")] = v
        return PlantParams.from_dict(flat)

    def replace_unchecked(self, **attrs: Any) -> PlantParams:
        """A copy with attributes changed without validation (for the optimiser's inner loop)."""
        return replace(self, **attrs)
