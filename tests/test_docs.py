"""The documentation cannot go stale unnoticed: README.md stays a front page (at most 250
lines), every command in its shell blocks exists with the options it uses, every page it links
exists, and no file of the project cites an outside document by that word (spelled apart below)."""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from functools import cache

import pytest
from quadcosim.cosim.paths import ROOT

README = ROOT / "README.md"
MAX_README_LINES = 250


def shell_lines() -> list[str]:
    """The command lines of README.md's ```sh blocks (comments cut)."""
    out, inside = [], False
    for line in README.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            inside = line.strip() == "```sh" if not inside else False
            continue
        if inside and line.strip():
            out.append(line.split("  #")[0].split(" # ")[0].strip())
    return out


@cache
def help_text(command: str) -> str:
    p = subprocess.run([sys.executable, "-m", "quadcosim", command, "--help"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, f"quadcosim {command} --help: {p.stderr}"
    return p.stdout


def test_the_readme_is_a_front_page():
    assert len(README.read_text(encoding="utf-8").splitlines()) <= MAX_README_LINES


@pytest.mark.parametrize("line", shell_lines())
def test_every_readme_command_exists_with_its_options(line):
    words = shlex.split(line)
    while re.fullmatch(r"[A-Z_][A-Z0-9_]*=\S*", words[0]):  # an environment assignment
        words = words[1:]
    if words[0] == "make":
        makefile = (ROOT / "Makefile").read_text(encoding="utf-8")
        for target in words[1:]:
            assert re.search(rf"^{re.escape(target)}:", makefile, re.M), f"make {target}"
        return
    assert words[0].endswith("quadcosim"), line
    text = help_text(words[1])
    for word in words[2:]:
        if word.startswith("--"):
            assert re.search(rf"(^|[\s,\[]){re.escape(word.split('=')[0])}\b", text), \
                f"quadcosim {words[1]} has no option {word}"


def test_ci_runs_a_test_command_of_the_readme():
    """.ci/run's last command is one the README's quick start shows."""
    commands = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()
                if ln.strip() and not ln.lstrip().startswith("#")]
    assert commands[-1] in shell_lines(), commands[-1]


def test_every_page_the_readme_links_exists():
    links = re.findall(r"\]\(([^)#]+)", README.read_text(encoding="utf-8"))
    missing = [link for link in links if not link.startswith("http")
               and not (ROOT / link).exists()]
    assert missing == []


def test_no_file_cites_an_outside_spec():
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    word = re.compile(r"\b" + "SP" + r"EC\b")  # spelled apart so this file passes its own test
    found = []
    for name in files:
        path = ROOT / name
        if path.suffix in {".png", ".gif", ".npz", ".npy", ".fmu", ".so"} or not path.is_file():
            continue
        try:
            text = path.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        found += [f"{name}:{n}" for n, line in enumerate(text.splitlines(), 1)
                  if word.search(line)]
    assert found == []
