"""`hexarotor survival`: one fault flown many times per allocation (shifted starts or seeds), counted right."""

import json
import math
from dataclasses import replace
from pathlib import Path

import pytest

from hexarotor.cli import main
from hexarotor.scenario import load_scenario
from hexarotor.survival import START_STEP, Survival, check_variation, tally, variant

# Rotor 1 at Λ = 0.5 from 0.5 s at hover: the nominal allocation drifts 0.21 m, the oracle 5.5 mm (measured), so with
# a divergence limit of 5 cm the nominal allocation diverges on every variant and the oracle on none.
KNOWN = """name = "survival_known"
duration = 1.5
[reference]
type = "hover"
position = [0.0, 0.0, 0.0]
[allocation]
type = "nominal"
[simulation]
divergence_limit = 0.05
[[faults]]
rotors = [1]
effectiveness = [0.5]
start = 0.5
"""


def scenario_file(tmp_path: Path, text: str = KNOWN) -> Path:
    path = tmp_path / "known.toml"
    path.write_text(text, encoding="utf-8")
    return path


def test_variants_shift_every_fault_or_change_only_the_seed() -> None:
    scenario = load_scenario("circle_fault")
    assert variant(scenario, 0, "starts") is scenario and variant(scenario, 0, "seeds") is scenario
    shifted = variant(scenario, 3, "starts", 0.01)
    (before,), (after,) = scenario.faults.faults, shifted.faults.faults
    assert after.start == before.start + 0.03 and after.end == before.end + 0.03  # inf stays inf
    assert replace(after, start=before.start, end=before.end) == before
    assert replace(shifted, faults=scenario.faults) == scenario  # nothing else changed
    assert math.isclose(shifted.faults.first_start, 12.03)
    seeds = [variant(scenario, k, "seeds").seed for k in range(1, 6)]
    assert len(set(seeds) | {scenario.seed}) == 6 and seeds == [variant(scenario, k, "seeds").seed for k in range(1, 6)]
    assert replace(variant(scenario, 2, "seeds"), seed=scenario.seed) == scenario
    with pytest.raises(ValueError, match="vary must be one of starts, seeds"):
        variant(scenario, 1, "phases")


def test_tally_reads_allocation_major_statuses() -> None:
    statuses = ["completed", "diverged", "diverged", "diverged", "completed", "completed"]
    nominal, robust = tally(["nominal", "robust"], statuses, 3)
    assert nominal == Survival("nominal", 3, (1, 2)) and robust == Survival("robust", 3, (0,))
    rate = robust.to_json()["survived"]
    assert rate["value"] == pytest.approx(2 / 3) and 0.0 < rate["low"] < 2 / 3 < rate["high"] < 1.0


def test_a_variation_that_cannot_be_flown_is_refused() -> None:
    scenario = load_scenario("circle_fault")  # one fault at 12 s
    assert check_variation(scenario, 24, "starts", START_STEP) is None
    assert "must be 1 to 1000" in check_variation(scenario, 0, "starts", START_STEP)
    assert "must be 1 to 1000" in check_variation(scenario, 1001, "seeds", START_STEP)
    assert "positive number of seconds" in check_variation(scenario, 4, "starts", -0.01)
    assert "positive number of seconds" in check_variation(scenario, 4, "starts", float("nan"))
    assert "not before the flight's end" in check_variation(scenario, 4, "starts", 20.0)
    assert "has no faults" in check_variation(load_scenario("hover"), 4, "starts", START_STEP)
    assert check_variation(load_scenario("hover"), 4, "seeds", START_STEP) is None


def test_survival_counts_each_allocation_over_shifted_starts(tmp_path: Path,
                                                             capsys: pytest.CaptureFixture) -> None:
    path = scenario_file(tmp_path)
    assert main(["survival", str(path), "--allocations", "nominal,oracle", "--flights", "4", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    nominal, oracle = report["allocations"]
    assert (report["vary"], report["flights_per_allocation"], report["start_step_s"]) == ("starts", 4, START_STEP)
    assert nominal["allocation"] == "nominal" and nominal["diverged"] == [0, 1, 2, 3]
    assert oracle["allocation"] == "oracle" and oracle["diverged"] == []
    assert nominal["survived"]["value"] == 0.0 and oracle["survived"]["value"] == 1.0
    assert main(["survival", str(path), "--allocations", "oracle", "--flights", "2", "--vary", "seeds"]) == 0
    out = capsys.readouterr().out
    assert "2 seeds" in out and "| oracle | 2 | 0 | 100.0 % [" in out


def exit_code(arguments: list[str]) -> int:
    """main's exit code, also when argparse exits (an invalid choice)."""
    try:
        return main(arguments)
    except SystemExit as stop:
        return int(stop.code)


@pytest.mark.parametrize(("arguments", "message"), [
    (["--flights", "0"], "--flights: must be 1 to 1000, got 0"),
    (["--start-step", "2"], "--start-step: the last variant's fault would start at 58 s"),
    (["--allocations", "nominal,wrong"], "--allocations: unknown wrong"),
    (["--vary", "phases"], "invalid choice: 'phases'"),
])
def test_bad_survival_arguments_are_one_line_errors(capsys: pytest.CaptureFixture, arguments: list[str],
                                                    message: str) -> None:
    assert exit_code(["survival", "circle_fault", *arguments]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err
