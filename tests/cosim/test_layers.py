"""The import rules of docs/architecture.md, read from the code: every module of ``cosim``
imports only its own package and the layers below it (``cosim.LAYERS``), the units' packages
never import ``cosim``, the controller never imports the plant, and ``params`` imports nothing
of the project but itself."""

from __future__ import annotations

import ast
from pathlib import Path

from quadcosim.cosim import LAYERS
from quadcosim.cosim.paths import ROOT

RANK = {name: k for k, layer in enumerate(LAYERS) for name in layer}


def imports(path: Path) -> list[tuple[str, int]]:
    """Every module ``path`` imports (absolute names, without the ``quadcosim.`` every project
    package has), with the line."""
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom) and node.module == "quadcosim" and not node.level:
            out += [(a.name, node.lineno) for a in node.names]  # from quadcosim import params
        elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
            out.append((node.module, node.lineno))
        elif isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
    # the project's packages by their folder names (quadcosim.cosim.master: cosim.master)
    return [(name.removeprefix("quadcosim."), line) for name, line in out]


def modules(package: str) -> list[Path]:
    return sorted(p for p in (ROOT / package).rglob("*.py") if "__pycache__" not in p.parts)


def test_every_cosim_package_has_a_layer():
    packages = {p.parent.relative_to(ROOT / "cosim").parts[0] for p in modules("cosim")
                if p.parent != ROOT / "cosim"}
    tops = {p.stem for p in (ROOT / "cosim").glob("*.py")} - {"__init__", "__main__"}
    assert packages | tops <= set(RANK), (packages | tops) - set(RANK)


def test_cosim_imports_only_downwards():
    wrong = []
    for path in modules("cosim"):
        rel = path.relative_to(ROOT / "cosim").parts
        if rel[0] in ("__init__.py", "__main__.py"):
            continue
        mine = rel[0].removesuffix(".py")
        for name, line in imports(path):
            parts = name.split(".")
            if parts[0] != "cosim" or len(parts) < 2 or parts[1] == mine:
                continue
            if RANK[parts[1]] >= RANK[mine]:
                wrong.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert wrong == []


def test_the_units_packages_keep_to_themselves():
    rules = {"plant": ("cosim", "controller"), "controller": ("cosim", "plant"),
             "fmu_shell": ("cosim", "plant", "controller"),
             "params": ("cosim", "plant", "controller", "fmu_shell")}
    wrong = []
    for package, banned in rules.items():
        for path in modules(package):
            for name, line in imports(path):
                if name.split(".")[0] in banned:
                    wrong.append(f"{path.relative_to(ROOT)}:{line} imports {name}")
    assert wrong == []


def test_every_package_says_what_lives_there_and_what_it_may_import():
    lacking = []
    for package in ("cosim", "plant", "controller", "params", "fmu_shell"):
        for init in sorted((ROOT / package).rglob("__init__.py")):
            doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8"))) or ""
            if len(doc) < 40 or not ("Imports:" in doc or "import" in doc.lower()):
                lacking.append(str(init.relative_to(ROOT)))
    assert lacking == []
