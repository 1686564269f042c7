"""The plain-Python path: a controller and an allocator written in NumPy (no numba) register and fly, the batch
then running in the interpreter; and every shipped numba kernel equals its own Python function on random inputs,
so the two languages of a stage can never disagree."""

import numpy as np
import pytest
from conftest import KeepLog, scenario_from

from hexarotor.controllers.numpy_examples import PdNumpyController, PinvNumpyAllocator
from hexarotor.engine import BatchFlight
from hexarotor.plugins import registry
from hexarotor.plugins.registry import Plugin, plugins, register
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.schema import Field

HOVER = """
duration = {duration}
[initial]
position = [0.3, -0.2, 0.6]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[controller]
type = "{controller}"
[allocation]
type = "{allocation}"
[vehicle]
airframe = "{airframe}"
"""


@pytest.fixture
def registered(monkeypatch: pytest.MonkeyPatch) -> None:
    """The two NumPy examples registered as a user's module would (docs/architecture.md), for this test only."""
    for stage in ("controller", "allocation"):
        monkeypatch.setitem(registry._REGISTRY, stage, plugins(stage))  # a copy: restored after the test
    def pd(v, c) -> PdNumpyController:
        return PdNumpyController(c.vehicle.mass, c.vehicle.inertia, c.vehicle.gravity, v["position_stiffness"])

    register(Plugin("controller", "pd_numpy", "a PD law in NumPy", pd,
                    {"position_stiffness": Field("number", default=4.0, low=0.0, low_open=True, doc="k_p (1/s²)")}))
    register(Plugin("allocation", "pinv_numpy", "λ = B⁺W in NumPy",
                    lambda v, c: PinvNumpyAllocator(c.vehicle.allocation_matrix)))


def fly(text: str):
    simulation = build_simulation(scenario_from(text))
    keep = KeepLog()
    result = simulation.run([keep])
    return simulation, result, keep.log


@pytest.mark.parametrize("airframe", ["thesis_hexarotor", "tilted_octorotor"])
def test_a_numpy_controller_and_allocator_fly_in_the_interpreter(registered: None, airframe: str) -> None:
    simulation, result, log = fly(HOVER.format(duration=6.0, controller="pd_numpy", allocation="pinv_numpy",
                                               airframe=airframe))
    assert result.status == "completed" and result.steps == 6000
    batch = BatchFlight([simulation])
    assert not batch.compiled and not hasattr(batch.kernels.step_batch, "py_func")  # really the interpreter
    # The PD law brings the vehicle from 0.45 m away to its set point; the error columns are the law's own.
    assert np.linalg.norm(log.position_error[0]) > 0.4 and np.linalg.norm(log.position_error[-1]) < 1e-3
    assert log.layout.error_fields == (("position_error", 3), ("attitude_error", 3))
    # The NumPy allocation is the nominal one: the same flight with the compiled nominal allocator.
    _, _, nominal = fly(HOVER.format(duration=6.0, controller="pd_numpy", allocation="nominal", airframe=airframe))
    np.testing.assert_allclose(log.position, nominal.position, atol=1e-9)
    np.testing.assert_allclose(log.thrust_command, nominal.thrust_command, atol=1e-8)


def test_a_shipped_flight_in_the_interpreter_is_the_compiled_flight(monkeypatch: pytest.MonkeyPatch) -> None:
    """The generated step kernel run by the interpreter (every stage through its Python function) flies the same
    flight as the compiled one: the plain-Python path is the engine, not a second implementation of it."""
    from hexarotor.controllers.kernel import KernelSpec

    text = HOVER.format(duration=0.3, controller="backstepping", allocation="adaptive", airframe="tilted_octorotor")
    _, _, compiled = fly(text)
    monkeypatch.setattr(KernelSpec, "compiled", property(lambda self: False))
    simulation, result, interpreted = fly(text)
    assert not BatchFlight([simulation]).compiled and result.steps == 300
    np.testing.assert_allclose(interpreted.data, compiled.data, rtol=1e-12, atol=1e-12)


RNG = np.random.default_rng(3)


def shipped_specs():
    """Every shipped controller's and allocator's kernel, built for the thesis hexarotor and the octorotor, and
    for the x500 those that fly only a PX4 mixer's geometry (px4, px4_mixer); each plug-in at least once."""
    from hexarotor.plugins.registry import BuildContext, OptionError, options_for, plugin
    from hexarotor.vehicle import read_vehicle
    from hexarotor.vehicle.airframe import load_airframe
    from hexarotor.vehicle.model import VehicleOverrides, build_model

    specs, built_once = [], set()
    for airframe in ("thesis_hexarotor", "tilted_octorotor", "x500"):
        vehicle = read_vehicle(build_model(VehicleOverrides(), load_airframe(airframe)))
        context = BuildContext(vehicle, 0.001)
        for stage in ("controller", "allocation"):
            for name in plugins(stage):
                if airframe == "x500" and name not in ("px4", "px4_mixer"):
                    continue
                try:
                    built = plugin(stage, name).build(options_for(stage, name, {}), context)
                except OptionError:  # a plug-in that refuses this vehicle (px4 on a hexarotor)
                    continue
                built_once.add((stage, name))
                specs.append(pytest.param(stage, built.kernel(), vehicle.rotor_count,
                                          getattr(built, "error_fields", ()), id=f"{airframe}-{name}"))
    missing = {(stage, name) for stage in ("controller", "allocation") for name in plugins(stage)} - built_once
    assert not missing, missing
    return specs


def outputs_of(function, stage: str, spec, inputs: dict, rotors: int, error_fields) -> np.ndarray:
    """Everything one kernel writes for `inputs` (three steps for an allocator: its state must evolve alike)."""
    from hexarotor.controllers.kinematics import rotation_from_euler

    p, state, measured = spec.parameters.copy(), spec.state.copy(), inputs["measured"]
    if stage == "controller":
        rotation = np.empty((3, 3))
        rotation_from_euler(measured[6:9], rotation)
        wrench, xi = np.empty(6), np.empty(6)
        errors = np.empty(sum(width for _, width in error_fields))
        v0 = function(measured, rotation, inputs["reference"], p, wrench, xi, errors)
        return np.concatenate([wrench, xi, errors, [v0]])
    thrust, estimate = np.empty(rotors), np.empty(rotors)
    for step in range(3):
        function(inputs["wrench"], inputs["xi"], 0.001 * (step + 1), p, state, inputs["effectiveness"], measured,
                 thrust, estimate)
    return np.concatenate([thrust, estimate, state, p])


@pytest.mark.parametrize(("stage", "spec", "rotors", "error_fields"), shipped_specs())
def test_every_shipped_kernel_equals_its_python_twin(stage: str, spec, rotors: int, error_fields) -> None:
    for _ in range(20):
        inputs = {
            "measured": RNG.normal(size=12) * np.array([1, 1, 1, 1, 1, 1, 0.4, 0.4, 2, 1, 1, 1]),
            "reference": RNG.normal(size=33),
            "wrench": np.array([0, 0, 20.0, 0, 0, 0]) + RNG.normal(size=6),
            "xi": RNG.normal(size=6),
            "effectiveness": RNG.uniform(0.3, 1.0, rotors),
        }
        compiled = outputs_of(spec.function, stage, spec, inputs, rotors, error_fields)
        python = outputs_of(spec.function.py_func, stage, spec, inputs, rotors, error_fields)
        np.testing.assert_allclose(python, compiled, rtol=1e-12, atol=1e-12, equal_nan=True)
