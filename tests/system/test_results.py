"""Results files: exact round trips, metadata, atomic and partial output, interrupts, memory.

The runs that must be interrupted or measured run ``quadfmu simulate`` in a subprocess, as a
user does.
"""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from quadfmu.cli import main
from quadfmu.engine import COLUMNS, simulate_direct
from quadfmu.results import Recorder, Result, ResultsFileError, ResultsWriteError, read, write
from quadfmu.results.files import partial_path, writer_for

ROOT = Path(__file__).resolve().parents[2]


def _hard_floats(n: int = 20_000) -> np.ndarray:
    """Random bit patterns (every exponent, subnormals), signed zeros, extremes, and values whose
    shortest form is long or short (0.1, 1/3, 2**53 + 2)."""
    rng = np.random.default_rng(7)
    bits = rng.integers(0, 2**64, n, dtype=np.uint64, endpoint=False)
    x = bits.view(np.float64)
    x = x[np.isfinite(x)]
    special = [0.0, -0.0, 5e-324, -2.2250738585072014e-308, 1.7976931348623157e308, 0.1, 1 / 3,
               9007199254740994.0, 1e16, 1e-5, 123456789.123456789, math.inf, -math.inf]
    return np.concatenate([special, x, rng.standard_normal(n) * 10.0 ** rng.integers(-300, 300, n)])


def _bits(a) -> np.ndarray:
    return np.asarray(a, dtype=np.float64).view(np.uint64)


@pytest.mark.parametrize("ext", [".csv", ".parquet"])
def test_every_float_round_trips_exactly_through_both_formats_and_pandas(tmp_path, ext):
    values = _hard_floats()
    t = np.arange(len(values)) * 1e-3
    res = Result.from_columns(["time", "a.x", "a.nan"], [t, values, np.full(len(values), math.nan)])
    path = write(res, tmp_path / f"r{ext}")
    back = read(path)
    assert back.names == res.names and len(back) == len(res)
    assert np.array_equal(_bits(back.array("a.x")), _bits(values))  # bit for bit, -0.0 included
    assert np.array_equal(_bits(back.array("time")), _bits(t))
    assert np.isnan(back.array("a.nan")).all()
    frame = pd.read_csv(path) if ext == ".csv" else pd.read_parquet(path)
    assert list(frame.columns) == list(res.names)
    assert np.array_equal(_bits(frame["a.x"].to_numpy()), _bits(values))


def test_a_run_written_by_the_cli_reads_back_equal_to_the_run_in_memory(tmp_path):
    ref = simulate_direct(stop_time=2.0)
    for ext in (".csv", ".parquet"):
        out = tmp_path / f"r{ext}"
        assert main(["simulate", "--engine", "direct", "--stop-time", "2", "--quiet",
                     "--output", str(out)]) == 0
        back = read(out)
        assert back.names == COLUMNS and "partial" not in back.meta
        assert np.array_equal(back.array(), ref.array())
    with (tmp_path / "r.csv").open() as fh:
        assert fh.readline().rstrip("\n") == ",".join(COLUMNS)  # the plain header of before


def test_parquet_carries_units_descriptions_and_the_run(built, tmp_path):
    out = tmp_path / "r.parquet"
    assert main(["simulate", str(built.ssp), "--stop-time", "0.5", "--quiet", "--output", str(out),
                 "--param", "controller.rho=15", "--algorithm", "jacobi"]) == 0
    schema = pq.read_schema(out)
    theta = schema.field("plant.theta").metadata
    assert theta[b"unit"] == b"rad" and b"Pitch" in theta[b"description"]
    assert schema.field("controller.Omega1").metadata[b"unit"] == b"rad/s"
    assert schema.field("time").metadata[b"unit"] == b"s"
    run = json.loads(schema.metadata[b"quadfmu"])
    assert run["engine"] == "fmpy" and run["algorithm"] == "jacobi" and run["step"] == 0.001
    assert run["parameters"]["controller.rho"] == 15.0 and "plant.Iy" in run["parameters"]
    assert run["quadfmu_version"] and run["stop_time"] == 0.5
    back = read(out)
    assert back.meta["signals"]["plant.theta"][0] == "rad" and back.meta["algorithm"] == "jacobi"
    # the direct engine has no model description: the units come from the adapters' tables
    out = tmp_path / "d.parquet"
    assert main(["simulate", "--engine", "direct", "--stop-time", "0.1", "--quiet",
                 "--output", str(out)]) == 0
    assert read(out).meta["signals"]["wind.tau_wind_y"][0] == "N.m"
    assert json.loads(pq.read_schema(out).metadata[b"quadfmu"])["parameters"]["plant.m"] > 0


@pytest.mark.parametrize("engine", ["fmpy", "direct"])
def test_record_and_decimate_limit_what_is_written(built, tmp_path, engine):
    out = tmp_path / "r.csv"
    args = ["simulate", "--stop-time", "1", "--quiet", "--output", str(out),
            "--record", "plant.theta,controller.Omega1", "--decimate", "10"]
    args += ["--engine", "direct"] if engine == "direct" else [str(built.ssp)]
    assert main(args) == 0
    back = read(out)
    assert back.names == ("time", "plant.theta", "controller.Omega1") and len(back) == 101
    ref = simulate_direct(stop_time=1.0)
    assert np.array_equal(back.array("plant.theta"), ref.array("plant.theta")[::10])


DIVERGE = {"plant.Ix": "1e-9", "plant.Kmx": "0", "controller.rho": "1e6", "controller.Omega_max": "1e12"}
"""Parameters with which the closed loop diverges about 1 s into the run."""


def _params(values: dict[str, str]) -> list[str]:
    return [a for k, v in values.items() for a in ("--param", f"{k}={v}")]


def test_a_failing_run_keeps_the_previous_file_and_writes_the_partial_one(built, tmp_path, capsys):
    keep = tmp_path / "keep.csv"
    assert main(["simulate", str(built.ssp), "--stop-time", "2", "--quiet", "--output", str(keep)]) == 0
    before = keep.read_bytes()
    capsys.readouterr()
    # refused before the run: nothing written at all
    assert main(["simulate", str(built.ssp), "--stop-time", "2", "--quiet", "--output", str(keep),
                 "--param", "plant.m=0"]) == 2
    assert keep.read_bytes() == before and not partial_path(keep).exists()
    capsys.readouterr()
    # failing during the run: the old file stays, the rows up to the failure go beside it
    assert main(["simulate", str(built.ssp), "--stop-time", "2", "--quiet", "--output", str(keep)]
                + _params(DIVERGE)) == 1
    assert keep.read_bytes() == before  # not a header-only file, as before
    partial = read(partial_path(keep))
    assert 100 < len(partial) < 2001 and partial.meta["partial"].startswith("plant: ")
    assert "diverged" in partial.meta["partial"]
    lines = partial_path(keep).read_text().splitlines()
    assert lines[-1].startswith("# partial: plant: ") and len(lines) == len(partial) + 2
    err = capsys.readouterr().err
    assert (f"wrote {partial_path(keep)} ({len(partial)} rows, up to the failure); "
            f"{keep} left as it was") in err
    assert pd.read_csv(partial_path(keep), comment="#").shape == (len(partial), len(COLUMNS))
    # the same with the direct engine and Parquet: the reason in the file's metadata
    out = tmp_path / "div.parquet"
    assert main(["simulate", "--engine", "direct", "--stop-time", "3", "--quiet", "--output", str(out)]
                + _params(DIVERGE)) == 1
    assert not out.exists()
    div = read(partial_path(out))
    assert 100 < len(div) < 3001 and " failed at t = " in div.meta["partial"]
    assert pq.read_metadata(partial_path(out)).metadata[b"quadfmu.partial"] == div.meta["partial"].encode()
    assert np.array_equal(div.array("time"), np.arange(len(div)) * 1e-3)
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def _wait_for_data(folder: Path, proc: subprocess.Popen, timeout: float = 60.0) -> None:
    """Until the run has streamed a first chunk to its temporary file."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        tmp = [p for p in folder.iterdir() if p.name.endswith(".tmp")]
        if tmp and tmp[0].stat().st_size > 100_000:
            return
        time.sleep(0.05)
    proc.kill()
    raise AssertionError("the run wrote nothing in time")


@pytest.mark.parametrize("sig, engine, ext", [(signal.SIGINT, "fmpy", ".csv"),
                                              (signal.SIGTERM, "fmpy", ".parquet"),
                                              (signal.SIGINT, "direct", ".parquet"),
                                              (signal.SIGTERM, "direct", ".csv")])
def test_an_interrupt_mid_run_writes_the_partial_file_and_exits_cleanly(built, tmp_path, sig, engine, ext):
    out_dir, tmpdir = tmp_path / "out", tmp_path / "tmp"
    out_dir.mkdir()
    tmpdir.mkdir()
    out = out_dir / f"r{ext}"
    out.write_text("the previous results\n")
    cmd = [sys.executable, "-m", "quadfmu.cli", "simulate", "--stop-time", "300", "--output", str(out)]
    cmd += ["--engine", "direct"] if engine == "direct" else [str(built.ssp)]
    env = {**os.environ, "TMPDIR": str(tmpdir)}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_data(out_dir, proc)
    proc.send_signal(sig)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + sig, stderr
    last = stderr.strip().splitlines()[-1]
    assert "Traceback" not in stderr and "fmi2" not in stderr and "FMU" not in stderr, stderr
    assert last.startswith(f"quadfmu simulate: interrupted by {signal.Signals(sig).name} at t = ")
    assert f"wrote {partial_path(out)}" in last and f"{out} left as it was" in last
    assert out.read_text() == "the previous results\n"
    partial = read(partial_path(out))
    assert len(partial) > 4000 and partial.names == COLUMNS
    assert partial.meta["partial"].startswith(f"interrupted by {signal.Signals(sig).name} at t = ")
    assert np.array_equal(partial.array("time"), np.arange(len(partial)) * 1e-3)
    assert np.array_equal(partial.array("plant.theta"),
                          simulate_direct(stop_time=(len(partial) - 1) * 1e-3).array("plant.theta"))
    assert list(tmpdir.iterdir()) == []  # the unpacked SSP and FMUs are gone
    assert sorted(p.name for p in out_dir.iterdir()) == sorted([out.name, partial_path(out).name])


def _peak_rss_mb(stop_time: float, out: Path) -> float:
    code = ("import resource, sys; from quadfmu.cli import main; "
            f"rc = main(['simulate', '--engine', 'direct', '--stop-time', '{stop_time}', '--quiet', "
            f"'--output', {str(out)!r}]); "
            "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024); sys.exit(rc)")
    run = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    return float(run.stdout.split()[-1])


def test_memory_is_flat_in_the_length_of_the_run(tmp_path):
    short = _peak_rss_mb(10, tmp_path / "a.csv")
    long = _peak_rss_mb(100, tmp_path / "b.csv")
    assert len(read(tmp_path / "b.csv")) == 100_001
    # rows held in memory would add 40 MB (8 bytes x 50 columns x 90,000 rows) or, as tuples,
    # 180 MB; streamed, the run holds a few chunks whatever its length
    assert long < short + 20, (short, long)


@pytest.mark.parametrize("case", ["directory", "unwritable", "under a file", "the ssp", "the plant fmu",
                                  "extension", "plot extension", "plot is the output"])
def test_a_bad_output_path_is_refused_before_the_run(built, tmp_path, capsys, case):
    ssp = str(built.ssp)
    args = {"directory": ["--output", str(tmp_path)],
            "unwritable": ["--output", "/proc/results.csv"],
            "under a file": ["--output", str(built.ssp / "r.csv")],
            "the ssp": ["--output", ssp],
            "the plant fmu": ["--plant", str(built.fmus["plant"]), "--output", str(built.fmus["plant"])],
            "extension": ["--output", str(tmp_path / "r.xyz")],
            "plot extension": ["--output", str(tmp_path / "r.csv"), "--plot", str(tmp_path / "x.xyz")],
            "plot is the output": ["--output", str(tmp_path / "r.csv"), "--plot", str(tmp_path / "r.csv")],
            }[case]
    before = built.ssp.read_bytes()
    started = time.perf_counter()
    assert main(["simulate", ssp, "--stop-time", "5", "--quiet"] + args) == 2
    assert time.perf_counter() - started < 5.0  # refused, not run
    err = capsys.readouterr().err.strip()
    assert err.startswith("quadfmu simulate: error: --") and len(err.splitlines()) == 1, err
    expected = {"directory": "is a directory", "unwritable": "cannot create files in /proc",
                "under a file": "is not a directory", "the ssp": "which this run reads",
                "the plant fmu": "which this run reads", "extension": "unsupported extension '.xyz'",
                "plot extension": "--plot", "plot is the output": "which this run reads or writes"}[case]
    assert expected in err
    assert built.ssp.read_bytes() == before
    assert not list(tmp_path.glob("r*"))


class _FailingWriter:
    """A writer whose disk fills up at its second chunk."""

    def __init__(self, target: Path) -> None:
        self.target = target
        self.chunks = 0
        self.discarded = False

    def open(self, columns, meta, signals) -> None:
        pass

    def write(self, chunk, rows) -> None:
        self.chunks += 1
        if self.chunks == 2:
            raise OSError(28, "No space left on device")

    def close(self, partial):
        raise AssertionError("a failed writer is discarded, not closed")

    def discard(self) -> None:
        self.discarded = True


def test_a_writer_that_fails_stops_the_run_with_the_file_named_not_a_component(tmp_path):
    failing = _FailingWriter(tmp_path / "full.csv")
    good = tmp_path / "good.csv"
    recorder = Recorder([failing, writer_for(good)], keep=(), chunk_rows=100)
    with pytest.raises(ResultsWriteError, match="cannot write .*full.csv: .*No space left"):
        simulate_direct(stop_time=5.0, recorder=recorder)
    assert failing.discarded and not good.exists()
    kept = read(partial_path(good))  # the other file keeps what was recorded, as partial
    assert 100 <= len(kept) < 5001 and "No space left" in kept.meta["partial"]
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_chunks_kept_columns_and_rows_agree_whatever_the_chunk_size(tmp_path):
    ref = simulate_direct(stop_time=0.5)
    rec = Recorder([writer_for(tmp_path / "r.parquet")], keep=["plant.theta"], chunk_rows=7)
    res = simulate_direct(stop_time=0.5, recorder=rec)
    assert res.names == ("time", "plant.theta") and rec.rows == len(ref) == 501
    assert res.column("plant.theta") == ref.column("plant.theta")
    assert np.array_equal(read(tmp_path / "r.parquet").array(), ref.array())
    assert ref.rows[-1] == tuple(ref.array()[-1]) and len(ref.rows[2:5]) == 3


def test_read_names_what_is_wrong_with_a_file(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time,x\n0,1\n1,oops\n")
    with pytest.raises(ResultsFileError, match="bad.csv"):
        read(bad)
    notime = tmp_path / "notime.csv"
    notime.write_text("x,y\n0,1\n")
    with pytest.raises(ResultsFileError, match="first column must be 'time'"):
        read(notime)
    with pytest.raises(ResultsFileError, match="does not exist"):
        read(tmp_path / "missing.parquet")


def test_a_second_ctrl_c_stops_at_once_and_still_blames_no_fmu(built, tmp_path):
    out = tmp_path / "r.csv"
    proc = subprocess.Popen([sys.executable, "-m", "quadfmu.cli", "simulate", str(built.ssp),
                             "--stop-time", "300", "--output", str(out), "--quiet"],
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    _wait_for_data(tmp_path, proc)
    proc.send_signal(signal.SIGINT)
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert "Traceback" not in stderr and "fmi2" not in stderr, stderr
    assert stderr.strip().splitlines()[-1].startswith("quadfmu simulate: interrupted by SIGINT")
    partial = read(partial_path(out))
    assert len(partial) > 4000 and partial.meta["partial"].startswith("interrupted by SIGINT")
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


@pytest.mark.parametrize("stage", ["open", "write", "close"])
def test_a_second_signal_while_the_files_are_finished_waits_until_they_are(tmp_path, stage):
    """The race behind a temporary file left by a double Ctrl-C: the first SIGINT stops the
    run, the second lands while the recorder opens, writes or renames the file. It is held
    until the recorder is done (the guard quadfmu simulate gives it, quadfmu.interrupt.shielded),
    then raised: the file is there,
    partial (nothing at all when the file was being opened), and no temporary file is left."""
    from quadfmu.interrupt import Interrupted, shielded, stop_on_signals

    class Interrupting:
        """A CSV writer that receives both signals inside one of its calls."""

        def __init__(self, target):
            self.inner = writer_for(target)
            self.target = target

        def __getattr__(self, name):
            call = getattr(self.inner, name)
            if name != stage:
                return call

            def twice(*args):
                signal.raise_signal(signal.SIGINT)  # the first: the flag only
                signal.raise_signal(signal.SIGINT)  # the second: at once, or held
                return call(*args)
            return twice

    out = tmp_path / "r.csv"
    recorder = Recorder([Interrupting(out)], chunk_rows=4, guard=shielded)  # as quadfmu simulate
    with pytest.raises(Interrupted), stop_on_signals():
        with recorder.recording(["time", "x"], {}):
            for k in range(10):
                recorder.record(k * 0.001, (float(k),))
            raise Interrupted(signal.SIGINT, "at the end of the loop")
    assert not list(tmp_path.glob("*.tmp")), sorted(p.name for p in tmp_path.iterdir())
    if stage == "open":  # stopped before the run: nothing written
        assert not list(tmp_path.iterdir())
    else:
        assert read(partial_path(out)).meta["partial"].startswith("interrupted by SIGINT")
