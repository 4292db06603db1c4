"""The shipped flight campaign names real parameters of the flight system with sane ranges
(it runs with issue 12's `quadfmu campaign`)."""

from __future__ import annotations

from pathlib import Path

import tomllib

from quadfmu.models.scenario import flight_scenario

SPEC = Path(__file__).resolve().parents[2] / "campaigns" / "flight_figure8.toml"


def test_flight_campaign_names_real_parameters():
    spec = tomllib.loads(SPEC.read_text())
    assert spec["campaign"]["system"] == "ssp/quadrotor_flight.ssp"
    known = flight_scenario().parameters()
    sc = flight_scenario().with_overrides(spec["fixed"])
    assert sc.position.mission == 2
    for name, dist in spec["parameters"].items():
        assert name in known, name
        if dist["dist"] == "uniform":
            assert dist["low"] < known[name] < dist["high"], name
            flight_scenario().with_overrides({name: dist["low"]})  # a valid value at both ends
            flight_scenario().with_overrides({name: dist["high"]})
