"""The command line imports what its subcommand needs (issue 30): ``quadfmu --help`` answers
without numpy, Dask, SALib, pyarrow or matplotlib, ``quadfmu simulate`` without the campaign,
the report or the validation, a 1 ms run to a CSV without pyarrow, the packages' metadata or
the making of FMUs, and each subcommand still gets all its options
(benchmarks/bench_cli_start.py times it)."""

from __future__ import annotations

import argparse
import importlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from quadfmu.cli import BLAS_THREADS, COMMANDS, asks_help, main, named_command

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numpy", "dask", "distributed", "SALib", "pyarrow", "matplotlib", "pandas", "scipy")


def modules_after(argv: list[str], cwd: Path = ROOT) -> tuple[set[str], str]:
    """The top-level packages in ``sys.modules`` (and every module's full name) after
    ``quadfmu ARGV`` ends, in a fresh interpreter started in ``cwd``, and what it printed."""
    code = ("import contextlib, io, json, sys\n"
            "from quadfmu.cli import main\n"
            "out = io.StringIO()\n"
            "with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):\n"
            f"    main({argv!r})\n"
            "print(json.dumps([sorted({m.split('.')[0] for m in sys.modules} | set(sys.modules)), "
            "out.getvalue()]))\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True, check=True)
    names, text = json.loads(done.stdout.splitlines()[-1])
    return set(names), text


def test_help_imports_none_of_the_heavy_packages():
    names, text = modules_after(["--help"])
    assert not names & set(HEAVY), f"quadfmu --help imports {sorted(names & set(HEAVY))}"
    for command, (line, _) in COMMANDS.items():  # every subcommand still listed, with its line
        assert command in text and line.split("(")[0].strip() in " ".join(text.split())


def test_simulate_imports_neither_the_campaign_nor_the_report_nor_the_validation():
    names, text = modules_after(["simulate", "--help"])
    assert "--stop-time" in text
    unneeded = {n for n in names if n.startswith(("quadfmu.studies", "dask", "distributed", "SALib"))}
    assert not unneeded, f"quadfmu simulate imports {sorted(unneeded)}"
    assert not names & set(HEAVY)


SHORT_RUN_NEEDS_NONE_OF = ("pyarrow", "matplotlib", "dask", "distributed", "SALib", "scipy", "pandas",
                           "importlib.metadata", "quadfmu.studies", "quadfmu.fmi.making.build")
"""What a 1 ms ``quadfmu simulate`` to a CSV, the run of the stand's FMUs, has no use for: the
Parquet writer and the plot, the campaign, the packages' metadata, the making of FMUs
(numpy comes with FMPy, the master's FMI layer)."""


def test_a_1_ms_simulate_writing_csv_imports_only_what_it_uses(built, tmp_path):
    names, _ = modules_after(["simulate", str(built.ssp), "--stop-time", "0.001", "--quiet",
                              "--output", str(tmp_path / "r.csv")], cwd=tmp_path)
    assert "fmpy" in names and "quadfmu.fmi.running.master" in names  # it ran the FMUs
    unneeded = sorted(n for n in names if n.startswith(SHORT_RUN_NEEDS_NONE_OF))
    assert not unneeded, f"a 1 ms quadfmu simulate imports {unneeded}"
    lines = (tmp_path / "r.csv").read_text().splitlines()
    assert len(lines) == 3 and lines[0].startswith("time,") and lines[2].startswith("0.001,")


def test_a_simulate_opens_its_ssp_for_the_help_only_when_help_is_asked():
    assert asks_help(["simulate", "x.ssp", "--help"]) and asks_help(["simulate", "-h"])
    assert asks_help(["simulate", "--he"])  # argparse takes a prefix of --help
    assert not asks_help(["simulate", "x.ssp", "--stop-time", "1"])
    assert not asks_help(["simulate", "x.ssp", "--", "-h"])  # after --: a positional argument


@pytest.mark.parametrize("command", [c for c, (_, module) in COMMANDS.items() if module])
def test_each_subcommand_gets_all_its_options(command, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "400")
    alone = argparse.ArgumentParser(prog=f"quadfmu {command}")
    importlib.import_module(COMMANDS[command][1]).add_arguments(alone)
    options = {o for a in alone._actions for o in a.option_strings}
    assert len(options) > 1  # more than -h
    with pytest.raises(SystemExit):
        main([command, "--help"])
    text = capsys.readouterr().out
    assert text.startswith(f"usage: quadfmu {command}")
    assert {o for o in options if o not in text} == set()
    assert "--debug" in text  # the options every subcommand shares


def test_the_named_command_is_the_first_word_that_is_not_an_option():
    assert named_command(["--help"]) is None
    assert named_command([]) is None
    assert named_command(["campaign", "spec.toml", "--workers", "2"]) == "campaign"
    assert named_command(["-h", "report"]) == "report"


BLAS_OF_PROCESS = ("import atexit, os, sys\n"
                   "atexit.register(lambda: print(os.environ.get('OPENBLAS_NUM_THREADS')))\n"
                   "from quadfmu.cli import main\n"
                   "sys.exit(main())\n")


@pytest.mark.parametrize("chosen", [None, "4"])
def test_simulate_as_a_process_starts_one_blas_thread_unless_the_user_chose(chosen, tmp_path):
    """numpy comes with FMPy and its OpenBLAS starts a thread per processor: the command, which
    does no linear algebra, asks for one before numpy loads; a number the user set stays."""
    env = {k: v for k, v in os.environ.items() if k not in BLAS_THREADS}
    if chosen is not None:
        env["OMP_NUM_THREADS"] = chosen
    done = subprocess.run([sys.executable, "-c", BLAS_OF_PROCESS, "simulate", str(tmp_path / "none.ssp")],
                          cwd=tmp_path, env=env, capture_output=True, text=True)
    assert done.returncode == 2 and "none.ssp does not exist" in done.stderr
    assert done.stdout.split() == (["1"] if chosen is None else ["None"])


def test_simulate_called_from_python_leaves_the_callers_environment_alone(tmp_path, monkeypatch):
    for name in BLAS_THREADS:
        monkeypatch.delenv(name, raising=False)
    assert main(["simulate", str(tmp_path / "none.ssp")]) == 2
    assert not set(BLAS_THREADS) & set(os.environ)
