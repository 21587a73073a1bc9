"""Output files: the time-series writers (NPZ, CSV) and `reproduce` on one or two processes."""

import csv
import json
import zipfile

import numpy as np
import pytest

from sbr_codegen.cli import main
from sbr_codegen.report import files
from sbr_codegen.runtime import sim
from sbr_codegen.runtime.scenario import load_case


@pytest.fixture(scope="module")
def runs():
    """Case 1 over 7.5 s: SMC falls at 6.917 s, ESMC stays up (the fallen run first)."""
    sc = load_case(1).with_changes(duration=7.5)
    return {c: sim.simulate(sc, c) for c in ("SMC", "ESMC")}


def test_csv_holds_every_sample_and_blanks_after_a_fall(runs, tmp_path):
    files.write_timeseries(runs, tmp_path, with_csv=True)
    raw = (tmp_path / "timeseries.csv").read_bytes()
    assert raw.count(b"\r\n") == raw.count(b"\n") == 7501  # header + one row per step
    rows = list(csv.reader(raw.decode().splitlines()))
    header, body = rows[0], rows[1:]
    assert header[:3] == ["t", "SMC_theta_p", "SMC_theta_p_dot"] and len(header) == 23
    fell = len(runs["SMC"].u)
    assert fell == 6916 and len(body) == len(runs["ESMC"].u) == 7500
    for k in (0, 1, fell - 1, fell, 7499):
        row = body[k]
        assert row[0] == f"{k * 1e-3:.6f}"
        for j, (name, r) in enumerate(runs.items()):
            cells = row[1 + 11 * j: 12 + 11 * j]
            if k >= len(r.u):
                assert cells == [""] * 11, (name, k)
                continue
            want = np.r_[r.x[k], r.u[k], r.estimate[k], r.ref[k, 3]]
            np.testing.assert_allclose([float(c) for c in cells], want, rtol=1e-9, atol=0)


def test_npz_uncompressed_by_default_and_compressed_on_request(runs, tmp_path):
    files.write_timeseries(runs, tmp_path / "plain")
    files.write_timeseries(runs, tmp_path / "small", compress=True)
    assert not (tmp_path / "plain" / "timeseries.csv").exists()
    kinds = {d: {i.compress_type
                 for i in zipfile.ZipFile(tmp_path / d / "timeseries.npz").infolist()}
             for d in ("plain", "small")}
    assert kinds == {"plain": {zipfile.ZIP_STORED}, "small": {zipfile.ZIP_DEFLATED}}
    a, b = (np.load(tmp_path / d / "timeseries.npz") for d in ("plain", "small"))
    assert set(a.files) == set(b.files) and all(np.array_equal(a[k], b[k], equal_nan=True)
                                                for k in a.files)
    np.testing.assert_array_equal(a["SMC_x"], runs["SMC"].x)


def test_reproduce_on_two_processes_writes_what_one_process_writes(tmp_path):
    outs = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"jobs{jobs}"
        assert main(["reproduce", "--out", str(out), "--cases", "1,5", "--duration", "0.5",
                     "--jobs", jobs]) == 0
        summary = json.loads((out / "summary.json").read_text())
        assert set(summary.pop("profile_seconds")) == {"simulate", "metrics", "files",
                                                       "figures", "sweep"}
        summary.pop("elapsed_seconds")
        names = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
        outs[jobs] = summary, (out / "report.md").read_text(), names
    assert outs["1"] == outs["2"]
    assert "case5/timeseries.npz" in outs["1"][2] and "sweep/sweep.png" in outs["1"][2]
