"""Which modules are mutated, with which tests, and what is left out (and why).

Each module is mutated with its own test files only: a mutant then runs the few tests that
call the mutated function (mutmut 3 records which tests reach which function), not the
whole suite, which keeps a run practical on two cores.

The inputs of the generated code (``derivation/``, ``codegen/``) are tested here without
the committed ``generated/`` C: a mutant of them does not change the compiled library
until ``make regenerate``, so a test comparing the compiled code with SymPy would kill
every such mutant for the wrong reason (staleness), and a test using only the compiled
code could kill none. Their tests therefore check the SymPy and CasADi objects built in
the test process; the end-to-end path (mutate, regenerate, test) is covered by the hand
mutants of :mod:`tests.mutation.hand`.
"""

from __future__ import annotations

#: module -> its tests (files, or test ids where a file's other tests only reach the module
#: through slow end-to-end runs; paths relative to the checkout).
MODULES: dict[str, tuple[str, ...]] = {
    # runtime
    "sbr_codegen/runtime/metrics.py": ("tests/test_metrics.py", "tests/test_metrics_edges.py",
                                       "tests/test_metrics_reasons.py"),
    "sbr_codegen/runtime/comparison.py": ("tests/test_metrics.py", "tests/test_metrics_edges.py",
                                          "tests/test_metrics_reasons.py"),
    "sbr_codegen/runtime/signals.py": ("tests/test_signals.py",),
    **{f"sbr_codegen/runtime/scenario/{m}.py": (
        "tests/test_scenarios.py", "tests/test_scenario_rules.py", "tests/test_scenario_errors.py",
        "tests/test_scenario_consistency.py", "tests/test_scenario_sources.py",
        "tests/test_scenario_refusals.py", "tests/test_scenario_matrices.py")
       for m in ("__init__", "rules", "sections", "overlays", "consistency")},
    "sbr_codegen/runtime/sim.py": (*(f"tests/test_sim.py::{t}" for t in (
        "test_unstable_configuration_falls_cleanly",
        "test_open_loop_unstable_plant_falls_with_zero_gains_on_the_pitch",
        "test_ekf_mass_converges_at_upper_limit_and_esmc_stays_bounded",
        "test_smc_never_sees_the_true_rider")),
        "tests/test_rollout.py::test_batch_results_independent_of_batch_size_and_threads",
        *(f"tests/test_closed_loops.py::{t}" for t in (
            "test_reference_with_noise_saturation_and_disturbance",
            "test_reference_falls_at_the_same_step", "test_reference_with_friction_in_the_plant")),
        "tests/test_nonfinite.py", "tests/test_sweep_summaries.py", "tests/test_sim_face.py",
        "tests/test_sim_limits.py",
        "tests/test_controllers.py::test_lqr_rollouts_equal_the_per_step_loop",
        *(f"tests/test_sensing.py::{t}" for t in (  # a sensor set's readings (run.z)
            "test_the_ekf_reads_the_plants_sensors_with_noise_bias_and_counts",
            "test_every_accelerometer_sample_lost_for_a_second"))),
    "sbr_codegen/runtime/compiled.py": ("tests/test_generated.py", "tests/test_compiled_face.py",
                                        "tests/test_batch.py", "tests/test_compiled_signatures.py"),
    "sbr_codegen/runtime/limits.py": ("tests/test_hardening.py", "tests/test_limits_estimates.py"),
    "sbr_codegen/runtime/lqr.py": ("tests/test_controllers.py", "tests/test_lqr_design.py"),
    "sbr_codegen/runtime/controllers.py": ("tests/test_controllers.py",
                                           "tests/test_controller_registry.py"),
    "sbr_codegen/runtime/sensing.py": ("tests/test_sensing.py",),
    "sbr_codegen/runtime/sensors.py": ("tests/test_sensors.py", "tests/test_sensing.py"),
    "sbr_codegen/runtime/control_face.py": ("tests/test_control_face.py",),
    "sbr_codegen/runtime/scipy_face.py": ("tests/test_scipy_face.py",),
    "sbr_codegen/runtime/plants/inductance.py": ("tests/test_inductance_plant.py",),
    "sbr_codegen/runtime/plants/mjcf.py": ("tests/test_mujoco_plant.py",),
    "sbr_codegen/runtime/plants/mujoco.py": (
        "tests/test_mujoco_plant.py", "tests/test_mujoco_crosscheck.py",
        *(f"tests/test_sensing.py::{t}" for t in (  # the twin's own sensor elements (attach)
            "test_mujoco_gyros_read_the_generated_h_at_placed_states",
            "test_mujoco_sensors_along_a_run_read_the_generated_h"))),
    # studies
    "sbr_codegen/bench/convergence.py": ("tests/test_convergence.py",
                                           "tests/test_convergence_parts.py"),
    "sbr_codegen/studies/reproduce/cases.py": (
        "tests/test_verdicts.py", "tests/test_cases_parts.py",
        "tests/test_sim.py::test_reproduce_end_to_end_on_a_short_duration"),
    "sbr_codegen/studies/reproduce/sweep.py": (
        "tests/test_rollout.py", "tests/test_sweep_summaries.py", "tests/test_sweep_grid.py"),
    "sbr_codegen/studies/reproduce/boundary.py": (
        "tests/test_boundary.py::test_bisection_finds_every_map_with_one_change_per_line",
        "tests/test_boundary.py::test_max_runs_is_fewer_than_the_grid_beyond_four_points"),
    # codegen: the CasADi functions built in the test process
    "sbr_codegen/codegen/functions.py": ("tests/test_codegen_functions.py",),
    "sbr_codegen/codegen/collected.py": ("tests/test_collected.py",),
    "sbr_codegen/codegen/hoisting.py": ("tests/test_hoisting.py",),
    "sbr_codegen/codegen/measurement_update.py": ("tests/test_measurement_update.py",
                                                  "tests/test_codegen_functions.py"),
    "sbr_codegen/codegen/sensor_functions.py": ("tests/test_sensor_functions.py",),
    "sbr_codegen/codegen/replay_functions.py": ("tests/test_replay_functions.py",),
    "sbr_codegen/codegen/sympy2casadi.py": ("tests/test_sympy2casadi.py",
                                            "tests/test_codegen_functions.py"),
    # derivation: SymPy only, exact checks against the paper and symbolic identities
    "derivation/newton.py": ("tests/test_derivation.py", "tests/test_friction.py",
                             "tests/test_derivation_items.py"),
    "derivation/smc.py": ("tests/test_derivation.py", "tests/test_derivation_items.py"),
    "derivation/check.py": ("tests/test_derivation.py", "tests/test_cli_diff.py"),
    "derivation/printed.py": ("tests/test_derivation.py", "tests/test_derivation_items.py"),
    "derivation/symbols.py": ("tests/test_symbols.py", "tests/test_derivation.py",
                              "tests/test_friction.py"),
    "derivation/lagrange.py": ("tests/test_lagrange.py", "tests/test_friction.py"),
    "derivation/observability.py": ("tests/test_observability.py",),
    "derivation/slope.py": ("tests/test_slope.py",),
    "derivation/inductance.py": ("tests/test_inductance.py",),
    # slow: every mutant reruns the whole audit, a calibration or an export build
    "sbr_codegen/studies/audit.py": ("tests/test_audit.py",),
    "sbr_codegen/studies/identifiability.py": ("tests/test_identifiability.py",),
    "sbr_codegen/studies/inductance.py": ("tests/test_inductance_study.py",),
    "derivation/variants.py": ("tests/test_audit.py", "tests/test_variants.py"),
    **{f"sbr_codegen/studies/calibration/{m}.py": ("tests/test_calibrate.py",
                                                    "tests/test_classify.py",
                                                    "tests/test_calibration_parts.py")
       for m in ("calibrate", "classify", "evaluate", "flat", "open_settings")},
    "sbr_codegen/studies/claims/catalog.py": ("tests/test_calibrate.py",
                                              "tests/test_calibration_parts.py"),
    "sbr_codegen/studies/claims/rules.py": ("tests/test_verdicts.py",),
    "sbr_codegen/studies/claims/paper.py": (
        "tests/test_verdicts.py", "tests/test_scenario_rules.py", "tests/test_hardening.py"),
    "sbr_codegen/studies/reproduce/reproduction.py": (
        "tests/test_verdicts.py", "tests/test_outputs.py",
        "tests/test_sim.py::test_reproduce_end_to_end_on_a_short_duration"),
    "sbr_codegen/studies/reproduce/table7.py": ("tests/test_table7.py",),
    "sbr_codegen/studies/sensors.py": ("tests/test_sensors_study.py",),
    "sbr_codegen/studies/crosscheck.py": ("tests/test_mujoco_crosscheck.py",),
    "sbr_codegen/studies/crosscheck_firmware.py": ("tests/test_mujoco_crosscheck.py",),
    "sbr_codegen/runtime/logfile.py": ("tests/test_replay.py", "tests/test_logfile.py"),
    "sbr_codegen/runtime/replay.py": ("tests/test_replay.py",),
    "sbr_codegen/studies/identify.py": ("tests/test_replay.py", "tests/test_identify.py"),
    "sbr_codegen/studies/replay.py": ("tests/test_replay.py",),
    "sbr_codegen/codegen/export.py": ("tests/test_export.py",),
    "sbr_codegen/codegen/export_sensors.py": ("tests/test_export_sensors.py",),
    "sbr_codegen/codegen/cprint.py": ("tests/test_export.py", "tests/test_cprint.py"),
}

#: Modules left out of the default run (each mutant reruns the whole audit, a short
#: calibration or compiles and runs the exported package: seconds per mutant); --all or
#: --modules NAME includes them.
SLOW = ("audit", "variants", "calibrate", "catalog", "reproduction", "classify", "evaluate",
        "flat", "open_settings", "table7", "export", "export_sensors", "cprint", "crosscheck",
        "crosscheck_firmware", "identify", "replay")

#: Modules of the core that are not mutated, and why.
LEFT_OUT: dict[str, str] = {
    "sbr_codegen/bench/suite.py":
        "measures time; the project never asserts a timing, so no test can tell a changed "
        "repetition count or timer from the real one",
    "sbr_codegen/bench/controllers.py": "measures time, as bench.py",
    "sbr_codegen/studies/replay_speed.py": "measures time (replay's entries of bench), as "
        "bench.py",
    "sbr_codegen/bench/firmware.py":
        "measures time and code size of the exported package, as bench.py",
    "sbr_codegen/codegen/emit.py":
        "writes files; checked byte for byte by the staleness gate and for determinism "
        "(tests/test_codegen_golden.py), where every mutant is killed for staleness alone",
    "sbr_codegen/codegen/header.py": "part of the emitted header, as emit.py",
    "sbr_codegen/codegen/changes.py":
        "diff --against-generated: compares the derivation with the committed manifest, "
        "so every derivation mutant changes its output; checked by the staleness gate",
    "sbr_codegen/codegen/models.py":
        "names the SymPy sources of each model; a change only shows after make regenerate, "
        "so it is covered by the hand mutants (regenerated) and the closed-loop tests",
}

def _short(path: str, qualified: bool = False) -> str:
    """The file's stem (a package's ``__init__``: the package's name), or with its
    folder (``scenario.rules``) when ``qualified``."""
    folder, _, stem = path.removesuffix(".py").rpartition("/")
    parent = folder.rpartition("/")[2]
    return parent if stem == "__init__" else f"{parent}.{stem}" if qualified else stem


_STEMS = [_short(path) for path in MODULES]
#: Short names for --modules: the stem, or folder.stem where two modules share a stem.
SHORT = {_short(path, _STEMS.count(_short(path)) > 1): path for path in MODULES}
