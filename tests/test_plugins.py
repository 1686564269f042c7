"""The plug-in registry: a new plug-in is one registration away from being validated, documented and flown; the
disturbance stage moves the vehicle as F/m predicts; the oracle sees Λ however its simulation was built."""

from dataclasses import replace

import numpy as np
import pytest
from conftest import KeepLog, scenario_from
from numba import njit

from hexarotor.controllers.allocation import NominalAllocator, OracleAllocator
from hexarotor.controllers.allocation.base import no_energy
from hexarotor.controllers.allocation.nominal import nominal_kernel
from hexarotor.controllers.kernel import KernelSpec
from hexarotor.plugins import registry
from hexarotor.plugins.registry import Plugin, options_fields, plugins, register
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import parse_scenario
from hexarotor.scenario.schema import Field, ScenarioError
from hexarotor.scenario.schema_doc import stage_markdown

HOVER = """
duration = 0.2
[initial]
position = [0.0, 0.0, 1.0]
[reference]
type = "hover"
position = [0.0, 0.0, 1.0]
[allocation]
type = "nominal"
"""


@njit(cache=True)
def scaled_kernel(wrench, xi, dt, p, state, effectiveness, measured, thrust_out, estimate_out) -> None:
    """The allocation stage kernel of ScaledNominal: p = [factor, the nominal allocation's own row]."""
    nominal_kernel(wrench, xi, dt, p[1:], state, effectiveness, measured, thrust_out, estimate_out)
    for i in range(thrust_out.shape[0]):
        thrust_out[i] *= p[0]


class ScaledNominal(NominalAllocator):
    """A deliberately simple new allocator: nominal thrusts times a factor."""

    name = "scaled"

    def __init__(self, allocation_matrix: np.ndarray, factor: float) -> None:
        super().__init__(allocation_matrix)
        self.factor = factor

    def allocate(self, wrench_desired, adaptation_signal, dt, thrust_out, estimate_out) -> None:
        super().allocate(wrench_desired, adaptation_signal, dt, thrust_out, estimate_out)
        thrust_out *= self.factor

    def kernel(self) -> KernelSpec:
        parameters = np.concatenate([[self.factor], super().kernel().parameters])
        return KernelSpec(scaled_kernel, parameters, energy=no_energy)


@pytest.mark.slow
def test_a_new_plugin_is_one_registration(monkeypatch: pytest.MonkeyPatch) -> None:
    scaled = Plugin("allocation", "scaled", "nominal thrusts times a factor",
                    lambda v, context: ScaledNominal(context.vehicle.allocation_matrix, v["factor"]),
                    {"factor": Field("number", default=1.0, low=0.0, low_open=True, doc="thrust factor")})
    shipped = plugins("allocation")  # (loads the shipped plug-ins first)
    monkeypatch.setitem(registry._REGISTRY, "allocation", shipped)  # a copy: restored after the test
    register(scaled)
    # Validated: its key is accepted, typed and ranged; its name is a valid type.
    scenario = parse_scenario(HOVER.replace('"nominal"', '"scaled"\nfactor = 2.0'), "s.toml")
    assert scenario.allocation == "scaled" and scenario.allocation_options["factor"] == 2.0
    with pytest.raises(ScenarioError, match=r"allocation\.factor: -1\.0 is out of range; must be a number > 0"):
        parse_scenario(HOVER.replace('"nominal"', '"scaled"\nfactor = -1.0'), "s.toml")
    # Documented: the generated table has its row.
    assert '`"scaled"` | nominal thrusts times a factor | `factor` | a number > 0 | 1 | thrust factor' in (
        stage_markdown("allocation"))
    # Flown: twice the nominal thrust at the first step.
    keep = KeepLog()
    build_simulation(scenario).run([keep])
    nominal = KeepLog()
    build_simulation(scenario.with_allocation("nominal")).run([nominal])
    np.testing.assert_allclose(keep.log.thrust_command[0], 2.0 * nominal.log.thrust_command[0], rtol=1e-12)


def test_the_registry_refuses_ambiguity() -> None:
    existing = plugins("allocation")["adaptive"]
    keys = set(options_fields("allocation"))
    assert "gain" in keys
    with pytest.raises(ValueError, match="registered twice"):
        register(existing)
    clash = Plugin("allocation", "clash", "", lambda v, c: None, {"gain": Field("integer", default=1)})
    with pytest.raises(ValueError, match="means different things"):
        register(clash)
    with pytest.raises(ValueError, match="unknown stage"):
        register(Plugin("wind", "gusty", "", lambda v, c: None))
    assert "clash" not in plugins("allocation")
    assert set(options_fields("allocation")) == keys  # the refused plug-ins added no key


def disturbed(force: np.ndarray, torque: np.ndarray):
    text = HOVER + f"[disturbance]\ntype = \"constant\"\nforce = {force.tolist()}\ntorque = {torque.tolist()}\n"
    simulation = build_simulation(scenario_from(text))
    keep = KeepLog()
    simulation.run([keep])
    return simulation.vehicle, keep.log


@pytest.mark.slow
def test_a_constant_disturbance_accelerates_the_vehicle_by_f_over_m() -> None:
    # At hover equilibrium every error is zero, so the controller's wrench is exactly the hover wrench during the
    # first control step, and the external wrench alone accelerates the vehicle: a = F/m, ω̇ = J⁻¹τ.
    dt = 0.001
    force = np.array([0.6, -0.4, 0.3])
    vehicle, log = disturbed(force, np.zeros(3))
    np.testing.assert_allclose(log.velocity[1], force / vehicle.mass * dt, rtol=1e-9)
    np.testing.assert_allclose(log.position[1] - log.position[0], 0.5 * force / vehicle.mass * dt**2, rtol=1e-6)
    assert np.abs(log.angular_velocity[1]).max() < 1e-12
    torque = np.array([0.002, -0.001, 0.0005])
    vehicle, log = disturbed(np.zeros(3), torque)
    np.testing.assert_allclose(log.angular_velocity[1], np.linalg.solve(vehicle.inertia, torque) * dt, rtol=1e-6)
    # Without it the vehicle stays put.
    quiet = KeepLog()
    build_simulation(scenario_from(HOVER)).run([quiet])
    assert np.abs(quiet.log.velocity).max() < 1e-12


def test_the_oracle_sees_the_fault_when_its_simulation_is_built_by_hand() -> None:
    text = HOVER.replace('"nominal"', '"oracle"') + ('[vehicle]\nmotor_time_constant = 0.0\n[[faults]]\n'
                                                    'rotors = [2]\neffectiveness = 0.5\nstart = 0.1\n')
    simulation = build_simulation(scenario_from(text))
    by_hand = replace(simulation, allocator=OracleAllocator(simulation.vehicle.allocation_matrix))
    keep = KeepLog()
    by_hand.run([keep])
    np.testing.assert_array_equal(keep.log.effectiveness_estimate[-1], [1, 0.5, 1, 1, 1, 1])
    np.testing.assert_allclose(keep.log.thrust_delivered[-1], keep.log.thrust_command[-1] * keep.log.effectiveness[-1],
                               rtol=1e-12)


def test_the_log_carries_the_controllers_own_error_columns() -> None:
    from hexarotor.controllers.backstepping import BacksteppingController

    class Renamed(BacksteppingController):
        error_fields = (("e_x", 3), ("e_1", 3), ("e_eta", 3), ("e_2", 3))

    simulation = build_simulation(scenario_from(HOVER))
    controller = simulation.controller
    renamed = replace(simulation, controller=Renamed(controller.mass, controller.inertia, controller.gains))
    default, own = KeepLog(), KeepLog()
    simulation.run([default])
    renamed.run([own])
    assert "e_x" in own.log.layout.columns and "position_error" not in own.log.layout.columns
    np.testing.assert_array_equal(own.log.e_x, default.log.position_error)
    np.testing.assert_array_equal(own.log.e_2, default.log.angular_velocity_error)
    np.testing.assert_array_equal(own.log.wrench_desired, default.log.wrench_desired)


@njit(cache=True)
def biased_kernel(true_state, draws, p, measured_out) -> None:
    """A sensor stage kernel: the truth plus a constant bias p (12)."""
    for i in range(12):
        measured_out[i] = true_state[i] + p[i]


class BiasedSensors:
    """A deliberately simple new sensor model: a constant bias on every measured value."""

    draws = 0

    def __init__(self, bias: np.ndarray) -> None:
        self.bias = np.asarray(bias, dtype=np.float64)

    def kernel(self) -> KernelSpec:
        return KernelSpec(biased_kernel, self.bias)


@pytest.mark.slow
def test_a_new_sensor_model_is_one_registration(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(registry._REGISTRY, "sensors", plugins("sensors"))
    register(Plugin("sensors", "biased", "a constant position bias",
                    lambda v, context: BiasedSensors(np.r_[v["position_offset"], np.zeros(9)]),
                    {"position_offset": Field("vector", default=(0.0, 0.0, 0.0), unit="m")}))
    scenario = parse_scenario(HOVER + '[sensors]\ntype = "biased"\nposition_offset = [0.0, 0.0, 0.05]\n', "s.toml")
    keep = KeepLog()
    build_simulation(scenario).run([keep])
    # The controller believes it is 5 cm high: its position error is −5 cm in z while the true one is 0.
    np.testing.assert_allclose(keep.log.position_error[0], [0.0, 0.0, -0.05], atol=1e-12)
    np.testing.assert_allclose(keep.log.position[0], [0.0, 0.0, 1.0], atol=1e-12)
    assert keep.log.position[-1, 2] < 1.0 - 1e-4  # so it descends
    with pytest.raises(ScenarioError, match=r"sensors\.type: .*gaussian.*biased"):
        parse_scenario(HOVER + '[sensors]\ntype = "laser"\n', "s.toml")


def test_every_shipped_stage_kernel_is_compiled_once_for_all_generated_modules() -> None:
    """The generated step module calls a stage kernel declared `_nrt=False` as it is (compiled once per machine
    for every combination of plug-ins) and compiles any other once more for itself: every shipped kernel is
    declared so, over every shipped scenario, every allocation and every controller that flies its vehicle."""
    import importlib
    import re

    from hexarotor.engine import BatchFlight, codegen
    from hexarotor.scenario.parse import load_scenario, shipped_scenarios

    simulations, seen = [], {"allocation": set(), "controller": set()}
    allocations = [a for a in plugins("allocation") if not a.endswith("_numpy")]
    variants = [load_scenario(name) for name in shipped_scenarios()]  # their references, sensors, winds, faults
    for base in (load_scenario("circle_fault"), load_scenario("quadrotor_relaxed_hover")):  # tilted and flat
        variants += [base.with_allocation(a) for a in allocations]
    variants += [load_scenario("circle_fault").with_controller(c) for c in plugins("controller")
                 if not c.endswith("_numpy")]
    for scenario in variants:
        try:
            simulation = build_simulation(scenario)
        except (ScenarioError, ValueError):
            continue  # an allocation or controller that refuses this vehicle
        simulations.append(simulation)
        seen["allocation"].add(scenario.allocation)
        seen["controller"].add(scenario.controller)
    for stage, names in seen.items():
        assert names == {n for n in plugins(stage) if not n.endswith("_numpy")}, stage
    functions = {(module, function) for s in simulations
                 for spec in (s.controller.kernel(), s.allocator.kernel(), s.position_reference.kernel(),
                              s.attitude_reference.kernel(), s.sensors.kernel(), s.faults.kernel(),
                              s.disturbance.kernel())
                 for module, function in spec.names}
    # and the stages every generated module calls (sensing, the rotor stage, the thrust)
    functions |= set(re.findall(r"^from ([\w.]+) import (\w+) as _\w+$", codegen.KERNEL_TEMPLATE, re.MULTILINE))
    assert len(functions) >= 30
    for module, function in sorted(functions):
        kernel = getattr(importlib.import_module(module), function)
        assert kernel.targetoptions.get("_nrt", True) is False, f"{module}.{function}"
    # The generated module holds the declared kernel itself, and its own NRT-free copy of a plain @njit one.
    plain = njit(cache=False)(nominal_kernel.py_func)
    generated = BatchFlight([simulations[0]]).kernels
    assert any(getattr(generated, name) is simulations[0].allocator.kernel().function
               for name in dir(generated) if name.startswith("allocation_"))
    namespace = {"njit": njit}
    exec(codegen.COMPILED[1], namespace)
    wrapped = namespace["_nrt_free"](plain)
    assert wrapped is not plain and wrapped.targetoptions["_nrt"] is False


def test_with_a_numba_cache_of_the_users_choice_every_kernel_is_compiled_for_its_module(tmp_path) -> None:
    """numba keys a kernel's cache by its own file: only when the cache folder follows the testbed's source (the
    default) may a generated module call the cached stage kernels as they are; with NUMBA_CACHE_DIR set by the
    user, an edit of a file a kernel calls into would otherwise leave its old machine code in use."""
    import os
    import subprocess
    import sys

    probe = ("import hexarotor\n"
             "from hexarotor.engine import BatchFlight\n"
             "from hexarotor.scenario.build import build_simulation\n"
             "from hexarotor.scenario.parse import load_scenario\n"
             "s = build_simulation(load_scenario('hover').with_duration(0.01))\n"
             "module = BatchFlight([s]).kernels\n"
             "kernel = s.allocator.kernel().function\n"
             "print(hexarotor.numba_cache_follows_source(),\n"
             "      any(getattr(module, n) is kernel for n in dir(module) if n.startswith('allocation_')))\n")
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"} | {"XDG_CACHE_HOME": str(tmp_path)}
    default = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=300)
    chosen = subprocess.run([sys.executable, "-c", probe], env=env | {"NUMBA_CACHE_DIR": str(tmp_path / "mine")},
                            capture_output=True, text=True, timeout=300)
    assert default.stdout.split() == ["True", "True"], default.stderr[-2000:]
    assert chosen.stdout.split() == ["False", "False"], chosen.stderr[-2000:]
