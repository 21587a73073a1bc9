"""`sbr-codegen replay LOG.csv [--sensors NAME] [--fit NAMES] [--case N | --scenario FILE]
[--defaults FILE] [--out DIR] [--json]`: the EKF over a recorded log (the rider's M_R and
L_r with 2-sigma bands, the innovations' whiteness), optionally a batch fit of the robot's
constants, what the log cannot determine and the manoeuvre that would; writes replay.md,
replay.json, the figures and identified.toml (an overlay for --defaults). The robot's
settings (its constants, the EKF's P0, Q and the sensors' noise, counts per revolution)
are the scenario's: case 1's unless told."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from sbr_codegen import atomic
from sbr_codegen.cli import progress
from sbr_codegen.cli.args import case_number, out_folder
from sbr_codegen.cli.options import add_sensors_argument
from sbr_codegen.cli.paths import scenario_file
from sbr_codegen.report import files
from sbr_codegen.report import replay_md as md
from sbr_codegen.runtime import logfile
from sbr_codegen.runtime.scenario import load, load_case
from sbr_codegen.studies import identify
from sbr_codegen.studies.replay import replay


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("log", type=Path, metavar="LOG.csv",
                   help="the log: t, v_theta, v_delta (or v_l, v_r), a sensor set's channels")
    add_sensors_argument(p, "the sensor set of the log's channels (default: the one whose "
                         "channels the header has)")
    p.add_argument("--fit", type=lambda t: [n.strip() for n in t.split(",")], metavar="NAMES",
                   help="constants to fit in batch, e.g. M_R,L_r,K_m,J_v (rows of the "
                        "symbols table)")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--case", type=case_number, help="the robot's settings from case N "
                     "(default 1)")
    src.add_argument("--scenario", type=scenario_file, help="the robot's settings from a "
                     "scenario file (its [rider]: the rider aboard as far as known, held "
                     "by a fit that does not fit it)")
    p.add_argument("--defaults", type=Path, metavar="FILE",
                   help="an overlay of defaults.toml (e.g. an earlier identified.toml)")
    p.add_argument("--out", type=Path, help="output folder (default results/replay)")
    p.add_argument("--json", action="store_true", help="print replay.json on stdout")


def run(args: argparse.Namespace) -> int:
    sc = load(args.scenario, args.defaults) if args.scenario is not None else \
        load_case(args.case or 1, args.defaults)
    names = identify.fittable(args.fit) if args.fit is not None else None
    final = out_folder(args.out or Path("results") / "replay")
    log = logfile.read(args.log, sc, args.sensors)
    passes = 1 + (identify.PASSES if names else 1)
    with progress.bar(passes, "pass", quiet=args.json) as bar:
        result = replay(log, sc, names, tick=lambda: bar.update(1))
    j = md.to_json(result)
    with atomic.staged_folder(final) as out:
        atomic.write_text(out / "replay.md", md.markdown(result))
        files.write_json(out / "replay.json", j)
        atomic.write_text(out / "identified.toml", md.identified_toml(result))
        files.save_figure(md.estimates_figure(result), out / "estimates.png")
        files.save_figure(md.channels_figure(result), out / "channels.png")
    if args.json:
        sys.stdout.write(files.to_json(j))
        return 0
    for n, e in j["ekf"].items():
        print(f"{n}: {e['estimate']:.6g} +- {e['two_sigma']:.3g} (EKF, 2 sigma)")
    coloured = [c["channel"] for c in j["whiteness"] if not c["white"]]
    print("innovations white in every channel" if not coloured else
          f"innovations not white in {', '.join(coloured)}")
    info = result.information
    for i, n in enumerate(info.names):
        print(f"{'fit' if names else 'log'}: {n} = {info.values[i]:.6g} (standard error "
              f"{md._g(info.se[i])}){'' if info.identified(n) else ', not identified'}")
    for a in result.advice:
        print(a)
    print(f"wrote {final}")
    return 0
