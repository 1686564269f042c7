#!/usr/bin/env python3
"""Mutation check: plausible wrong terms, each applied to a copy of the repository, must make the test suite fail.

Usage (from anywhere, with the project's virtual environment):

    .venv/bin/python .ci/mutate.py            # every mutant; prints a table and exits 1 if any survives
    .venv/bin/python .ci/mutate.py gyro sat   # only mutants whose name contains one of the words
    .venv/bin/python .ci/mutate.py --tests OLD_TESTS_DIR   # judge another test suite (e.g. an older one)

Each mutant replaces one exact piece of source text (which must occur exactly once, so the list cannot silently
go stale) in a copy of the tree, then runs the tests named as its likely killers first and, if they all pass, the
whole suite (without the wheel test, which cannot see a copy). A mutant is *killed* when a test fails, *survives*
when every test passes. It is not part of CI: the full list takes about an hour on 2 cores.
"""

import os
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutant:
    name: str
    path: str
    original: str
    mutated: str
    killers: tuple[str, ...]  # test files expected to catch it (run first, to be fast)
    why: str


MUTANTS = (
    Mutant("gyroscopic_term_dropped", "controllers/backstepping.py",
           "+ gyroscopic[i] + cross + p[K4 + i] * e_2", "+ cross + p[K4 + i] * e_2",
           ("test_error_dynamics.py", "test_lyapunov.py"), "M_des without ω × Jω"),
    Mutant("thesis_cross_term", "controllers/backstepping.py",
           "cross = t[i] * e_eta[0] + t[3 + i] * e_eta[1] + t[6 + i] * e_eta[2]",
           "cross = t[3 * i] * e_eta[0] + t[3 * i + 1] * e_eta[1] + t[3 * i + 2] * e_eta[2]",
           ("test_error_dynamics.py",), "T e_η instead of Tᵀ e_η (the thesis's erratum)"),
    Mutant("gravity_dropped", "controllers/position_loop.py",
           "        + mass * p[GRAVITY],\n", "        + 0.0 * p[GRAVITY],\n",
           ("test_error_dynamics.py",), "F_des without m g e₃"),
    Mutant("feedforward_acceleration_dropped", "controllers/position_loop.py",
           "mass * reference[7] + mass * p[K1 + 1]", "mass * p[K1 + 1]",
           ("test_error_dynamics.py",), "F_des without m Ẍ_d"),
    Mutant("position_cross_term_dropped", "controllers/position_loop.py",
           "+ errors_out[0] + p[K2] * errors_out[3]", "+ p[K2] * errors_out[3]",
           ("test_error_dynamics.py",), "F_des without the e_x term"),
    Mutant("force_not_rotated_to_body", "controllers/position_loop.py",
           "rotation[0, i] * f_world[0] + rotation[1, i] * f_world[1] + rotation[2, i] * f_world[2]",
           "rotation[i, 0] * f_world[0] + rotation[i, 1] * f_world[1] + rotation[i, 2] * f_world[2]",
           ("test_error_dynamics.py",), "F_des = R(…) instead of Rᵀ(…)"),
    Mutant("geometric_attitude_error_sign", "controllers/geometric.py",
           "+ gyroscopic[i] - e_r[i] + p[K4 + i] * e_2)", "+ gyroscopic[i] + e_r[i] + p[K4 + i] * e_2)",
           ("test_geometric.py",), "M_des with +e_R: the Ψ cross term no longer cancels"),
    Mutant("geometric_gyroscopic_dropped", "controllers/geometric.py",
           "+ gyroscopic[i] - e_r[i] + p[K4 + i] * e_2)", "- e_r[i] + p[K4 + i] * e_2)",
           ("test_geometric.py",), "M_des without Ω × JΩ"),
    Mutant("geometric_transport_term_dropped", "controllers/geometric.py",
           "        -cross[1] + e[3] * od_dot[0]", "        0.0 + e[3] * od_dot[0]",
           ("test_geometric.py",), "u̇₂ without −Ω × Ω_r (the rotating frame of the desired rate)"),
    Mutant("geometric_error_rate_transposed", "controllers/geometric.py",
           "half_trace * e_omega[0] - 0.5 * (e[0] * e_omega[0] + e[1] * e_omega[1] + e[2] * e_omega[2])",
           "half_trace * e_omega[0] - 0.5 * (e[0] * e_omega[0] + e[3] * e_omega[1] + e[6] * e_omega[2])",
           ("test_geometric.py",), "ė_R = ½(tr E − Eᵀ) e_Ω instead of ½(tr E − E) e_Ω"),
    Mutant("geometric_error_vee_swapped", "controllers/geometric.py",
           "e_r = (0.5 * (e[5] - e[7]), 0.5 * (e[6] - e[2]), 0.5 * (e[1] - e[3]))",
           "e_r = (0.5 * (e[7] - e[5]), 0.5 * (e[6] - e[2]), 0.5 * (e[1] - e[3]))",
           ("test_geometric.py",), "one component of e_R with the wrong sign"),
    Mutant("impedance_compensation_dropped", "controllers/impedance.py",
           "+ p[COMPENSATION] * mass * p[GRAVITY])", "+ 0.0 * p[GRAVITY])",
           ("test_impedance.py",), "no gravity compensation even when asked for"),
    Mutant("impedance_rate_signal_sign", "controllers/impedance.py",
           "        adaptation_signal_out[3 + i] = e_w", "        adaptation_signal_out[3 + i] = -e_w",
           ("test_impedance.py",), "ξ_M = −e_w: the adaptive law pushes the wrong way"),
    Mutant("env_fault_not_applied", "hexarotor/envs/task.py",
           "self._fault.function(t, self._fault_row, self.effectiveness, self.offset, self._motor_faults)",
           "self._fault.function(t, self._fault_row, np.ones(self.rotors), self.offset, self._motor_faults)",
           ("test_env.py",), "the environment never breaks a rotor"),
    Mutant("bias_beyond_the_rotor_range", "hexarotor/vehicle/builder.py",
           "ctrllimited=limited, forcelimited=limited,", "ctrllimited=limited, forcelimited=False,",
           ("test_fault_modes.py",), "a biased rotor delivers more than its maximum, or pulls"),
    Mutant("max_thrust_leaves_the_force_range", "hexarotor/vehicle/builder.py",
           "forcerange=[min(rotor.thrust_min, 0.0), max(rotor.thrust_max, 0.0)],", "forcerange=[0.0, 10.0],",
           ("test_fault_modes.py",), "a smaller max_thrust still lets a biased rotor deliver 10 N"),
    Mutant("stuck_thrust_beyond_range_accepted", "hexarotor/scenario/build.py",
           "            low, high = vehicle.thrust_min[rotor - 1], vehicle.thrust_max[rotor - 1]\n"
           "            if not low <= fault.value <= high:",
           "            low, high = vehicle.thrust_min[rotor - 1], vehicle.thrust_max[rotor - 1]\n"
           "            if False:",
           ("test_fault_modes.py",), "a rotor stuck at a thrust it cannot deliver is flown"),
    Mutant("aliasing_oscillation_accepted", "hexarotor/scenario/build.py",
           'if fault.mode == "oscillate" and fault.frequency >= nyquist:', "if False:",
           ("test_fault_modes.py",), "an oscillating fault faster than the control rate can sample is flown"),
    Mutant("fallback_never_resumes", "hexarotor/plugins/builtin.py",
           '"resume_fraction": Field("number", default=0.02,', '"resume_fraction": Field("number", default=-1.0,',
           ("test_robust.py",), "a start-up saturation trips the fallback and the whole flight is nominal"),
    Mutant("attitude_angle_cosine_of_psi", "hexarotor/engine/metrics.py",
           "e_r[2] * e_r[2]), 1.0 - psi)", "e_r[2] * e_r[2]), psi)",
           ("test_metrics.py",), "cos of the attitude angle taken as Ψ instead of 1 − Ψ"),
    Mutant("euler_reference_rate_not_mapped", "controllers/kinematics.py",
           "            rate += w[3 * i + j] * out[3 + j]", "            rate += (1.0 if i == j else 0.0) * out[3 + j]",
           ("test_attitude_references.py",), "Ω_d = η̇_d instead of W(η_d) η̇_d"),
    Mutant("axis_rotation_rate_profile", "hexarotor/control/attitude_references.py",
           "rate = p[12] / duration * (1.0 - math.cos(two_pi_s))", "rate = p[12] / duration",
           ("test_attitude_references.py",), "Ω_d not the derivative of the angle profile"),
    Mutant("inertia_feedforward_dropped", "controllers/backstepping.py",
           "j[3 * i] * u[3] + j[3 * i + 1] * u[4] + j[3 * i + 2] * u[5]\n", "0.0\n",
           ("test_error_dynamics.py",), "M_des without J u̇₂"),
    Mutant("adaptation_signal_not_rotated", "controllers/position_loop.py",
           "rotation[0, i] * errors_out[3] + rotation[1, i] * errors_out[4] + rotation[2, i] * errors_out[5]",
           "errors_out[3 + i]", ("test_error_dynamics.py", "test_geometric.py", "test_logged_quantities.py"),
           "ξ = [e₁; e₂], not Rᵀe₁ (both controllers)"),
    Mutant("lyapunov_mass_dropped", "controllers/position_loop.py",
           "0.5 * mass * errors_out[3 + i] ** 2", "0.5 * errors_out[3 + i] ** 2",
           ("test_lyapunov.py",), "V₀ with |e₁|²/2 instead of (m/2)|e₁|²"),
    Mutant("w_dot_sign", "controllers/kinematics.py",
           "return (0.0, 0.0, -ctheta * theta_dot,", "return (0.0, 0.0, ctheta * theta_dot,",
           ("test_kinematics.py", "test_error_dynamics.py"), "a sign in Ẇ"),
    Mutant("yaw_not_wrapped", "controllers/kinematics.py",
           "return angle - 2.0 * math.pi * math.ceil((angle - math.pi) / (2.0 * math.pi))", "return angle",
           ("test_kinematics.py", "test_error_dynamics.py"), "the yaw error is not wrapped"),
    Mutant("adaptive_update_sign", "controllers/allocation/adaptive.py",
           "theta[6 * i + j] += scaled * wrench_desired[j]", "theta[6 * i + j] -= scaled * wrench_desired[j]",
           ("test_allocators.py", "test_lyapunov.py"), "Θ̂̇ = −δ Bᵀξ W_desᵀ"),
    Mutant("adaptive_b_not_transposed", "controllers/allocation/adaptive.py",
           "b_xi += allocation_matrix[n * j + i] * adaptation_signal[j]",
           "b_xi += allocation_matrix[n * i + j] * adaptation_signal[j]",
           ("test_allocators.py", "test_logged_quantities.py"), "Θ̂̇ = δ B ξ W_desᵀ"),
    Mutant("estimate_read_out_transposed", "controllers/allocation/adaptive.py",
           "diagonal += (allocation_inverse[6 * i + j] + theta[6 * i + j]) * allocation_matrix[n * j + i]",
           "diagonal += (allocation_inverse[6 * i + j] + theta[6 * i + j]) * allocation_matrix[n * i + j]",
           ("test_allocators.py",), "Λ̂ from diag((B⁻¹ + Θ̂)Bᵀ)"),
    Mutant("parameter_energy_unweighted", "controllers/allocation/adaptive.py",
           "total += effectiveness[i] * row", "total += row",
           ("test_allocators.py", "test_lyapunov.py"), "tr(Θ̃ᵀΘ̃) without the Λ weight"),
    Mutant("oracle_multiplies", "controllers/allocation/oracle.py",
           "thrust_out[i] = acc / max(effectiveness[i], SMALLEST_DIVISOR)", "thrust_out[i] = acc * effectiveness[i]",
           ("test_allocators.py",), "oracle λ = Λ B⁻¹ W"),
    Mutant("delivered_wrench_transposed", "hexarotor/engine/codegen.py",
           "acc += consts[N * i + j] * r[thrust_at + j]", "acc += consts[N * j + i] * r[thrust_at + j]",
           ("test_logged_quantities.py",), "logged delivered wrench = Bᵀ · thrust"),
    Mutant("adaptation_norm_squared", "hexarotor/engine/codegen.py",
           "r[norm_at] = math.sqrt(norm)", "r[norm_at] = norm",
           ("test_logged_quantities.py",), "‖Θ̂‖² logged as ‖Θ̂‖"),
    Mutant("saturation_flags_never_set", "hexarotor/physics/actuation.py",
           "saturated_out[i] = 1.0 if clipped else 0.0", "saturated_out[i] = 0.0",
           ("test_logged_quantities.py",), "the saturation flags stay 0"),
    Mutant("saturation_mask_wrong_bit", "hexarotor/physics/actuation.py",
           "mask |= 1 << i", "mask |= 1 << (5 - i)",
           ("test_logged_quantities.py",), "saturation events name the wrong rotor"),
    Mutant("quaternion_sign", "hexarotor/physics/state.py",
           "cpsi * ctheta * sphi - spsi * stheta * cphi,", "cpsi * ctheta * sphi + spsi * stheta * cphi,",
           ("test_logged_quantities.py", "test_kinematics.py"),
           "a sign in the Euler → quaternion conversion (initial state and recording)"),
    Mutant("recorded_quaternion_order", "hexarotor/io/recording.py",
           "np.roll(quaternion_from_euler(attitude), -1, axis=-1)", "quaternion_from_euler(attitude)",
           ("test_logged_quantities.py",), "w, x, y, z handed to Rerun, which wants x, y, z, w"),
    Mutant("pitch_sign_in_sensing", "hexarotor/physics/state.py",
           "out[1] = math.asin(min(1.0, max(-1.0, -r20)))", "out[1] = math.asin(min(1.0, max(-1.0, r20)))",
           ("test_sensing.py", "test_kinematics.py"), "θ read from the quaternion with the wrong sign"),
    Mutant("body_rates_from_world", "hexarotor/physics/state.py",
           "true_state[9 + i] = qvel[3 + i]", "true_state[9 + i] = qvel[3 + (i + 1) % 3]",
           ("test_sensing.py",), "body rates read from the wrong qvel entries"),
    Mutant("ramp_ignored", "hexarotor/faults/schedule.py",
           "effectiveness *= 1.0 - (1.0 - targets[k, i]) * progress", "effectiveness *= targets[k, i]",
           ("test_faults.py",), "a ramped fault acts at once"),
    Mutant("drag_torque_dropped", "hexarotor/vehicle/properties.py",
           "matrix[3:, column] = np.cross(position, force) + rotation @ actuator.gear[3:] * gain",
           "matrix[3:, column] = np.cross(position, force)",
           ("test_allocation_matrix.py",), "B without the propeller drag torque"),
    Mutant("batch_metrics_of_vehicle_zero", "hexarotor/engine/metrics.py",
           "_accumulate(chunk[v], rows[v], at, fault_start[v], sums[v], final[v])",
           "_accumulate(chunk[0], rows[v], at, fault_start[v], sums[v], final[v])",
           ("test_engine.py",), "every vehicle of a batch gets the metrics of the first"),
    Mutant("recovery_threshold_loosened", "hexarotor/engine/metrics.py",
           "if position_sq >= threshold_sq and row[time_at] >= watch_from:",
           "if position_sq >= 4.0 * threshold_sq and row[time_at] >= watch_from:",
           ("test_metrics.py",), "recovery watched at twice the documented threshold"),
    Mutant("feasibility_upper_margin_dropped", "hexarotor/faults/feasibility.py",
           "upper_row[i], upper_row[-1] = 1.0, 1.0", "upper_row[i], upper_row[-1] = 1.0, 0.0",
           ("test_feasibility.py",), "the margin ignores the thrust ceiling"),
    Mutant("wilson_centre_uncorrected", "hexarotor/campaign/statistics.py",
           "centre = (p + Z * Z / (2 * n)) / denominator", "centre = p",
           ("test_campaign.py",), "a Wald-like interval called Wilson"),
    Mutant("paired_tie_counted_as_win", "hexarotor/campaign/statistics.py",
           "        if a_failed and b_failed:\n            wins += 0.5",
           "        if a_failed and b_failed:\n            wins += 1.0",
           ("test_campaign.py",), "two diverged flights count as a win for A"),
    Mutant("survival_shift_not_scaled", "hexarotor/campaign/survival.py",
           "shift = index * step", "shift = step",
           ("test_survival.py",), "every variant's fault starts at the same shifted time"),
    Mutant("survival_tally_ignores_allocation", "hexarotor/campaign/survival.py",
           "mine = statuses[a * flights:(a + 1) * flights]", "mine = statuses[:flights]",
           ("test_survival.py",), "every allocation is counted with the first one's flights"),
    Mutant("calm_wind_counts_as_turbulent", "hexarotor/physics/disturbances.py",
           "return bool(np.any(self._parameters[STD:STD + 3] > 0.0))", "return True",
           ("test_survival.py",), "a seed sweep in a calm wind flies one flight N times and calls it a rate"),
    Mutant("paired_divergence_lists_swapped", "hexarotor/campaign/statistics.py",
           'if a["status"][i] == "diverged" and b["status"][j] == "completed"]',
           'if b["status"][j] == "diverged" and a["status"][i] == "completed"]',
           ("test_campaign.py",), "the runs where A diverged and B did not are B's losses"),
    Mutant("sample_seeded_by_run_not_sample", "hexarotor/campaign/runs.py",
           "rng = np.random.default_rng([campaign.seed, sample])",
           "rng = np.random.default_rng([campaign.seed, index])",
           ("test_campaign.py",), "sweep cells fly different faults (the design is no longer paired across cells)"),
    Mutant("shard_not_recorded_as_done", "hexarotor/campaign/shards.py",
           'manifest["done"] = sorted(set(manifest["done"]) | {index})',
           'manifest["done"] = sorted(set(manifest["done"]))',
           ("test_campaign.py",), "the manifest forgets finished shards (resume repeats them)"),
    Mutant("diagonal_update_without_nominal_thrust", "controllers/allocation/diagonal.py",
           "state[i] += rate * nominal * b_xi", "state[i] += rate * b_xi",
           ("test_diagonal.py",), "d̂̇ = δ Bᵀξ, without the λ₀ the proof needs"),
    Mutant("diagonal_energy_unweighted", "controllers/allocation/diagonal.py",
           "total += effectiveness[i] * error * error", "total += error * error",
           ("test_diagonal.py",), "V_d without the Λ weight"),
    Mutant("robust_projection_pushes_outwards", "controllers/allocation/robust.py",
           "if f > 0.0 and outward > 0.0 and distance2 > 0.0:", "if f > 0.0 and outward < 0.0 and distance2 > 0.0:",
           ("test_robust.py",), "the projection acts on inward steps instead of outward ones"),
    Mutant("robust_projection_no_hard_bound", "controllers/allocation/robust.py",
           "if distance2 > radius * radius:", "if False:",
           ("test_robust.py",), "discrete steps may leave the projection's ball"),
    Mutant("robust_leakage_ignored", "controllers/allocation/robust.py",
           "leak = q[LEAKAGE] * dt + rate", "leak = rate",
           ("test_robust.py",), "σ-modification does nothing"),
    Mutant("robust_e_modification_without_error", "controllers/allocation/robust.py",
           "rate * q[E_MODIFICATION] * xi_norm", "rate * q[E_MODIFICATION]",
           ("test_robust.py",), "e-modification not scaled by |ξ| (it becomes a σ-modification)"),
    Mutant("robust_saturation_freeze_wrong_direction", "controllers/allocation/robust.py",
           "(thrust_out[i] >= high[i] and b_xi > 0.0)", "(thrust_out[i] >= high[i] and b_xi < 0.0)",
           ("test_robust.py",), "conditional integration freezes the update that would leave saturation"),
    Mutant("robust_fallback_keeps_theta", "controllers/allocation/robust.py",
           "                    if not keep:", "                    if False:",
           ("test_robust.py",), "the fallback stops adapting but keeps the wound-up Θ̂"),
    Mutant("robust_fallback_averages_all_rotors", "controllers/allocation/robust.py",
           "saturated[i] += min(dt / q[FALLBACK_TIME], 1.0) * (at_limit - saturated[i])",
           "saturated[i] += min(dt / q[FALLBACK_TIME], 1.0) * (at_limit - saturated[i]) / 6.0",
           ("test_robust.py",), "the fallback reacts six times too slowly"),
    Mutant("wind_drag_sign", "hexarotor/physics/disturbances.py",
           "drag = (-p[DRAG] * abs(body[0]) * body[0]", "drag = (p[DRAG] * abs(body[0]) * body[0]",
           ("test_wind.py",), "drag along the relative velocity instead of against it"),
    Mutant("dryden_unscaled_noise", "hexarotor/physics/disturbances.py",
           "eta = p[STD + axis] * math.sqrt(tau / dt) * draws[axis]", "eta = p[STD + axis] * draws[axis]",
           ("test_wind.py",), "the v, w turbulence without the white-noise density"),
    Mutant("fault_bias_ignored", "hexarotor/physics/rotors.py",
           "delivered = min(max(scale * thrust + offset[i],", "delivered = min(max(scale * thrust + 0.0,",
           ("test_fault_modes.py",), "stuck rotors and thrust biases never reach MuJoCo"),
    Mutant("sensor_delay_off_by_one", "hexarotor/physics/sensors.py",
           "oldest = (head + 1) % slots  # D steps ago", "oldest = head  # D steps ago",
           ("test_sensor_models.py",), "the delayed measurement is the current one"),
    Mutant("model_error_com_sign", "hexarotor/vehicle/model_error.py",
           "matrix[3:] -= np.cross(offset, matrix[:3].T).T", "matrix[3:] += np.cross(offset, matrix[:3].T).T",
           ("test_model_error.py",), "moments about the wrong point"),
    Mutant("solver_multiplier_sign", "controllers/allocation/bounded_least_squares.py",
           "violation = -acc if status[c] == AT_LOWER else (acc if status[c] == AT_UPPER else 0.0)",
           "violation = acc if status[c] == AT_LOWER else (-acc if status[c] == AT_UPPER else 0.0)",
           ("test_constrained.py",), "bounded least squares frees a bound with the wrong multiplier sign"),
    Mutant("constrained_weights_ignored", "controllers/allocation/constrained.py",
           "b[r] = weights[r] * wrench_desired[r]", "b[r] = wrench_desired[r]",
           ("test_constrained.py",), "the priority weights scale the matrix but not the target"),
    Mutant("observer_gravity_sign", "controllers/allocation/wrench_observer.py",
           "/ tau + p[GRAVITY])", "/ tau - p[GRAVITY])", ("test_estimators.py",), "the observed force without +m g"),
    Mutant("observer_without_motor_lag", "controllers/allocation/wrench_observer.py",
           "motor = min(dt / lag, 1.0) if lag > 0.0 else 1.0", "motor = 1.0",
           ("test_estimators.py",), "the regressor ignores the motors' lag"),
    Mutant("rls_forgetting_shrinks", "controllers/allocation/rls.py",
           "[math.exp(dt / settings.forgetting_time)", "[math.exp(-dt / settings.forgetting_time)",
           ("test_estimators.py",), "forgetting shrinks P instead of growing it (the estimate freezes)"),
    Mutant("fdi_delay_ignored", "controllers/allocation/fdi.py",
           "if state[timers + i] >= own[DELAY] - 1e-12:", "if True:",
           ("test_estimators.py",), "a rotor is declared at the first residual over the threshold"),
    Mutant("fdi_threshold_ignored", "controllers/allocation/fdi.py",
           "if i == best and best_loss > own[THRESHOLD]:", "if i == best:",
           ("test_estimators.py",), "partial faults and noise declare rotors failed"),
    Mutant("post_fault_window_from_start", "hexarotor/engine/metrics.py",
           "if row[time_at] >= fault_start:", "if row[time_at] >= 0.0:",
           ("test_metrics.py",), "post-fault metrics over the whole run"),
    Mutant("reference_acceleration_sign", "hexarotor/control/references.py",
           "out[6 + i] = -amplitude[i] * angular_frequency[i] ** 2 * s",
           "out[6 + i] = amplitude[i] * angular_frequency[i] ** 2 * s",
           ("test_references.py",), "the reference's second derivative has the wrong sign"),
    Mutant("summary_events_unbounded", "hexarotor/engine/events.py",
           "if self._counts[event.kind] <= self.limit:", "if True:",
           ("test_cli.py",), "the summary keeps every event"),
    Mutant("same_output_file_allowed", "hexarotor/io/outputs.py",
           "if summary_path is not None and recording is not None and _same_file(summary_path, recording):",
           "if False:", ("test_outputs.py",), "summary and recording may share one file"),
    Mutant("sigterm_reported_as_ctrl_c", "hexarotor/engine/stopping.py",
           'return "interrupted" if self.signum in (None, signal.SIGINT) else "terminated"',
           'return "interrupted"', ("test_signals.py",), "SIGTERM reported as an interruption"),
    Mutant("second_signal_writes_twice", "hexarotor/engine/flight.py",
           "if ints[v, ACTIVE] and not stopped[v]:", "if ints[v, ACTIVE]:",
           ("test_signals.py",), "a second Ctrl-C writes the interruption event again"),
    Mutant("numba_steps_skip_physics", "hexarotor/engine/codegen.py",
           "        for substep in range(substeps):\n            if substep > 0:",
           "        for substep in range(substeps - 1):\n            if substep > 0:",
           ("test_engine.py",), "a batch of one stepped inside numba misses a physics step"),
    Mutant("batch_row_of_another_vehicle", "hexarotor/engine/codegen.py",
           "chunk[v, previous, i] = r[i]", "chunk[0, previous, i] = r[i]",
           ("test_engine.py",), "every vehicle's row written into the first vehicle's log"),
    Mutant("initial_motors_idle", "hexarotor/physics/rotors.py",
           "        initial = np.clip(np.asarray(initial_thrust, dtype=float), thrust_min, thrust_max)",
           "        initial = 0.0 * np.clip(np.asarray(initial_thrust, dtype=float), thrust_min, thrust_max)",
           ("test_reference_metrics.py", "test_env.py"), "the motors start at rest instead of at hover thrust"),
    Mutant("initial_attitude_ignored", "hexarotor/physics/state.py",
           "qpos[3:7] = quaternion_from_euler(np.asarray(attitude))", "qpos[3:7] = (1.0, 0.0, 0.0, 0.0)",
           ("test_reference_metrics.py", "test_env.py"), "every flight starts level"),
    Mutant("fault_start_checked_against_the_duration", "hexarotor/scenario/parse.py",
           'last_control_time(v["duration"], sim["control_rate"]) if duration is None',
           'v["duration"] if duration is None',
           ("test_scenario_validation.py",), "a fault after the last control step (or at the end) is never flown"),
    Mutant("campaign_fault_start_unchecked", "hexarotor/campaign/runs.py",
           "if campaign.faults.start.high > last + 1e-9:", "if campaign.faults.start.low > last + 1e-9:",
           ("test_campaign.py",), "a campaign whose faults may start after its flights end is accepted"),
    Mutant("lost_unlimited_rotor_bound_nan", "hexarotor/faults/feasibility.py",
           "upper = np.where(effectiveness == 0.0, 0.0, effectiveness * np.asarray(thrust_max))",
           "upper = effectiveness * np.asarray(thrust_max)",
           ("test_feasibility.py", "test_campaign.py"), "0 · (−inf) = NaN reaches the LP for a lost unlimited rotor"),
    Mutant("fallback_freeze_zeroes", "controllers/allocation/robust.py",
           "if q[FALLBACK_ACTION] != FREEZE:", "if True:",
           ("test_robust.py",), "fallback_action = \"freeze\" zeroes Θ̂ like the default"),
    Mutant("keep_weak_keeps_held_rows", "controllers/allocation/robust.py",
           "keep = (q[FALLBACK_ACTION] == KEEP_WEAK and saturated[i] <= q[FALLBACK_FRACTION]",
           "keep = (q[FALLBACK_ACTION] == KEEP_WEAK",
           ("test_robust.py",), "keep_weak keeps the row of the rotor held at its limit"),
    Mutant("keep_weak_keeps_healthy_rows", "controllers/allocation/robust.py",
           "and estimate_out[i] < q[KEEP_BELOW])", "and estimate_out[i] < 1.0)",
           ("test_robust.py",), "keep_weak keeps the rows of rotors it has found healthy (Λ̂ above the bound)"),
    Mutant("diverged_campaign_plot_warns", "hexarotor/campaign/report.py",
           "top = finite.max() * 1e3 * 2 if finite.size else 1.0", "top = np.nanmax(rms * 1e3) * 2",
           ("test_campaign.py",), "an all-diverged campaign prints numpy's All-NaN warning"),
    Mutant("json_writes_infinity", "hexarotor/io/json_text.py",
           "return value if math.isfinite(value) else None", "return value",
           ("test_outputs.py", "test_campaign.py"), "non-finite numbers reach the JSON writer"),
    # Airframes and N rotors (2026-12-22).
    Mutant("table_drag_torque_sign", "hexarotor/vehicle/effectiveness.py",
           "- rotor.spin_sign * rotor.torque_ratio * axis", "+ rotor.spin_sign * rotor.torque_ratio * axis",
           ("test_airframes.py",), "B from the table with the drag torque of the other spin"),
    Mutant("builder_gear_sign", "hexarotor/vehicle/builder.py",
           "gear=[0.0, 0.0, 1.0, 0.0, 0.0, -rotor.spin_sign * rotor.torque_ratio],",
           "gear=[0.0, 0.0, 1.0, 0.0, 0.0, rotor.spin_sign * rotor.torque_ratio],",
           ("test_airframes.py",), "the MJCF's drag torque opposes the table's"),
    Mutant("tilt_about_the_arm_mirrored", "hexarotor/vehicle/airframe.py",
           "math.sin(t) * np.array([u[1], -u[0], 0.0])", "math.sin(t) * np.array([-u[1], u[0], 0.0])",
           ("test_airframes.py",), "tilt_deg turns the axis the other way about the arm"),
    Mutant("arm_length_override_ignored", "hexarotor/vehicle/airframe.py",
           "return replace(rotor, position=tuple(float(x) * distance / current for x in rotor.position))",
           "return rotor",
           ("test_allocation_matrix.py",), "[vehicle] arm_length leaves the table's hubs where they were"),
    Mutant("adaptive_estimate_without_leverage", "controllers/allocation/adaptive.py",
           "estimate_out[i] = leverage[i] / diagonal", "estimate_out[i] = 1.0 / diagonal",
           ("test_allocators_n.py",), "a redundant vehicle's Λ̂ read out as if B⁺B were I"),
    Mutant("weighted_pseudo_inverse_unweighted", "controllers/allocation/base.py",
           "    inverse_weights = 1.0 / weights\n", "    inverse_weights = np.ones_like(weights)\n",
           ("test_allocators_n.py",), "rotor weights do not change B⁺"),
    Mutant("least_norm_thrust_unscaled", "controllers/allocation/linear.py",
           "thrust_out[k] = scales[k] * acc", "thrust_out[k] = acc",
           ("test_allocators_n.py",), "the oracle's (BΛ)⁺W forgets the effectiveness on the way out"),
    Mutant("constrained_not_regularised", "controllers/allocation/constrained.py",
           "a[n * r + c] = regularisation if c == r - 6 else 0.0", "a[n * r + c] = 0.0",
           ("test_allocators_n.py",), "the redundant bounded problem keeps many minimisers (rank-deficient QR)"),
    Mutant("events_dropped_silently", "hexarotor/engine/codegen.py",
           "        iv[DROPPED] += 1\n", "        pass\n",
           ("test_airframe_campaigns.py",), "events beyond the event rows vanish"),
    Mutant("campaign_draws_over_six_rotors", "hexarotor/campaign/runs.py",
           "permutation = rng.permutation(rotor_count) + 1", "permutation = rng.permutation(6) + 1",
           ("test_airframe_campaigns.py",), "an octorotor campaign never fails rotors 7 and 8"),
    Mutant("fault_table_six_wide", "hexarotor/faults/schedule.py",
           "    rotors = out.shape[0]\n", "    rotors = 6\n",
           ("test_airframes.py",), "the fault kernel reads an N-wide table as six wide"),
    Mutant("numpy_plugin_compiled_anyway", "hexarotor/engine/flight.py",
           "self.compiled = all(spec.compiled for specs in", "self.compiled = True or all(spec.compiled for specs in",
           ("test_python_plugins.py",), "a batch with a NumPy plug-in is handed to numba"),
    Mutant("resume_without_lock", "hexarotor/cli/campaign.py",
           'held.enter_context(lock_folder(Path(args.resume), "--resume"))', "pass",
           ("test_campaign_processes.py",), "two resumes of one folder both fly its missing shards"),
    Mutant("orphan_workers_fly_on", "hexarotor/campaign/shards.py",
           'name="hexarotor-parent-watch", daemon=True).start()', 'name="hexarotor-parent-watch", daemon=True)',
           ("test_campaign_processes.py",), "workers outlive a killed campaign"),
    Mutant("output_over_input_allowed", "hexarotor/io/outputs.py",
           "    for what, source in inputs:", "    for what, source in inputs[:0]:",
           ("test_outputs.py",), "--force replaces the scenario file with the summary"),
    Mutant("kernel_share_events_lost", "hexarotor/engine/parallel.py",
           "produced, active = produced + more, active + also", "produced, active = produced, active + also",
           ("test_engine.py",), "the events of the kernel's second share are never reported"),
    Mutant("stopped_vehicle_takes_faults", "hexarotor/engine/flight.py",
           'controlled = statuses[v] != "diverged" and not', "controlled = not",
           ("test_engine.py",), "a vehicle that diverged is still handed its later fault events"),

    # Flat multirotors (issue 21)
    Mutant("cascade_heading_rate_dropped", "controllers/geometric_cascade.py",
           "b2, b2_dot = _unit_and_rate(_cross(b3, b1d), _add(_cross(b3_dot, b1d), _cross(b3, b1d_dot)))",
           "b2, b2_dot = _unit_and_rate(_cross(b3, b1d), _cross(b3_dot, b1d))",
           ("test_geometric_cascade.py",), "Ω_c without the heading's rate"),
    Mutant("cascade_model_acceleration_dropped", "controllers/geometric_cascade.py",
           "(-(p[KX] * e_x[0] + p[KV] * e_v[0]) - (thrust * axis[0] - a[0])) / mass",
           "(-(p[KX] * e_x[0] + p[KV] * e_v[0])) / mass",
           ("test_geometric_cascade.py",), "ė_v without the thrust-direction error X"),
    Mutant("cascade_rate_feedforward_dropped", "controllers/geometric_cascade.py",
           "+ gyroscopic[i] - feedforward[i]", "+ gyroscopic[i]",
           ("test_geometric_cascade.py",), "M without J Ω̂ RᵀR_cΩ_c"),
    Mutant("cascade_signal_cross_term_dropped", "controllers/geometric_cascade.py",
           "adaptation_signal_out[3 + i] = -(e_omega[i] + c2 * inverse_j_e_r[i])",
           "adaptation_signal_out[3 + i] = -e_omega[i]",
           ("test_geometric_cascade.py",), "ξ_M without c₂ J⁻¹ e_R"),
    Mutant("cascade_thrust_not_projected", "controllers/geometric_cascade.py",
           "thrust = _dot(a, axis)", "thrust = math.sqrt(_dot(a, a))",
           ("test_geometric_cascade.py",), "f = |A| instead of A·Re₃"),
    Mutant("acai_outside_sign", "hexarotor/vehicle/controllability.py",
           "return 0.0 if distance <= zero else -distance", "return 0.0 if distance <= zero else distance",
           ("test_controllability.py",), "ACAI positive outside the attainable set"),
    Mutant("acai_half_width_doubled", "hexarotor/vehicle/controllability.py",
           "half_widths = 0.5 * np.abs(normals @ generators) @ widths",
           "half_widths = np.abs(normals @ generators) @ widths",
           ("test_controllability.py",), "the zonotope's half-width without the ½"),
    Mutant("axis_drop_disabled", "controllers/allocation/linear.py",
           "MIN_AXIS_INDEPENDENCE = 1e-2", "MIN_AXIS_INDEPENDENCE = 0.0",
           ("test_prioritized.py",), "no dependent axis dropped (PX4's regression)"),
    Mutant("axis_priority_yaw_first", "controllers/allocation/linear.py",
           "AXIS_PRIORITY = (2, 3, 4, 0, 1, 5)", "AXIS_PRIORITY = (2, 5, 4, 0, 1, 3)",
           ("test_prioritized.py",), "roll dropped instead of yaw"),
    Mutant("desaturation_reduce_only_ignored", "controllers/allocation/prioritized.py",
           "        if reduce_only and gain > 0.0:\n            return\n", "",
           ("test_prioritized.py",), "airmode off raises thrust"),
    Mutant("yaw_in_the_first_mix", "controllers/allocation/prioritized.py",
           "last = 6 if airmode == 2 else 5", "last = 6",
           ("test_prioritized.py",), "yaw mixed before desaturating thrust, roll, pitch"),
    Mutant("flat_pseudo_inverse_on_all_rows", "controllers/allocation/base.py",
           "    rows = matrix[list(axes)]\n", "    rows = matrix[list(axes)] + 1e-3\n",
           ("test_allocators_n.py",), "B⁺ of a flat vehicle from perturbed rows"),
    Mutant("relaxed_hover_feedback_sign", "controllers/allocation/fdi_relaxed_hover.py",
           "            command -= gain[STATES * j + i] * x[i]", "            command += gain[STATES * j + i] * x[i]",
           ("test_relaxed_hover.py",), "the relaxed hover's LQR fed back with the wrong sign"),
    Mutant("relaxed_hover_damping_ignored", "controllers/relaxed_hover.py",
           "        torque = moments @ f - np.cross(omega, inertia @ omega) - damping * omega\n",
           "        torque = moments @ f - np.cross(omega, inertia @ omega)\n",
           ("test_relaxed_hover.py",), "the equilibrium without the yaw damping"),
    Mutant("lost_rotor_held_at_minimum_thrust", "hexarotor/vehicle/builder.py",
           "            forcerange=[min(rotor.thrust_min, 0.0), max(rotor.thrust_max, 0.0)],\n",
           "            forcerange=[rotor.thrust_min, max(rotor.thrust_max, 0.0)],\n",
           ("test_relaxed_hover.py",), "a lost rotor still delivers T_min (the force range excludes 0)"),
    Mutant("ppnnpn_spin_swapped", "models/airframes/hexarotor_ppnnpn.toml",
           'position = [0.1375, -0.238156986041, 0.0]\nspin = "cw"',
           'position = [0.1375, -0.238156986041, 0.0]\nspin = "ccw"',
           ("test_flat_airframes.py", "test_cli.py"), "Du et al.'s PPNNPN with rotor 2's spin flipped"),
    # Issue 22: the rotor stage (hexarotor/physics/rotors.py), faults on the physics, open-loop tests, the log.
    Mutant("motor_up_down_swapped", "hexarotor/physics/rotors.py",
           "                    a, m1, m2 = row[P_A_UP * n + i], row[P_M1_UP * n + i], row[P_M2_UP * n + i]",
           "                    a, m1, m2 = row[P_A_DOWN * n + i], row[P_M1_DOWN * n + i], row[P_M2_DOWN * n + i]",
           ("test_rotor_physics.py",), "τ_down while the rotor speeds up"),
    Mutant("motor_mean_square_without_e2", "hexarotor/physics/rotors.py",
           "mean_square = target * target + 2.0 * target * e * m1 + e * e * m2",
           "mean_square = target * target + 2.0 * target * e * m1",
           ("test_rotor_physics.py",), "the step's mean of ω² without its e² m₂ term"),
    Mutant("motor_mean_is_the_end_state", "hexarotor/physics/rotors.py",
           "            mean = target + e * m1\n", "            mean = target + e * a\n",
           ("test_rotor_physics.py", "test_rotor_scenarios.py"), "the thrust lag applies its end-of-step state"),
    Mutant("motor_discretised_by_euler", "hexarotor/physics/rotors.py",
           "    a = math.exp(-h / tau)\n    return a, (tau / h)", "    a = 1.0 - h / tau\n    return a, (tau / h)",
           ("test_rotor_physics.py",), "Euler's factor 1 − h/τ instead of the exact exp(−h/τ)"),
    Mutant("motor_speed_limits_ignored", "hexarotor/physics/rotors.py",
           "target = min(max(target, row[P_SPEED_MIN * n + i]), row[P_SPEED_MAX * n + i] * sag)", "target = target",
           ("test_rotor_physics.py",), "the commanded speed beyond speed_max and below speed_min"),
    Mutant("motor_off_stops_at_speed_min", "hexarotor/physics/rotors.py",
           "            if row[f + F_OFF] != 0.0:\n                target = 0.0",
           "            if row[f + F_OFF] != 0.0:\n                target = row[P_SPEED_MIN * n + i]",
           ("test_rotor_physics.py",), "a motor switched off idles at speed_min instead of coasting down"),
    Mutant("h_force_not_projected", "hexarotor/physics/rotors.py",
           "qx_, qy_, qz_ = hx - along * ux, hy - along * uy, hz - along * uz", "qx_, qy_, qz_ = hx, hy, hz",
           ("test_rotor_physics.py",), "rotor drag on the whole air velocity, not its part across the axis"),
    Mutant("rolling_moment_sign", "hexarotor/physics/rotors.py",
           "                    mx -= roll * level * qx_", "                    mx += roll * level * qx_",
           ("test_rotor_physics.py",), "the rolling moment's x component with the wrong sign"),
    Mutant("air_velocity_without_wind", "hexarotor/physics/rotors.py",
           "ax, ay, az = qvel[0] - wind0, qvel[1] - wind1, qvel[2] - wind2", "ax, ay, az = qvel[0], qvel[1], qvel[2]",
           ("test_rotor_physics.py",), "the rotors' air velocity ignores the wind"),
    Mutant("body_drag_quadratic_without_sign", "hexarotor/physics/rotors.py",
           "row[body + B_DRAG_QUADRATIC + 2] * abs(vbz) * vbz", "row[body + B_DRAG_QUADRATIC + 2] * vbz * vbz",
           ("test_rotor_physics.py",), "quadratic drag v² that pushes along a fall instead of against it"),
    Mutant("ground_effect_inverted", "hexarotor/physics/rotors.py",
           "boost = delivered * (1.0 / (1.0 - ratio * ratio) - 1.0)", "boost = delivered * (1.0 - ratio * ratio - 1.0)",
           ("test_rotor_physics.py",), "ground effect lowering the thrust"),
    Mutant("rotor_reaction_torque_sign", "hexarotor/physics/rotors.py",
           "acceleration = spin * inertia * (new - x) / h", "acceleration = -spin * inertia * (new - x) / h",
           ("test_rotor_physics.py",), "the reaction of the rotor's spin-up with the wrong sign"),
    Mutant("rotor_gyroscopic_dropped", "hexarotor/physics/rotors.py",
           "momentum = spin * inertia * mean  #", "momentum = 0.0 * spin * inertia * mean  #",
           ("test_rotor_physics.py",), "no gyroscopic torque of the spinning rotors"),
    Mutant("delay_off_by_one", "hexarotor/physics/rotors.py",
           "index = int(row[state + 2 * n + 1]) - min(delay, capacity - 1)",
           "index = int(row[state + 2 * n + 1]) - min(delay, capacity - 1) + 1",
           ("test_rotor_physics.py", "test_rotor_scenarios.py"), "a delayed rotor one step early"),
    Mutant("stuck_motor_keeps_running", "hexarotor/physics/rotors.py",
           "        if hold != 0.0:\n", "        if False:\n",
           ("test_rotor_physics.py", "test_rotor_scenarios.py"), "a stuck motor follows its command"),
    Mutant("damaged_propeller_torque_ignored", "hexarotor/physics/rotors.py",
           "            if torque_factor != 1.0:", "            if False:",
           ("test_rotor_physics.py",), "a damaged propeller's drag torque scaled with its thrust"),
    Mutant("delivered_thrust_of_the_last_substep", "hexarotor/physics/rotors.py",
           "out[i] = row[state + n + i] / count if count > 0.0 else 0.0", "out[i] = row[state + n + i]",
           ("test_rotor_scenarios.py",), "the log's delivered thrust summed, not averaged, over the physics steps"),
    Mutant("substeps_without_rotor_stage", "hexarotor/engine/codegen.py",
           "            if substep > 0:\n                rotor_substeps(ints, work, layout, qpos, qvel, ctrl, qfrc)",
           "            if substep < 0:\n                rotor_substeps(ints, work, layout, qpos, qvel, ctrl, qfrc)",
           ("test_rotor_scenarios.py", "test_env.py"), "the motors integrated once per control step only"),
    Mutant("open_loop_row_one_step_late", "controllers/open_loop.py",
           "if p[1 + k] <= t + 1e-9 * dt:", "if p[1 + k] < t - 1e-9 * dt:",
           ("test_rotor_scenarios.py",), "an open-loop row starts one control step after its time"),
    Mutant("timeseries_columns_shifted", "hexarotor/io/timeseries.py",
           "chunk.column(field)[:rows].reshape(rows, -1)[:, index]",
           "chunk.column(field)[:rows].reshape(rows, -1)[:, 0]",
           ("test_rotor_scenarios.py",), "every column of a field in the Parquet log is its first"),
)

# The style check is left out: a mutant that only breaks the line length is not caught by a test of the law.
PYTEST = ("-q", "-x", "-p", "no:cacheprovider", "--no-header",
          "--deselect", "tests/test_project.py::test_ruff_is_clean")


def copy_tree(destination: Path) -> Path:
    """The working tree (modification times kept, so numba's cache stays valid across mutants), with
    hexarotor/controllers, models and scenarios linked as the wheel maps them (the editable install's import
    hook points at the original tree, which these links shadow)."""
    ignore = shutil.ignore_patterns(".git", ".venv", "build", "dist", "runs", "*.egg-info", ".pytest_cache",
                                    ".ruff_cache", "*.rrd")
    tree = Path(shutil.copytree(ROOT, destination, ignore=ignore, copy_function=shutil.copy2, dirs_exist_ok=True))
    for folder in ("controllers", "models", "scenarios"):
        link = tree / "hexarotor" / folder
        if not link.exists():
            link.symlink_to(Path("..") / folder)
    return tree


def pytest_passes(tree: Path, targets: list[str]) -> tuple[bool, str]:
    # PYTHONPATH: tests that start `python -m hexarotor` in another folder must import the mutated copy too.
    # XDG_CACHE_HOME: the engine's generated kernels of the copy, apart from the user's.
    environment = {**os.environ, "HEXAROTOR_SKIP_WHEEL_TEST": "1", "PYTHONDONTWRITEBYTECODE": "1",
                   "PYTHONPATH": str(tree), "XDG_CACHE_HOME": str(tree / ".cache")}
    # numba's cache checks only a function's own file: a kernel calling a mutated function in another file would
    # keep its old machine code. Every run starts without compiled kernels.
    for cached in [*tree.rglob("*.nbi"), *tree.rglob("*.nbc")]:
        cached.unlink()
    done = subprocess.run([sys.executable, "-m", "pytest", *PYTEST, *targets], cwd=tree, env=environment,
                          capture_output=True, text=True, timeout=1800)
    lines = done.stdout.splitlines()
    failed = [line.removeprefix("FAILED ") for line in lines if line.startswith(("FAILED", "ERROR"))]
    tally = [line for line in lines if " passed" in line or " failed" in line]
    return done.returncode == 0, (failed or tally or [done.stdout[-300:]])[0].strip()[:160]


def check_unmutated(tree: Path) -> None:
    probe = "import hexarotor.controllers as c; print(c.__file__)"
    elsewhere = {**os.environ, "PYTHONPATH": str(tree)}
    where = subprocess.run([sys.executable, "-c", probe], cwd=tree.parent, env=elsewhere, capture_output=True,
                           text=True).stdout.strip()
    if not where.startswith(str(tree)):
        sys.exit(f"mutate: the copy imports hexarotor.controllers from {where}, not from {tree}")
    for mutant in MUTANTS:
        count = (tree / mutant.path).read_text(encoding="utf-8").count(mutant.original)
        if count != 1:
            sys.exit(f"mutate: {mutant.name}: its original text occurs {count} times in {mutant.path} (must be 1)")


def main(arguments: list[str]) -> int:
    tests = None
    if "--tests" in arguments:
        at = arguments.index("--tests")
        tests = Path(arguments[at + 1]).resolve()
        arguments = arguments[:at] + arguments[at + 2:]
    chosen = [m for m in MUTANTS if not arguments or any(w in m.name for w in arguments)]
    with tempfile.TemporaryDirectory(prefix="hexarotor-mutants-") as folder:
        tree = copy_tree(Path(folder) / "tree")
        if tests is not None:
            shutil.rmtree(tree / "tests")
            shutil.copytree(tests, tree / "tests")
        check_unmutated(tree)
        print(f"{len(chosen)} mutants; the unmutated suite first …", flush=True)
        passes, line = pytest_passes(tree, [])
        if not passes:
            sys.exit(f"mutate: the unmutated suite fails in the copy: {line}")
        survivors = []
        for mutant in chosen:
            path = tree / mutant.path
            original, stamp = path.read_text(encoding="utf-8"), path.stat()
            start = time.monotonic()
            try:
                path.write_text(original.replace(mutant.original, mutant.mutated), encoding="utf-8")
                killers = [f"tests/{name}" for name in mutant.killers if (tree / "tests" / name).exists()]
                passes, line = pytest_passes(tree, killers) if killers else (True, "")
                caught_by = "its own tests"
                if passes:
                    passes, line = pytest_passes(tree, [])
                    caught_by = "the full suite"
            finally:  # the copy's own text and time stamp: numba's cache of it stays valid
                path.write_text(original, encoding="utf-8")
                os.utime(path, ns=(stamp.st_atime_ns, stamp.st_mtime_ns))
            verdict = "SURVIVED" if passes else "killed"
            detail = "" if passes else f"by {caught_by}: {line}"
            print(f"{verdict:8}  {mutant.name:34}  {time.monotonic() - start:5.1f} s  {mutant.why}  {detail}",
                  flush=True)
            if passes:
                survivors.append(mutant.name)
        print(f"\n{len(chosen) - len(survivors)} of {len(chosen)} mutants killed"
              + (f"; survivors: {', '.join(survivors)}" if survivors else ""))
        return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
