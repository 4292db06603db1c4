"""Bad environments and targets that cannot take the result (issue 29, items 5 and 6).

Each case is named in one line (no "internal error", no traceback): exit 2 when it is seen
before the run, 1 when it happens during or after it, and nothing computed is lost. A full
disk, an immutable target and a failed rename are injected (ENOSPC, EPERM) where the
operating system would raise them, since a test cannot fill the disk or mount files.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from quadfmu.results.files import PARTIAL_PREFIX

from .conftest import assert_clean, rewrite_zip, run_cli, text_edit


# -- item 5: bad environments ---------------------------------------------------------------
@pytest.mark.parametrize(("kind", "named"), [
    ("folder", "is a folder, not a file"),
    ("fifo", "is a FIFO (named pipe), not a file"),
    ("/dev/zero", "is a character device, not a file"),
])
def test_a_plant_that_is_no_file_is_named_for_what_it_is(built, tmp_path, kind, named):
    if kind == "folder":
        plant = tmp_path / "plant.fmu"
        plant.mkdir()
    elif kind == "fifo":
        plant = tmp_path / "plant.fmu"
        os.mkfifo(plant)
    else:
        plant = Path(kind)
    run = run_cli(["simulate", str(built.ssp), "--plant", str(plant), "--output", "r.csv"], tmp_path,
                  timeout=60)
    assert_clean(run, 2, str(plant), named)
    assert "does not exist" not in run.text
    checked = run_cli(["validate", "--plant", str(plant), "--reference", str(built.fmus["plant"]),
                       "--ssp", str(built.ssp), "--output-dir", "v"], tmp_path, timeout=60)
    assert_clean(checked, 2, named)
    assert "does not exist" not in checked.text


def test_an_output_name_that_is_not_utf8_is_refused_by_simulate(built, tmp_path):
    name = os.fsdecode(b"r\xff.csv")
    run = run_cli(["simulate", str(built.ssp), "--stop-time", "0.01", "--output", name], tmp_path, timeout=60)
    assert_clean(run, 2, "--output", "not valid UTF-8")
    assert "internal error" not in run.text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["TMPDIR"]


def test_a_start_time_that_is_not_a_number_is_named(built, tmp_path):
    ssp = rewrite_zip(built.ssp, tmp_path / "nan.ssp", edit={
        "SystemStructure.ssd": text_edit('startTime="0.0"', 'startTime="NaN"')})
    run = run_cli(["simulate", str(ssp), "--output", "r.csv"], tmp_path, timeout=60)
    assert_clean(run, 2, "start time nan", "not a finite number", "nan.ssp")
    assert "allowed in: )" not in run.text


def test_a_full_disk_while_drawing_the_plot_names_it_and_keeps_the_results(built, tmp_path, monkeypatch,
                                                                          capsys):
    from quadfmu import cli
    from quadfmu.studies import plotting

    def full(result, path, **kw):
        Path(path).write_bytes(b"half")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(plotting, "plot_run", full)
    monkeypatch.chdir(tmp_path)
    code = cli.main(["simulate", str(built.ssp), "--stop-time", "0.05", "--output", "r.csv", "--plot",
                     "p.png", "--quiet"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "--plot p.png: cannot write it: No space left on device" in err and "internal error" not in err
    assert (tmp_path / "r.csv").is_file() and not (tmp_path / "p.png").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".p.")]


# -- item 6: a target that cannot take the result -------------------------------------------
def test_an_immutable_target_is_refused_before_the_run(tmp_path, monkeypatch):
    from quadfmu.simulate import OutputPathError, check_output

    target = tmp_path / "r.csv"
    target.write_text("time\n0\n")
    real_open = os.open

    def immutable(path, flags, *args):
        if Path(path) == target and flags & (os.O_WRONLY | os.O_RDWR):
            raise PermissionError(errno.EPERM, "Operation not permitted", str(path))
        return real_open(path, flags, *args)

    monkeypatch.setattr(os, "open", immutable)
    with pytest.raises(OutputPathError) as got:
        check_output(target, "--output", (".csv",))
    assert "r.csv is immutable" in str(got.value) and "could not be put in its place" in str(got.value)
    assert target.read_text() == "time\n0\n"


@pytest.mark.parametrize("ext", [".csv", ".parquet"])
def test_a_rename_that_fails_at_the_end_keeps_the_rows_and_says_where(tmp_path, monkeypatch, ext):
    from quadfmu.results import Recorder
    from quadfmu.results.errors import ResultsWriteError
    from quadfmu.results.files import read_columns, writer_for

    target = tmp_path / f"r{ext}"
    real_replace = os.replace

    def refused(src, dst):
        if Path(dst) == target:
            raise PermissionError(errno.EPERM, "Operation not permitted")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", refused)
    recorder = Recorder([writer_for(target)])
    recorder.start(["time", "a"], {})
    for k in range(100):
        recorder.record(k * 0.01, [float(k)])
    with pytest.raises(ResultsWriteError) as got:
        recorder.finish()
    kept = tmp_path / f"r.partial{ext}"
    assert f"the rows are kept in {kept}" in str(got.value)
    names, columns, _ = read_columns(kept)
    assert names == ["time", "a"] and list(columns[1]) == [float(k) for k in range(100)]
    if ext == ".csv":
        last = kept.read_text().splitlines()[-1]
        assert last.startswith(PARTIAL_PREFIX + "complete, but could not be renamed")
    assert sorted(p.name for p in tmp_path.iterdir()) == [kept.name]  # no temporary file deleted or left


def test_simulate_says_where_the_rows_went_when_its_file_cannot_be_put_in_place(built, tmp_path, monkeypatch,
                                                                               capsys):
    from quadfmu import cli

    real_replace = os.replace
    target = tmp_path / "r.csv"

    def refused(src, dst):
        if Path(dst) == target:
            raise OSError(errno.EBUSY, "Device or resource busy")
        return real_replace(src, dst)

    monkeypatch.setattr(os, "replace", refused)
    monkeypatch.chdir(tmp_path)
    code = cli.main(["simulate", str(built.ssp), "--stop-time", "0.05", "--output", str(target), "--quiet"])
    err = capsys.readouterr().err
    assert code == 1, err
    assert "Device or resource busy" in err and str(tmp_path / "r.partial.csv") in err
    assert len((tmp_path / "r.partial.csv").read_text().splitlines()) == 1 + 51 + 1
