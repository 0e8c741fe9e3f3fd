"""Multi-scenario configs shared by the scenario tests."""

import yaml

from longjump_ocp.config import from_dict
from longjump_ocp.ocp.design import parse_scenarios

#: Two speeds, R_A shared, alpha0 per speed, tendon strain <= 8 %: small enough to solve in seconds.
SMALL = """
touchdown: {speed: 9.0, vertical_speed: 0.0}
optimize:
  decision:
    touchdown.angle_of_attack: {min: 40, max: 89, guess: 60}
    muscle.area_ratio: {min: 20, max: 1000, guess: 100}
  max_tendon_strain: 0.08
  intervals: 16
  sweep_guess: 5
  refine_check: false
scenarios:
  shared: [muscle.area_ratio]
  cases:
    - {name: slow, set: {touchdown.speed: 8}}
    - {name: fast, set: {touchdown.speed: 10}, weight: 3}
"""


def read(text: str):
    """The model config and the YAML document of a config's ``text``."""
    doc = yaml.safe_load(text)
    return from_dict({k: v for k, v in doc.items() if k not in ("optimize", "scenarios")}), doc


def design_of(text: str = SMALL):
    """The model config and the ScenarioProblem of a config's ``text``."""
    cfg, doc = read(text)
    return cfg, parse_scenarios(doc["scenarios"], doc["optimize"], cfg)
