"""Every shell command of README.md and docs/*.md runs as printed.

The convention of the text (docs/design.md, "Commands in the docs"):

* a command a reader types is in a fenced ```` ```bash ```` (or ```` ```sh ````) block, typed from
  the repository's root after the README's set-up, with the venv's programs as
  ``.venv/bin/quadfmu``, ``.venv/bin/python``, ``.venv/bin/fmpy``, ``.venv/bin/dask``; a bare
  ``quadfmu``, ``python``, ``fmpy``, ``pip``, ``pytest`` or ``dask`` is not on PATH after it;
* the test runs each block, in the order of the text (README.md, CONTRIBUTING.md, then
  docs/*.md by name), in one scratch copy of the working tree with the venv the suite runs in
  as its ``.venv``. A block passes when it exits 0, the files it names after ``--output``,
  ``--plot``, ``--output-file``, ``--output-dir``, ``--headline`` or ``-o`` exist, and it
  leaves no file that git does not ignore and changes no tracked file;
* ``*Slow: reason; run by the tests marked slow.*`` on the line before a block (the reader
  sees it): it runs in the test marked slow (``.ci/run`` runs ``-m slow`` after the README's
  test command);
* ``*Not run by the tests: reason.*`` on the line before a block: not run, for the reason
  given (an address of another machine, a tool built by hand, a benchmark of minutes);
* in the README's two opening commands the set-up (``python3 -m venv``, ``.venv/bin/pip
  install``) is what made the venv the suite runs in; the rest of the main command is run,
  and the rest of the test command is this suite;
* a fence without a language (or another language) is output or a synopsis, never run;
* an inline code span that is a command (a program and a path) must be one of the blocks'
  commands, so that it is run too.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *sorted((ROOT / "docs").glob("*.md"))]
VENV_PROGRAMS = ("quadfmu", "python", "python3", "fmpy", "pip", "pytest", "dask")
SETUP = re.compile(r"^(python3 -m venv \.venv|\.venv/bin/pip install .*)$")
PROMISES = ("--output", "--plot", "--output-file", "--output-dir", "--headline", "-o")
FENCE = re.compile(r"^```(\w*)\s*$")
MARK = re.compile(r"^(?:<!--\s*(main-command|test-command)\s*-->|\*(Slow|Not run by the tests):\s*(.*?)"
                  r"(?:; run by the tests marked slow)?\.?\*)\s*$")


@dataclass(frozen=True)
class Block:
    doc: str
    line: int
    text: str
    kind: str
    """run, slow, not run, main (run without its set-up) or suite (the test command)."""
    reason: str = ""

    @property
    def id(self) -> str:
        return f"{self.doc}:{self.line}"


def blocks(paths=DOCS) -> list[Block]:
    """The ```bash and ```sh blocks of the docs, with the marker before each."""
    found = []
    for path in paths:
        lines = path.read_text().splitlines()
        i = 0
        while i < len(lines):
            m = FENCE.match(lines[i].strip())
            if not m:
                i += 1
                continue
            j = i + 1
            while j < len(lines) and lines[j].strip() != "```":
                j += 1
            if m.group(1) in ("bash", "sh"):
                indent = len(lines[i]) - len(lines[i].lstrip())
                text = "\n".join(line[indent:] for line in lines[i + 1:j])
                mark = MARK.match(lines[i - 1].strip()) if i else None
                kind, reason = "run", ""
                if mark and mark.group(1):
                    kind = {"main-command": "main", "test-command": "suite"}[mark.group(1)]
                elif mark:
                    kind = "slow" if mark.group(2) == "Slow" else "not run"
                    reason = mark.group(3)
                doc = path.relative_to(ROOT) if path.is_relative_to(ROOT) else path
                found.append(Block(str(doc), i + 1, text, kind, reason))
            i = j + 1
    return found


def commands_of(text: str) -> list[str]:
    """The logical lines of a block (continuations joined), comments and blank lines left out."""
    out = []
    for line in text.replace("\\\n", " ").splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            out.append(line)
    return out


def to_run(block: Block) -> str:
    """The shell text the test runs for a block: the main command without its set-up."""
    if block.kind != "main":
        return block.text
    parts = [p.strip() for p in block.text.strip().split("&&")]
    return " && ".join(p for p in parts if not SETUP.match(p))


def bare_programs(line: str) -> list[str]:
    """Programs of the venv called by bare name in a command line (at a command position)."""
    found = []
    for segment in re.split(r"&&|\|\||;|\||\$\(", line):
        words = segment.split()
        while words and (re.match(r"^\w+=", words[0]) or words[0] in ("env", "-i", "time", "exec")):
            words = words[1:]
        makes_venv = words[:1] == ["python3"] and words[1:3] == ["-m", "venv"]
        if words and words[0] in VENV_PROGRAMS and not makes_venv:
            found.append(words[0])
    return found


def promised_files(text: str) -> list[str]:
    out = []
    for line in commands_of(text):
        try:
            words = shlex.split(line, comments=True)
        except ValueError:
            continue
        for flag, value in zip(words, words[1:]):
            if flag in PROMISES and not value.startswith("-"):
                out.append(value)
    return out


ALL = blocks()


# -- the text keeps the convention ---------------------------------------------------------
def test_every_block_keeps_the_convention():
    problems = []
    for b in ALL:
        if b.kind in ("slow", "not run") and not b.reason:
            problems.append(f"{b.id}: a block marked {b.kind} needs its reason")
        for line in commands_of(b.text):
            for name in bare_programs(line):
                problems.append(f"{b.id}: bare {name!r} in {line!r}: after the README's set-up it is "
                                f".venv/bin/{name}")
    assert not problems, "\n".join(problems)


INLINE = re.compile(r"(?<!`)`([^`\n]+)`(?!`)")
PATHLIKE = re.compile(r"[\w.-]+/[\w./-]*|\S+\.(py|fmu|ssp|toml|csv|png|parquet)\b")


def inline_commands(path: Path) -> list[tuple[int, str]]:
    """Inline code spans that are commands: a venv program (bare or .venv/bin/) and a path."""
    out = []
    in_fence = False
    for n, line in enumerate(path.read_text().splitlines(), start=1):
        if FENCE.match(line.strip()) or line.strip() == "```":
            in_fence = not in_fence
            continue
        if in_fence:
            continue
        for m in INLINE.finditer(line):
            span = m.group(1).strip()
            first = span.split()[0] if span.split() else ""
            program = first.removeprefix(".venv/bin/")
            args = " ".join(span.split()[1:])
            if program in VENV_PROGRAMS and args and PATHLIKE.search(args):
                out.append((n, span))
    return out


def test_inline_commands_are_commands_of_the_blocks():
    everything = "\n".join(" ".join(commands_of(b.text)) for b in ALL)
    problems = []
    for path in DOCS:
        for n, span in inline_commands(path):
            where = f"{path.relative_to(ROOT)}:{n}"
            if not span.startswith(".venv/bin/"):
                problems.append(f"{where}: `{span}` is not on PATH after the README's set-up: "
                                "write .venv/bin/..., in a ```bash block")
            elif span not in everything:
                problems.append(f"{where}: `{span}` is in no ```bash block, so no test runs it: "
                                "put it in one (marked slow or not run if it must be)")
    assert not problems, "\n".join(problems)


def test_the_parser_finds_markers_setup_and_promises(tmp_path):
    doc = tmp_path / "x.md"
    doc.write_text("<!-- main-command -->\n```bash\npython3 -m venv .venv && .venv/bin/pip install -q -e . "
                   "&& .venv/bin/quadfmu simulate --output a.csv --plot a.png\n```\n\n"
                   "*Not run by the tests: an address of another machine.*\n"
                   "```sh\n.venv/bin/dask scheduler\n```\n"
                   "```\nquadfmu simulate [SSP]\n```\n*Slow: minutes; run by the tests marked slow.*\n"
                   "```bash\nfmpy simulate \\\n"
                   "  x.fmu -o b.csv   # comment\n```\n")
    found = blocks([doc])
    assert [b.kind for b in found] == ["main", "not run", "slow"]
    assert to_run(found[0]) == ".venv/bin/quadfmu simulate --output a.csv --plot a.png"
    assert found[1].reason == "an address of another machine"
    assert promised_files(found[0].text) == ["a.csv", "a.png"] and promised_files(found[2].text) == ["b.csv"]
    assert bare_programs(commands_of(found[2].text)[0]) == ["fmpy"]
    assert bare_programs("env -i PATH=/usr/bin fmpy x && .venv/bin/fmpy y | python3 -m venv z") == ["fmpy"]


# -- running them ------------------------------------------------------------------------
def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-c", "user.name=docs", "-c", "user.email=docs@example.invalid", *args],
                          cwd=repo, check=True, capture_output=True, text=True).stdout


def can_copy_the_tree() -> bool:
    return shutil.which("git") is not None and (ROOT / ".git").exists()


def make_reader(base: Path) -> tuple[Path, dict, subprocess.CompletedProcess]:
    """A scratch copy of the working tree in ``base``, set up as after the README's main
    command: the venv this suite runs in as its .venv, and the rest of the main command run in
    it. The session fixture ``reader`` (tests/conftest.py) makes it once per run: its
    ``build_fmus.py`` is also the second build of tests/fmu/test_build.py's reproducibility
    check."""
    repo = base / "quadfmu"
    files = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"], cwd=ROOT,
                           check=True, capture_output=True).stdout.decode().split("\0")
    for name in filter(None, files):
        src = ROOT / name
        if src.is_file():
            (repo / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, repo / name)
    venv = Path(sys.prefix)
    (repo / ".venv").symlink_to(venv, target_is_directory=True)
    _git(repo, "init", "-q")
    (repo / ".git" / "info" / "exclude").write_text("/.venv\n")  # the symlink is the test's
    _git(repo, "add", "-A")
    _git(repo, "commit", "-qm", "the working tree")
    env = {k: v for k, v in os.environ.items()
           if k not in ("VIRTUAL_ENV", "PYTHONPATH") and not k.startswith(("PYTEST_XDIST", "PYTEST_CURRENT"))}
    bindir = str(venv / "bin")
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "/usr/bin:/bin").split(os.pathsep)
                                  if p and Path(p).resolve() != Path(bindir).resolve())
    env["MPLBACKEND"] = "Agg"
    main = next(b for b in ALL if b.kind == "main")
    done = run_block(repo, env, main)
    shutil.copytree(repo, base / "pristine", symlinks=True)  # what each other doc's copy starts from
    return repo, env, done


_COPIES: dict[str, Path] = {}


def tree_for(reader, doc: str) -> Path:
    """Where ``doc``'s blocks run: README.md's in the reader's copy, another doc's in a copy of its
    own of the tree as the main command left it, so that two docs' blocks can run at once (on two
    xdist workers: each doc is one group) and each doc's git status is its own."""
    repo, _, _ = reader
    if doc == "README.md":
        return repo
    if doc not in _COPIES:
        target = repo.parent / "docs" / doc.replace("/", "_") / "quadfmu"
        shutil.rmtree(target.parent, ignore_errors=True)
        shutil.copytree(repo.parent / "pristine", target, symlinks=True)
        _COPIES[doc] = target
    return _COPIES[doc]


def run_block(repo: Path, env: dict, block: Block) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", "-e", "-o", "pipefail", "-c", to_run(block)], cwd=repo, env=env,
                          capture_output=True, text=True, timeout=1200)


def check(repo: Path, block: Block, done: subprocess.CompletedProcess) -> None:
    tail = f"\n--- stdout ---\n{done.stdout[-3000:]}\n--- stderr ---\n{done.stderr[-3000:]}"
    assert done.returncode == 0, f"{block.id}: exit {done.returncode} from\n{to_run(block)}{tail}"
    missing = [f for f in promised_files(block.text) if not (repo / f).exists()]
    assert not missing, f"{block.id}: did not write {', '.join(missing)}{tail}"
    status = _git(repo, "status", "--porcelain", "--untracked-files=all")
    assert not status.strip(), (f"{block.id} left files git does not ignore, or changed tracked ones "
                                f"(add the outputs to .gitignore):\n{status}")


RUN = [b for b in ALL if b.kind in ("run", "main")]
SLOW = [b for b in ALL if b.kind == "slow"]


def by_doc(found: list[Block]) -> list:
    """The blocks as parameters, grouped per doc for pytest-xdist (tests/conftest.py): a doc's
    blocks run in order on one worker, since a block may use what an earlier one wrote."""
    return [pytest.param(b, id=b.id, marks=pytest.mark.xdist_group(f"docs:{b.doc}")) for b in found]


@pytest.mark.parametrize("block", by_doc(RUN))
def test_the_block_runs_as_printed(reader, block):
    _, env, main_done = reader
    repo = tree_for(reader, block.doc)
    check(repo, block, main_done if block.kind == "main" else run_block(repo, env, block))
    _RAN.add(block.id)


_RAN: set[str] = set()
"""The blocks run so far in this process (by id)."""


@pytest.mark.slow
@pytest.mark.parametrize("block", by_doc(SLOW))
def test_the_slow_block_runs_as_printed(reader, block):
    """A slow block runs after the blocks of its doc before it, as a reader types them (the slow
    pass does not run those otherwise: docs/third-party-plant.md's ``--align`` block needs the
    FMU that its first blocks build)."""
    _, env, _ = reader
    repo = tree_for(reader, block.doc)
    for before in RUN:
        if before.doc == block.doc and before.line < block.line and before.kind == "run" \
                and before.id not in _RAN:
            check(repo, before, run_block(repo, env, before))
            _RAN.add(before.id)
    check(repo, block, run_block(repo, env, block))
    _RAN.add(block.id)


def test_the_readme_sets_up_first_and_runs_the_suite_as_its_test_command():
    readme = [b for b in ALL if b.doc == "README.md"]
    assert readme[0].kind == "main" and readme[1].kind == "suite"
    assert to_run(readme[0]) != readme[0].text  # the set-up was found and left out
    suite = [p.strip() for p in readme[1].text.split("&&")]
    assert [p for p in suite if not SETUP.match(p)] == [".venv/bin/python -m pytest -q"]
