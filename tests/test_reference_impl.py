"""The independent reference integrator reproduces MODEL.md's figures for the Fig. 2 defaults."""

import importlib
import math
import sys
from pathlib import Path

import pytest

# Import by path so this works whether or not tests/ is a package, without an E402 exemption.
sys.path.insert(0, str(Path(__file__).parent))
reference_jump = importlib.import_module("reference_impl").reference_jump


@pytest.fixture(scope="module")
def jump() -> dict:
    """One default run (LSODA, rtol 1e-10), shared by the checks below."""
    return reference_jump()


def test_takeoff_by_tendon_slack(jump):
    assert jump["status"] == "takeoff"
    assert jump["ending"] == "tendon_slack"


def test_distance(jump):
    assert jump["distance"] == pytest.approx(6.194, rel=1e-3)  # [m]
    assert jump["distance"] == pytest.approx(jump["x_E"] + jump["flight_distance"], abs=1e-12)


def test_takeoff_angle(jump):
    assert jump["takeoff_angle_deg"] == pytest.approx(12.83, abs=0.05)
    assert math.degrees(math.atan2(jump["vy_E"], jump["vx_E"])) == pytest.approx(
        jump["takeoff_angle_deg"])


def test_energy_ratio(jump):
    assert jump["energy_ratio"] == pytest.approx(0.9292, abs=5e-4)


def test_contact_time(jump):
    assert jump["contact_time"] == pytest.approx(0.1081, abs=2e-4)  # [s]


def test_peak_grf(jump):
    assert jump["peak_grf"] == pytest.approx(4640.0, rel=5e-3)  # [N]
