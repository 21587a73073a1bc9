"""Options several subcommands share: how time series are written, the sensor set."""

from __future__ import annotations

import argparse

from sbr_codegen.cli.args import setting


def add_sensors_argument(p: argparse.ArgumentParser, what: str) -> None:
    """--sensors NAME: the sensor set the EKF reads, ``[sensors] sensor_set`` (checked by
    that key's rule: an unknown set is one line naming the known ones)."""
    p.add_argument("--sensors", type=setting("sensors", "sensor_set"), metavar="NAME",
                   help=what)


def add_series_arguments(p: argparse.ArgumentParser) -> None:
    """--csv and --compress: how the time series are written (timeseries.npz always)."""
    p.add_argument("--csv", action="store_true",
                   help="also write timeseries.csv (text: about 1 s per case)")
    p.add_argument("--compress", action="store_true",
                   help="zlib-compress timeseries.npz (a third of the size, seconds slower)")
