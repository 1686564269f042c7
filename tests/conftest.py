"""Shared helpers for the tests."""

import copy
import os
from dataclasses import replace

import pytest

from hexarotor.engine.log import LogChunk, concatenate
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.parse import Scenario, parse_scenario
from hexarotor.vehicle.model import VehicleOverrides

os.environ.setdefault("MUJOCO_GL", "disable")  # headless: no GLFW warning from dm_control

IDEAL = VehicleOverrides(motor_time_constant=0.0, thrust_limits=False)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """The tests marked slow (each ≥ 15 s on two loaded cores) first: the workers share them out at the start
    instead of one worker finishing a long one alone at the end. The order of the others is kept."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


class KeepLog:
    """A sink that keeps a copy of every chunk and every event (for short runs)."""

    def __init__(self) -> None:
        self.chunks: list[LogChunk] = []
        self.events = []

    def add(self, chunk: LogChunk) -> None:
        kept = copy.copy(chunk)
        kept.data = chunk.data[: chunk.rows].copy()
        self.chunks.append(kept)

    def event(self, event) -> None:
        self.events.append(event)

    @property
    def log(self) -> LogChunk:
        return concatenate(self.chunks)


def scenario_from(text: str, **changes) -> Scenario:
    """A scenario from TOML text, optionally with fields replaced."""
    return replace(parse_scenario(text, "test.toml"), **changes)


def fly(scenario: Scenario, controller_class=None, allocator_class=None, gain: float = 1.0,
        must_complete: bool = True):
    """(simulation, log) of one flight of `scenario`, with its controller rebuilt as `controller_class` (same mass,
    inertia, gains and gravity) and its allocator as `allocator_class(B, gain)` when given (deliberately wrong
    laws, for the Lyapunov tests)."""
    simulation = build_simulation(scenario)
    if controller_class is not None:
        c = simulation.controller
        simulation = replace(simulation, controller=controller_class(c.mass, c.inertia, c.gains, c.gravity))
    if allocator_class is not None:
        simulation = replace(simulation, allocator=allocator_class(simulation.vehicle.allocation_matrix, gain))
    keep = KeepLog()
    result = simulation.run([keep])
    assert result.status == "completed" or not must_complete
    return simulation, keep.log


@pytest.fixture
def keep_log() -> KeepLog:
    return KeepLog()


@pytest.fixture(autouse=True)
def _work_in_a_temporary_folder(tmp_path_factory: pytest.TempPathFactory, monkeypatch: pytest.MonkeyPatch) -> None:
    """Every test runs in a fresh folder, so nothing it writes (runs/, MuJoCo's MUJOCO_LOG.TXT) lands in the
    repository."""
    monkeypatch.chdir(tmp_path_factory.mktemp("cwd"))
