"""The command line imports what its subcommand needs (issue 30): ``quadfmu --help`` answers
without numpy, Dask, SALib, pyarrow or matplotlib, ``quadfmu simulate`` without the campaign,
the report or the validation, and each subcommand still gets all its options
(benchmarks/bench_cli_start.py times it)."""

from __future__ import annotations

import argparse
import importlib
import json
import subprocess
import sys
from pathlib import Path

import pytest

from quadfmu.cli import COMMANDS, main, named_command

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("numpy", "dask", "distributed", "SALib", "pyarrow", "matplotlib", "pandas", "scipy")


def modules_after(argv: list[str]) -> tuple[set[str], str]:
    """The top-level packages in ``sys.modules`` after ``quadfmu ARGV`` ends, in a fresh
    interpreter, and what it printed."""
    code = ("import contextlib, io, json, sys\n"
            "from quadfmu.cli import main\n"
            "out = io.StringIO()\n"
            "with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):\n"
            f"    main({argv!r})\n"
            "print(json.dumps([sorted({m.split('.')[0] for m in sys.modules} | set(sys.modules)), "
            "out.getvalue()]))\n")
    done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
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
