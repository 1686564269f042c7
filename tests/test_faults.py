"""Fault schedules: timing of abrupt, ramped and ending faults against the effectiveness MuJoCo applies."""

import numpy as np
import pytest
from conftest import KeepLog, scenario_from

from hexarotor.faults.schedule import Fault, FaultSchedule
from hexarotor.scenario.build import build_simulation

SCENARIO = """
duration = 3.0
[vehicle]
motor_time_constant = 0.0
thrust_limits = false
[initial]
position = [0.0, 0.0, 1.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[allocation]
type = "nominal"
[[faults]]    # abrupt on rotor 2
rotors = [2]
effectiveness = 0.6
start = 0.5
[[faults]]    # ramped on rotor 3, then recovers
rotors = [3]
effectiveness = 0.4
start = 1.0
ramp = 0.5
end = 2.0
[[faults]]    # overlaps the first one: effects multiply
rotors = [2, 5]
effectiveness = [0.5, 0.9]
start = 2.5
"""


def expected(t: float) -> np.ndarray:
    value = np.ones(6)
    if t >= 0.5:
        value[1] = 0.6
    if 1.0 <= t < 2.0:
        value[2] = 1.0 - 0.6 * min((t - 1.0) / 0.5, 1.0)
    if t >= 2.5:
        value[1] *= 0.5
        value[4] = 0.9
    return value


def test_schedule_timing_matches_what_mujoco_applies() -> None:
    keep = KeepLog()
    result = build_simulation(scenario_from(SCENARIO)).run([keep])
    assert result.status == "completed"
    log = keep.log
    applied = log.thrust_delivered / log.thrust_command  # MuJoCo's actuator force per newton commanded
    wanted = np.array([expected(t) for t in log.time])
    np.testing.assert_allclose(applied, wanted, atol=1e-12)
    np.testing.assert_allclose(log.effectiveness, wanted, atol=1e-12)
    kinds = [(e.time_s, e.kind) for e in result.events if e.kind.startswith("fault")]
    assert kinds == [(0.5, "fault_start"), (1.0, "fault_start"), (1.5, "fault_ramp_end"), (2.0, "fault_recovery"),
                     (2.5, "fault_start")]


def test_effectiveness_scales_drag_torque_and_caps_a_weak_rotor() -> None:
    # With thrust limits, a rotor at Λ = 0.5 commanded beyond T_max delivers 0.5 · T_max.
    from hexarotor.vehicle import read_vehicle
    from hexarotor.vehicle.model import VehicleOverrides, build_model

    model = build_model(VehicleOverrides(motor_time_constant=0.0))
    vehicle = read_vehicle(model)
    import mujoco

    data = mujoco.MjData(model)
    effectiveness = FaultSchedule.of([Fault((1,), (0.5,), 0.0)]).effectiveness(0.0)
    model.actuator_gainprm[vehicle.actuator_ids, 0] = effectiveness  # as the engine injects it
    data.ctrl[0] = 25.0
    mujoco.mj_forward(model, data)
    assert data.actuator_force[0] == pytest.approx(0.5 * vehicle.thrust_max[0])


def test_fault_validation() -> None:
    with pytest.raises(ValueError, match="rotor 7 does not exist: the vehicle has 6 rotors"):
        FaultSchedule.of([Fault((7,), (0.5,), 1.0)])
    FaultSchedule.of([Fault((7,), (0.5,), 1.0)], rotor_count=8)  # an octorotor has a rotor 7
    with pytest.raises(ValueError):
        Fault((0,), (0.5,), 1.0)
    with pytest.raises(ValueError):
        Fault((1,), (1.5,), 1.0)
    with pytest.raises(ValueError):
        Fault((1,), (0.5,), 1.0, ramp=1.0, end=1.5)


def test_the_fault_kernel_of_no_fault_writes_what_the_schedule_gives() -> None:
    """The kernel's short cut for a vehicle without faults writes Λ = 1, no offset and healthy motors over whatever
    the rows held, exactly what effectiveness_at gives for an empty table."""
    from hexarotor.faults.schedule import fault_kernel
    from hexarotor.physics.rotors import MOTOR_FAULTS, motor_fault_defaults

    for rotors in (4, 6, 8):
        empty = FaultSchedule.of([], rotors)
        out, offset, motor = np.full(rotors, 7.0), np.full(rotors, 7.0), np.full(MOTOR_FAULTS * rotors, 7.0)
        fault_kernel(1.5, empty.kernel_parameters(), out, offset, motor)
        expected_out, expected_offset = empty.effectiveness_and_offset(1.5)
        assert np.array_equal(out, expected_out) and np.array_equal(offset, expected_offset)
        assert np.array_equal(motor, empty.motor_faults(1.5).ravel())
        assert np.array_equal(motor, motor_fault_defaults(rotors))
