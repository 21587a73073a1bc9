"""`sbr-codegen simulate --case N | --scenario FILE.toml [--out DIR] [--controllers LIST]
[--csv] [--compress] [--summary-only] [--log-out FILE.csv]`: the scenario's controllers
(ESMC and SMC by default) side by side on one scenario; writes the time series,
summary.json and the figures
(``--summary-only``: summary.json alone, from runs that keep no time series;
``--log-out``: the first controller's robot's log, :mod:`sbr_codegen.runtime.logfile`)."""

from __future__ import annotations

import argparse
from pathlib import Path

from sbr_codegen import atomic
from sbr_codegen.cli.args import (
    UsageError,
    case_number,
    controller_list,
    out_folder,
    setting,
)
from sbr_codegen.cli.options import add_sensors_argument, add_series_arguments
from sbr_codegen.cli.paths import scenario_file, writable_file
from sbr_codegen.report import files, plots
from sbr_codegen.runtime import limits, logfile
from sbr_codegen.runtime.plants import REGISTRY as PLANTS
from sbr_codegen.runtime.scenario import load, load_case
from sbr_codegen.studies.reproduce import cases


def add_arguments(p: argparse.ArgumentParser) -> None:
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--case", type=case_number, help="the paper's case 1-7")
    src.add_argument("--scenario", type=scenario_file,
                     help="a scenario TOML file, or a shipped one by name (slope5)")
    p.add_argument("--out", type=Path, help="output folder (default results/caseN)")
    p.add_argument("--duration", type=setting("simulation", "duration"),
                   help="override the duration [s]")
    p.add_argument("--model", choices=PLANTS, help="override the plant model (mujoco: the "
                   "MuJoCo twin, the mujoco extra)")
    p.add_argument("--controllers", type=controller_list,
                   help="controllers to run, e.g. ESMC,SMC,LQR,ELQR (default: the scenario's)")
    p.add_argument("--defaults", type=Path, metavar="FILE",
                   help="an overlay of defaults.toml, e.g. a calibration's calibrated.toml")
    add_sensors_argument(p, "the sensor set the EKF reads (default the scenario's: "
                         "full_state; imu_encoders: gyros, accelerometer and encoders, the "
                         "controllers then on the EKF's estimate)")
    add_series_arguments(p)
    p.add_argument("--log-out", type=Path, metavar="FILE.csv",
                   help="also write what the robot of the first controller would have "
                        "recorded (replay's log format: its inputs and sensor readings)")
    p.add_argument("--summary-only", action="store_true",
                   help="keep no time series (long runs): summary.json only, no figures")


#: The option of a setting whose name differs from its key.
OPTION = {"sensor_set": "sensors"}


def _fmt(v, spec: str) -> str:
    return "—" if v is None else format(v, spec)


def _shown(v) -> str:
    return f"{v:g}" if isinstance(v, float) else ",".join(v) if isinstance(v, tuple) else v


def run(args: argparse.Namespace) -> int:
    sc = load_case(args.case, args.defaults) if args.case is not None else \
        load(args.scenario, args.defaults)
    changes = {k: v for k, v in (("duration", args.duration), ("model", args.model),
                                 ("controllers", args.controllers),
                                 ("sensor_set", args.sensors)) if v is not None}
    origin = " ".join(f"--{OPTION.get(k, k)} {_shown(v)}" for k, v in changes.items()) or None
    sc = sc.with_changes(origin, **changes)
    n_runs = len(sc.simulation.controllers)
    limits.check(limits.runs(sc, n_runs, kept=0 if args.summary_only else n_runs), sc.limits,
                 sc.source if origin is None else f"{sc.source} with {origin}",
                 "use a shorter duration", None if args.summary_only else "--summary-only")
    final = out_folder(args.out or Path("results") / (f"case{args.case}" if args.case else sc.name))
    if args.log_out is not None and args.summary_only:
        raise UsageError("--log-out needs the time series; drop --summary-only")
    log_out = None if args.log_out is None else writable_file(args.log_out, "--log-out")
    with atomic.staged_folder(final) as out:
        if args.summary_only:
            result = cases.run_summary(sc)
        else:
            runs, result = cases.run_scenario(sc)
            if log_out is not None:  # the first controller's robot
                first = runs[sc.simulation.controllers[0]]
                log_text = logfile.rows_text(*logfile.recorded(first, sc), sc.sensors.sensor_set)
            files.write_timeseries(runs, out, with_csv=args.csv, compress=args.compress)
            files.save_figure(plots.case_figure(runs, sc.title), out / "states.png")
            if "ESMC" in runs:
                files.save_figure(plots.ekf_figure(runs["ESMC"], (sc.rider.M_R, sc.rider.L_r),
                                                   f"{sc.title}: EKF"), out / "ekf.png")
        summary = {"settings": cases.settings_of(sc), "scenario": sc.name,
                   "summary_only": args.summary_only, **result.to_json()}
        files.write_json(out / "summary.json", summary)
        if log_out is not None:  # last, so a refused or failed run writes no log
            atomic.write_text(log_out, log_text)
    for c in sc.simulation.controllers:
        m = summary[c]
        state = f"fell at t = {m['fell_at']:.6g} s" if m["fell"] else "upright"
        skipped = f"; {m['skipped']} readings skipped" if m.get("skipped") else ""
        print(f"{c:<4}: {state}; max|theta_P| after {sc.simulation.skip:g} s = "
              f"{_fmt(m['max_abs_theta_after_skip'], '.3g')}; initial v_theta = "
              f"{_fmt(m['v_theta_initial'], '.3f')} V{skipped}")
    print(f"wrote {final}")
    return 0
