"""Every shipped scenario with every allocator gives the metrics recorded in tests/data/reference_metrics.json
(produced before the batched engine replaced the single-vehicle loop) to 1e-9 relative (1e-12 absolute for
figures that are zero but for round-off): the safety net for rewrites of the engine. Regenerate the table only
for a deliberate change of behaviour, and say so."""

import json
import math
from pathlib import Path

import pytest

from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import load_scenario

TABLE = json.loads((Path(__file__).parent / "data" / "reference_metrics.json").read_text())["runs"]


def assert_close(actual: object, expected: object, where: str) -> None:
    if isinstance(expected, dict):
        # Every metric of the table, unchanged; metrics added since (e.g. recovery_time_s) are tested elsewhere.
        assert isinstance(actual, dict) and expected.keys() <= actual.keys(), where
        for key in expected:
            assert_close(actual[key], expected[key], f"{where}.{key}")
    elif isinstance(expected, list):
        assert isinstance(actual, list) and len(actual) == len(expected), where
        for i, (a, e) in enumerate(zip(actual, expected, strict=True)):
            assert_close(a, e, f"{where}[{i}]")
    elif expected is None or isinstance(expected, str):
        assert actual == expected, where
    else:
        assert isinstance(actual, int | float), where
        if math.isnan(expected):
            assert math.isnan(actual), where
        else:
            # 1e-12 absolute: metrics that are zero but for round-off (a hover's attitude RMS, ≈1e-14 deg) differ
            # in their round-off only when a summation or the angle wrapping changes.
            assert actual == pytest.approx(expected, rel=1e-9, abs=1e-12), where


@pytest.mark.parametrize("run", sorted(TABLE))
def test_metrics_equal_the_table_from_before_the_rewrite(run: str) -> None:
    name, allocation = run.split("/")
    result = build_simulation(load_scenario(name).with_allocation(allocation)).run()
    expected = TABLE[run]
    assert (result.status, result.steps) == (expected["status"], expected["steps"])
    assert_close(result.metrics.to_json(), expected["metrics"], run)
