"""The allocators that estimate from the measured state: the observed wrench equals what MuJoCo applied; RLS
converges to a constant Λ with exact and with noisy sensors; detection-and-isolation fires within its stated delay
on a total loss, names the right rotor, ignores a partial fault and stays silent in healthy noisy flight."""

import numpy as np
import pytest
from conftest import KeepLog, scenario_from

from hexarotor.controllers.allocation.wrench_observer import (
    command_at,
    motor_filtered_at,
    observe_wrench,
    observer_parameters,
    observer_state_size,
)
from hexarotor.scenario.build import build_simulation

NOISE = """
[sensors]
position_noise_std = 0.01
velocity_noise_std = 0.05
attitude_noise_std_deg = 0.5
angular_velocity_noise_std = 0.02
"""


def circle(allocation: str, faults: str, duration: float = 20.0, noisy: bool = False, seed: int = 0) -> str:
    return f"""
duration = {duration}
[simulation]
seed = {seed}
[reference]
type = "circle"
[allocation]
type = "{allocation}"
{NOISE if noisy else ""}
{faults}
"""


def fault(rotors, effectiveness, start: float = 8.0) -> str:
    values = [float(e) for e in effectiveness]
    return f"[[faults]]\nrotors = {list(rotors)}\neffectiveness = {values}\nstart = {start}\n"


def fly(text: str):
    simulation = build_simulation(scenario_from(text))
    keep = KeepLog()
    result = simulation.run([keep])
    return simulation, result, keep


def test_the_observed_wrench_is_the_wrench_mujoco_applied() -> None:
    """Fed the exact state of a flight with ideal actuators, y − B diag(H[u]) Λ is the filter's lag only: below
    2 % of the wrench once the filter has settled (the flight's own delivered-wrench column is the truth)."""
    text = circle("nominal", fault(range(1, 7), (0.7, 0.8, 0.65, 0.75, 0.85, 0.7), start=2.0), duration=6.0)
    text += "[vehicle]\nmotor_time_constant = 0.0\nthrust_limits = false\n"
    simulation, _, keep = fly(text)
    log = keep.log
    vehicle = simulation.vehicle
    p = observer_parameters(vehicle.mass, vehicle.inertia, vehicle.gravity, 0.005, np.zeros(6))
    s = np.zeros(observer_state_size(6))
    worst = 0.0
    for k in range(log.time.size - 1):
        # the command the rotors flew during the last step
        s[command_at(6):command_at(6) + 6] = log.thrust_command[k - 1] if k else 0.0
        measured = np.concatenate([log.position[k], log.velocity[k], log.attitude[k], log.angular_velocity[k]])
        produced = np.array(observe_wrench(simulation.control_period, p, s, measured, 6))
        filtered = s[motor_filtered_at(6):motor_filtered_at(6) + 6]
        predicted = vehicle.allocation_matrix @ (filtered * log.effectiveness[k])
        if log.time[k] > 2.1 or 0.1 < log.time[k] < 1.9:
            worst = max(worst, np.abs(produced - predicted).max() / np.abs(predicted).max())
    assert worst < 0.02, worst


@pytest.mark.parametrize("noisy", [False, True])
def test_rls_converges_to_a_constant_effectiveness(noisy: bool) -> None:
    """Measured: the largest error over the last 5 s is 2e-5 with exact sensors and 0.014 with noisy ones (σ_v =
    0.05 m/s); before the fault Λ̂ = 1 within 3e-5 and 0.016."""
    truth = np.array([0.7, 0.8, 0.65, 0.75, 0.85, 0.7])
    _, result, keep = fly(circle("rls", fault(range(1, 7), truth), noisy=noisy))
    assert result.status == "completed"
    log = keep.log
    late = log.time > 15.0
    tolerance = 0.025 if noisy else 1e-4
    assert np.abs(log.effectiveness_estimate[late] - truth).max() < tolerance
    before = (log.time > 3.0) & (log.time < 8.0)
    assert np.abs(log.effectiveness_estimate[before] - 1.0).max() < tolerance


def isolations(result):
    return [e for e in result.events if e.kind == "rotor_isolated"]


@pytest.mark.slow
@pytest.mark.parametrize("rotor", [1, 4])
def test_detection_fires_within_its_delay_on_a_total_loss_and_names_the_rotor(rotor: int) -> None:
    """Delay 0.1 s plus the observer's filter (τ = 0.05 s): measured 0.15 s after the loss; stated bound 0.25 s."""
    _, result, keep = fly(circle("fdi", fault([rotor], [0.0])))
    found = isolations(result)
    assert len(found) == 1 and found[0].message.startswith(f"rotor {rotor}:")
    assert 8.0 + 0.1 <= found[0].time_s <= 8.0 + 0.25
    lost = [e for e in result.events if e.kind == "rotor_lost"]
    assert len(lost) == 1 and lost[0].time_s == 8.0
    log = keep.log
    after = log.time > found[0].time_s + 0.01
    assert (log.effectiveness_estimate[after, rotor - 1] == 0.0).all()
    assert (log.thrust_command[after, rotor - 1] == 0.0).all()


@pytest.mark.slow
def test_detection_ignores_a_partial_fault_and_healthy_noisy_flight() -> None:
    for text in (circle("fdi", fault([2], [0.5])), circle("fdi", "", duration=30.0, noisy=True, seed=7)):
        _, result, keep = fly(text)
        assert result.status == "completed"
        assert not isolations(result)
        assert (keep.log.effectiveness_estimate == 1.0).all()
