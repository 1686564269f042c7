"""The rotor physics through the whole testbed: open-loop schedules, faults on the motors from scenario files, the
time-series log, batches and several physics steps per control step."""

import math
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import KeepLog, fly, scenario_from

from hexarotor.engine.flight import BLOCK, BatchFlight
from hexarotor.scenario.build import build_simulation
from hexarotor.scenario.schema import ScenarioError

K_T = 8.54858e-06
TAU_UP, TAU_DOWN = 0.0125, 0.025

OPEN_LOOP = """
name = "x500_motor_test"
duration = {duration}
[simulation]
control_rate = {rate}
[vehicle]
airframe = "x500"
[reference]
type = "hover"
[controller]
type = "open_loop"
times = [0.0, 0.1]
rotor_speeds = [[600.0, 600.0, 600.0, 600.0], [900.0, 900.0, 600.0, 600.0]]
{faults}
"""


def open_loop(duration: float = 0.3, rate: float = 1000.0, faults: str = "") -> str:
    return OPEN_LOOP.format(duration=duration, rate=rate, faults=faults)


def test_open_loop_speed_steps_follow_the_closed_form_in_the_log():
    """The log's rotor speed at t = 0.1 + k h: ω = 900 − (900 − ω(0.1)) e^(−k h/τ_up) for rotors 1 and 2, and the
    delivered thrust is k_T times the step's mean of ω²."""
    _, log = fly(scenario_from(open_loop()))
    speed, time = log.rotor_speed, log.time
    start = np.searchsorted(time, 0.1 - 1e-9)
    omega0 = speed[start, 0]
    for k in (1, 10, 50, 150):
        expected = 900.0 + (omega0 - 900.0) * math.exp(-k * 0.001 / TAU_UP)
        assert speed[start + k, 0] == pytest.approx(expected, rel=1e-12)
        assert speed[start + k, 1] == pytest.approx(expected, rel=1e-12)
    last = len(time) - 1  # rotor 3 falls from hover speed to 600 rad/s on τ_down from t = 0
    assert speed[last, 2] == pytest.approx(600.0 + (speed[0, 2] - 600.0) * math.exp(-last * 0.001 / TAU_DOWN),
                                           rel=1e-12)
    a = math.exp(-0.001 / TAU_UP)
    m1, m2 = (TAU_UP / 0.001) * (1 - a), (TAU_UP / 0.002) * (1 - a * a)
    e = omega0 - 900.0
    assert log.thrust_delivered[start, 0] == pytest.approx(K_T * (900.0**2 + 2 * 900.0 * e * m1 + e * e * m2),
                                                           rel=1e-12)
    assert log.thrust_command[start, 0] == pytest.approx(K_T * 900.0**2, rel=1e-12)


def test_several_physics_steps_per_control_step_integrate_each_one():
    """At 250 Hz control (4 physics steps each) the speeds are the same closed form: the stage runs before every
    physics step, and the logged delivered thrust is the mean of the four steps' means."""
    _, log = fly(scenario_from(open_loop(rate=250.0)))
    start = np.searchsorted(log.time, 0.1 - 1e-9)
    omega0 = log.rotor_speed[start, 0]
    for k in (1, 5, 20):
        expected = 900.0 + (omega0 - 900.0) * math.exp(-k * 0.004 / TAU_UP)
        assert log.rotor_speed[start + k, 0] == pytest.approx(expected, rel=1e-12)
    a = math.exp(-0.004 / TAU_UP)
    m1, m2 = (TAU_UP / 0.004) * (1 - a), (TAU_UP / 0.008) * (1 - a * a)
    e = omega0 - 900.0
    assert log.thrust_delivered[start, 0] == pytest.approx(K_T * (900.0**2 + 2 * 900.0 * e * m1 + e * e * m2),
                                                           rel=1e-12)


@pytest.mark.parametrize("faults, rotor, check", [
    ('[[faults]]\ntype = "motor_off"\nrotors = [1]\nstart = 0.15', 0,
     lambda w, w0, k: w == pytest.approx(w0 * math.exp(-k * 0.001 / TAU_DOWN), rel=1e-12)),
    ('[[faults]]\ntype = "stuck"\nrotors = [1]\nstart = 0.15', 0, lambda w, w0, k: w == w0),
    ('[[faults]]\ntype = "stuck"\nrotors = [3]\nspeed = 800.0\nstart = 0.15', 2, lambda w, w0, k: w == 800.0),
    ('[[faults]]\ntype = "sluggish"\nrotors = [1]\nfactor = 4.0\nstart = 0.1', 0, None),
])
def test_motor_faults_from_scenario_files(faults, rotor, check):
    _, log = fly(scenario_from(open_loop(faults=faults)))
    at = np.searchsorted(log.time, 0.15 - 1e-9)
    w0 = log.rotor_speed[at, rotor]
    if check is None:  # sluggish from the step at 0.1 s: τ_up × 4
        start = np.searchsorted(log.time, 0.1 - 1e-9)
        first = log.rotor_speed[start, 0]
        expected = 900.0 + (first - 900.0) * math.exp(-50 * 0.001 / (4 * TAU_UP))
        assert log.rotor_speed[start + 50, 0] == pytest.approx(expected, rel=1e-12)
        return
    for k in (1, 20, 100):
        assert check(log.rotor_speed[at + k, rotor], w0, k)


def test_delayed_rotor_answers_whole_steps_late():
    _, plain = fly(scenario_from(open_loop()))
    delayed = '[[faults]]\ntype = "delayed"\nrotors = [1]\nsteps = 7\nstart = 0.05'
    _, late = fly(scenario_from(open_loop(faults=delayed)))
    start = np.searchsorted(plain.time, 0.1 - 1e-9)
    assert plain.rotor_speed[start + 1, 0] > plain.rotor_speed[start, 0]  # answers the 0.1 s step at once
    speed = late.rotor_speed[:, 0]
    assert np.all(np.diff(speed[start:start + 8]) < 0.0)  # still falling towards 600 rad/s for 7 steps
    for k in (1, 10, 60):  # then the closed-form rise from where it was
        expected = 900.0 + (speed[start + 7] - 900.0) * math.exp(-k * 0.001 / TAU_UP)
        assert speed[start + 7 + k] == pytest.approx(expected, rel=1e-12)
    np.testing.assert_array_equal(late.rotor_speed[:, 1], plain.rotor_speed[:, 1])


def test_propeller_lost_and_damaged_in_the_log():
    text = open_loop(faults='[[faults]]\ntype = "propeller_lost"\nrotors = [2]\nstart = 0.2\n'
                            '[[faults]]\ntype = "propeller_damage"\nrotors = [3]\nthrust_factor = 0.7\n'
                            'torque_factor = 0.4\nstart = 0.2')
    _, log = fly(scenario_from(text))
    _, plain = fly(scenario_from(open_loop()))
    at = np.searchsorted(log.time, 0.2 - 1e-9)
    assert log.thrust_delivered[at, 1] == 0.0 and log.thrust_delivered[at - 1, 1] > 5.0
    np.testing.assert_array_equal(log.rotor_speed, plain.rotor_speed)  # the motors spin on as before
    np.testing.assert_allclose(log.thrust_delivered[at:, 2], 0.7 * plain.thrust_delivered[at:, 2], rtol=1e-14)
    assert log.effectiveness[at, 1] == 0.0 and log.effectiveness[at, 2] == 0.7


@pytest.mark.slow
def test_batch_and_single_flights_are_bit_identical_with_rotor_physics():
    """Speed motors, aerodynamics and motor faults: each vehicle of a batch flies exactly its single flight."""
    faults = ("", '[[faults]]\ntype = "motor_off"\nrotors = [2]\nstart = 0.12',
              '[[faults]]\ntype = "delayed"\nrotors = [4]\nsteps = 3\nstart = 0.05')
    texts = [open_loop(faults=f) for f in faults]
    singles = [fly(scenario_from(t))[1] for t in texts]
    simulations = [build_simulation(scenario_from(t)) for t in texts]
    keeps = [KeepLog() for _ in texts]
    BatchFlight(simulations).run([[k] for k in keeps])
    for single, keep in zip(singles, keeps, strict=True):
        np.testing.assert_array_equal(keep.log.data, single.data)
    # 4 blocks and a short one on MuJoCo's two threads (hexarotor.engine.mjbatch: kernel and physics per block),
    # and at 250 Hz control, four physics steps a control step with the rotor stage between them.
    for rate in (1000.0, 250.0):
        rated = [open_loop(rate=rate, faults=f) for f in faults]
        alone = [fly(scenario_from(t))[1] for t in rated]
        keeps = [KeepLog() for _ in range(4 * BLOCK + 3)]
        flight = BatchFlight([build_simulation(scenario_from(rated[v % 3])) for v in range(len(keeps))], threads=2)
        flight.run([[k] for k in keeps])
        for v in (0, 1, 2, BLOCK - 1, BLOCK, 4 * BLOCK, 4 * BLOCK + 1, 4 * BLOCK + 2):
            np.testing.assert_array_equal(keeps[v].log.data, alone[v % 3].data)


def test_closed_loop_x500_hovers_with_its_motor_model():
    text = """
name = "x500_hover"
duration = 6.0
[vehicle]
airframe = "x500"
[reference]
type = "steps"
"""
    _, log = fly(scenario_from(text.replace('type = "steps"', 'type = "hover"')))
    error = np.linalg.norm(log.position[-1000:] - log.reference_position[-1000:], axis=1)
    assert error.max() < 0.01
    assert np.all(np.isfinite(log.rotor_speed)) and np.all(log.rotor_speed <= 1000.0)


@pytest.mark.parametrize("text, message", [
    (open_loop().replace("times = [0.0, 0.1]", "times = [0.1, 0.1]"), "controller.times[1]"),
    (open_loop().replace("[900.0, 900.0, 600.0, 600.0]", "[900.0, 900.0, 600.0]"), "controller.rotor_speeds[1]"),
    (open_loop().replace("times = [0.0, 0.1]", "times = [0.0]"), "one row per time"),
    (open_loop().replace('airframe = "x500"', 'airframe = "quadrotor_x"'), "rotor-speed motor"),
    (open_loop() + "\n[allocation]\ntype = \"nominal\"\n", "allocation"),
    (open_loop(faults='[[faults]]\ntype = "stuck"\nrotors = [1]\nspeed = 2000.0\nstart = 0.1'), "speed"),
    (open_loop(faults='[[faults]]\ntype = "delayed"\nrotors = [1]\nsteps = 0\nstart = 0.1'), "steps"),
    (open_loop(faults='[[faults]]\ntype = "sluggish"\nrotors = [1]\nfactor = 0.0\nstart = 0.1'), "factor"),
])
def test_bad_open_loop_and_motor_fault_input_is_one_line(text, message):
    with pytest.raises(ScenarioError, match=message.replace("[", r"\[").replace("]", r"\]")) as error:
        build_simulation(scenario_from(text))
    assert "\n" not in str(error.value)


def test_run_log_writes_every_control_step(tmp_path):
    scenario = tmp_path / "motor.toml"
    scenario.write_text(open_loop(duration=0.2))
    target = tmp_path / "flight.parquet"
    command = [sys.executable, "-m", "hexarotor", "run", str(scenario), "--no-record", "--summary",
               str(tmp_path / "s.json"), "--log", str(target)]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    table = pq.read_table(target)
    assert table.num_rows == 200
    names = table.column_names
    for column in ("time", "x", "vz", "roll", "body_rate_z", "rotor_speed_4", "thrust_command_1",
                   "thrust_delivered_4", "wrench_desired_mz", "wrench_delivered_fz", "effectiveness_estimate_2"):
        assert column in names
    np.testing.assert_allclose(table.column("time").to_numpy(), np.arange(200) * 0.001, atol=1e-12)
    _, log = fly(scenario_from(open_loop(duration=0.2)))
    np.testing.assert_array_equal(table.column("rotor_speed_1").to_numpy(), log.rotor_speed[:, 0])
    np.testing.assert_array_equal(table.column("thrust_delivered_3").to_numpy(), log.thrust_delivered[:, 2])
    # an existing file is not replaced without --force; a missing folder is refused; both one line, exit 2
    before = target.read_bytes()
    again = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert again.returncode == 2 and "already exists" in again.stderr and target.read_bytes() == before
    missing = [*command[:-1], str(tmp_path / "nowhere" / "f.parquet")]
    refused = subprocess.run(missing, capture_output=True, text=True, timeout=600)
    assert refused.returncode == 2 and "does not exist" in refused.stderr
    assert len(refused.stderr.strip().splitlines()) == 1


def test_model_reports_the_motors():
    """`hexarotor model --vehicle x500 --json`: rotor-speed motors, hover at √(m g / (4 k_T)) = 757.48 rad/s."""
    import json

    done = subprocess.run([sys.executable, "-m", "hexarotor", "model", "--vehicle", "x500", "--json"],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    motors = json.loads(done.stdout)["motors"]
    assert motors["motor"] == ["speed"] * 4
    assert motors["hover_speed_rad_s"] == pytest.approx([math.sqrt(2.0 * 9.81 / (4 * K_T))] * 4, rel=1e-9)
    assert motors["time_constant_up_s"] == [TAU_UP] * 4 and motors["time_constant_down_s"] == [TAU_DOWN] * 4
    assert motors["terms"] == ["rotor drag", "rolling moment", "rotor inertia"]
    thesis = subprocess.run([sys.executable, "-m", "hexarotor", "model", "--json"], capture_output=True, text=True,
                            timeout=300)
    assert json.loads(thesis.stdout)["motors"]["hover_speed_rad_s"] == [None] * 6


def test_an_oscillating_effectiveness_acts_on_k_t_not_on_the_motor():
    """Λ(t) = 0.6 + 0.3 sin(2π 5 t) on rotor 1 of a speed motor: its speed is the healthy flight's, its delivered
    thrust Λ(t) k_T times the step's mean of ω²."""
    faults = ('[[faults]]\ntype = "oscillating"\nrotors = [1]\neffectiveness = 0.6\namplitude = 0.3\n'
              'frequency = 5.0\nstart = 0.05')
    _, plain = fly(scenario_from(open_loop()))
    _, wobbly = fly(scenario_from(open_loop(faults=faults)))
    np.testing.assert_array_equal(wobbly.rotor_speed, plain.rotor_speed)
    at = np.searchsorted(plain.time, 0.05 - 1e-9)
    levels = 0.6 + 0.3 * np.sin(2 * np.pi * 5.0 * (plain.time[at:] - 0.05))
    np.testing.assert_allclose(wobbly.effectiveness[at:, 0], levels, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(wobbly.thrust_delivered[at:, 0], levels * plain.thrust_delivered[at:, 0], rtol=1e-12)


def test_fault_kinds_leave_the_rest_of_each_run_as_it_was(tmp_path):
    """A campaign that samples kinds draws them after everything else: run i's rotors, Λ, start and sensor seed
    are those of the same campaign without kinds."""
    from hexarotor.campaign.load import load_campaign
    from hexarotor.campaign.runs import run

    base = ('name = "k"\nbase = "x500_hover"\nruns = 40\nseed = 5\nduration = 8.0\n[faults]\ncount = 1\n'
            'effectiveness = [0.3, 0.9]\nstart = [5.0, 7.0]\n')
    (tmp_path / "plain.toml").write_text(base)
    (tmp_path / "kinds.toml").write_text(base + 'kind = ["propeller_lost", "sluggish", "delayed", "stuck"]\n')
    plain, kinds = load_campaign(str(tmp_path / "plain.toml")), load_campaign(str(tmp_path / "kinds.toml"))
    seen = set()
    for i in range(40):
        a, b = run(plain, i), run(kinds, i)
        assert (a.fault.rotors, a.fault.effectiveness, a.fault.start, a.seed) == (
            b.fault.rotors, b.fault.effectiveness, b.fault.start, b.seed)
        assert a.fault.kind == "loss_of_effectiveness"
        seen.add(b.fault.kind)
        entry = b.fault.entry()
        assert entry["type"] == {"propeller_lost": "propeller_lost", "sluggish": "sluggish", "delayed": "delayed",
                                 "stuck": "stuck"}[b.fault.kind]
    assert seen == {"propeller_lost", "sluggish", "delayed", "stuck"}


@pytest.mark.parametrize("text, message", [
    (open_loop().replace("times = [0.0, 0.1]", "times = []").replace(
        "rotor_speeds = [[600.0, 600.0, 600.0, 600.0], [900.0, 900.0, 600.0, 600.0]]", "rotor_speeds = []"),
     "controller.times: must list at least one time"),
    (open_loop().replace("times = [0.0, 0.1]", "times = [0.2, 0.1]"), "times[1]: 0.1 s must be after times[0] = 0.2 s"),
    (open_loop().replace('airframe = "x500"', 'airframe = "x500"\nmotor_time_constant = 0.0'), "vehicle"),
])
def test_found_by_a_hostile_reading(text, message):
    """An empty schedule was a traceback; the times' message showed NumPy reprs; an override the motor fixes."""
    with pytest.raises(ScenarioError) as error:
        build_simulation(scenario_from(text))
    assert message in str(error.value) and "np.float64" not in str(error.value)


def test_found_by_a_hostile_reading_too(tmp_path):
    """--allocation on an open-loop scenario was flown (compare made three identical flights of it); a stuck
    thrust on a speed rotor froze the thrust while the logged speed followed the command; a sluggish fault on an
    ideal rotor changed nothing silently; --runs below a campaign's logged run dropped its log silently."""
    from hexarotor.campaign.load import load_campaign
    from hexarotor.scenario.parse import load_scenario

    with pytest.raises(ScenarioError, match=r"--allocation: .*open_loop.*takes no allocation"):
        load_scenario("x500_motor_steps").with_allocation("nominal")
    stuck = open_loop(faults='[[faults]]\ntype = "stuck"\nrotors = [1]\nthrust = 3.0\nstart = 0.05\nend = 0.25')
    _, log = fly(scenario_from(stuck))
    at, end = np.searchsorted(log.time, 0.05 - 1e-9), np.searchsorted(log.time, 0.25 - 1e-9)
    np.testing.assert_allclose(log.rotor_speed[at + 1:end, 0], math.sqrt(3.0 / K_T), rtol=1e-12)
    np.testing.assert_allclose(log.thrust_delivered[at:end - 1, 0], 3.0, rtol=1e-12)
    assert (log.effectiveness[:, 0] == 1.0).all()
    assert log.rotor_speed[end + 20, 0] > math.sqrt(3.0 / K_T) + 50.0  # restarted from there towards 900 rad/s
    ideal = ('name = "i"\nduration = 1.0\n[vehicle]\nmotor_time_constant = 0.0\n[reference]\ntype = "hover"\n'
             '[[faults]]\ntype = "sluggish"\nrotors = [2]\nfactor = 3.0\nstart = 0.5\n')
    with pytest.raises(ScenarioError, match=r"faults\[1\]\.rotors: rotor 2 has no motor lag"):
        build_simulation(scenario_from(ideal))
    (tmp_path / "c.toml").write_text('name = "c"\nbase = "x500_hover"\nruns = 5\nduration = 6.0\nlog = [4]\n'
                                     '[faults]\ncount = 1\nstart = 5.0\n')
    with pytest.raises(ScenarioError, match=r"--runs: 2 samples leave runs 0 to 1, but .*log lists run 4"):
        load_campaign(str(tmp_path / "c.toml")).with_runs(2)
    (tmp_path / "f.toml").write_text((tmp_path / "c.toml").read_text().replace("log = [4]", "log = [1.0]"))
    with pytest.raises(ScenarioError, match="log: must be a list of run numbers"):
        load_campaign(str(tmp_path / "f.toml"))
