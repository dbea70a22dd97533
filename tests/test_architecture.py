"""The shape of the code: layers point down, files stay small, ``__all__`` tells the truth."""

import ast
import importlib
import inspect
from importlib import metadata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: source directory → import name (see [tool.setuptools] package-dir)
PACKAGES = {"redres": "redres", "baselines": "redres_baselines", "studies": "redres_studies"}
MAX_LINES = 480


def _sources(directory: str) -> list[Path]:
    return sorted((ROOT / directory).rglob("*.py"))


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT)
    parts = [PACKAGES[rel.parts[0]], *rel.with_suffix("").parts[1:]]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _imports(path: Path) -> set[str]:
    """Every module an import statement of ``path`` names, at any depth (function-level too)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = _module_name(path).rsplit(".", 1)[0] if path.name != "__init__.py" else _module_name(path)
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:  # relative: resolve against the package
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                out.add(".".join([*base, node.module] if node.module else base))
            else:
                out.add(node.module or "")
    return out


def test_the_import_walk_sees_relative_and_nested_imports(tmp_path):
    names = _imports(ROOT / "redres" / "cli.py")
    assert "redres.errors" in names and "redres.resolver" in names and "argparse" in names


@pytest.mark.parametrize("path", _sources("redres"), ids=lambda p: p.name)
def test_the_core_never_imports_the_application_layers(path):
    upward = {name for name in _imports(path)
              if name.split(".")[0] in {"redres_studies", "redres_baselines", "studies", "baselines"}}
    assert not upward, f"{path.relative_to(ROOT)} imports {sorted(upward)}"


def test_the_core_loads_without_the_application_layers():
    """Importing every core module loads nothing of redres_studies/redres_baselines."""
    import subprocess
    import sys

    modules = [_module_name(p) for p in _sources("redres") if p.name != "__main__.py"]
    code = ("import sys\n" + "".join(f"import {m}\n" for m in modules)
            + "bad = sorted(m for m in sys.modules if m.startswith(('redres_studies', 'redres_baselines')))\n"
            + "print(bad)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


#: The run and its data, below their outputs: none of them names the replay package.
RUN_MODULES = ("simulate.py", "loop.py", "run_record.py", "run_files.py", "metrics.py", "columns.py")


@pytest.mark.parametrize("name", RUN_MODULES)
def test_the_run_imports_nothing_of_the_replay(name):
    replay = sorted(m for m in _imports(ROOT / "redres" / name) if m.startswith("redres.replay"))
    assert not replay, f"redres/{name} imports {replay}"


def test_simulating_and_reading_a_run_load_no_replay_module():
    import subprocess
    import sys

    code = ("import sys\nimport redres.simulate, redres.run_files, redres.metrics\n"
            "print(sorted(m for m in sys.modules if m.startswith('redres.replay')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("path", [p for d in PACKAGES for p in _sources(d)],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_no_source_file_is_too_long(path):
    lines = len(path.read_text(encoding="utf-8").splitlines())
    assert lines <= MAX_LINES, f"{path.relative_to(ROOT)} has {lines} lines (at most {MAX_LINES})"


def _with_all() -> list[str]:
    return [_module_name(p) for d in PACKAGES for p in _sources(d)
            if p.name != "__main__.py" and "__all__" in p.read_text(encoding="utf-8")]


@pytest.mark.parametrize("name", _with_all())
def test_all_names_what_the_module_defines(name):
    module = importlib.import_module(name)
    missing = [n for n in module.__all__ if not hasattr(module, n)]
    assert not missing, f"{name}.__all__ names what it does not have: {missing}"
    assert len(set(module.__all__)) == len(module.__all__), f"{name}.__all__ repeats a name"
    if name.count(".") == 0 or module.__file__.endswith("__init__.py"):
        return  # a package's __all__ re-exports; its own definitions are the submodules'
    defined = [n for n, obj in vars(module).items()
               if not n.startswith("_") and (inspect.isclass(obj) or inspect.isfunction(obj))
               and getattr(obj, "__module__", None) == name]
    unlisted = sorted(set(defined) - set(module.__all__))
    assert not unlisted, f"{name} defines public {unlisted} without listing them in __all__"


def test_every_command_plugin_loads_and_adds_one_subcommand():
    import argparse

    eps = {ep.name: ep for ep in metadata.entry_points(group="redres.commands")}
    assert {"reproduce", "bench"} <= set(eps)
    for name, ep in eps.items():
        sub = argparse.ArgumentParser().add_subparsers()
        ep.load()(sub)
        assert list(sub.choices) == [name], f"entry point {name!r} added {list(sub.choices)}"
        assert callable(sub.choices[name].get_default("func"))


def test_every_package_directory_is_installed():
    """A package (a directory with __init__.py) missing from pyproject's list works in the
    source tree but not in an installed redres: every one must be listed."""
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]
    listed = set(config["packages"])
    prefixes = {directory: name for name, directory in config["package-dir"].items()}
    for top, name in prefixes.items():
        for init in sorted((ROOT / top).rglob("__init__.py")):
            parts = init.parent.relative_to(ROOT / top).parts
            package = ".".join((name, *parts))
            assert package in listed, f"{package} ({init.parent}) is not in pyproject's [tool.setuptools] packages"


# ------------------------------------------------------------ the import graph
def _graph(directory: str) -> dict[str, set[str]]:
    """Module → the modules of ``directory`` it imports (a ``from pkg import sub`` counts as ``pkg.sub``)."""
    files = {_module_name(p): p for p in _sources(directory) if p.name != "__main__.py"}
    graph = {}
    for name, path in files.items():
        targets = set()
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom):
                base = next(iter(_imports_of(node, name, path)))
                targets.add(base)
                targets.update(f"{base}.{alias.name}" for alias in node.names)
            elif isinstance(node, ast.Import):
                targets.update(alias.name for alias in node.names)
        graph[name] = {t for t in targets if t in files and t != name}
    return graph


def _imports_of(node: ast.ImportFrom, module: str, path: Path) -> set[str]:
    package = module if path.name == "__init__.py" else module.rsplit(".", 1)[0]
    if not node.level:
        return {node.module or ""}
    base = package.split(".")[: len(package.split(".")) - node.level + 1]
    return {".".join([*base, node.module] if node.module else base)}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """A circle of the graph (as a path that ends where it starts), or None (depth-first search)."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_the_cycle_finder_finds_a_circle():
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_the_core_has_no_import_circle():
    """Imports inside functions and under ``if TYPE_CHECKING:`` count (ast.walk sees them all);
    a package importing its own submodules is not a circle unless a submodule imports it back."""
    graph = _graph("redres")
    assert "redres.robots" in graph["redres.replay.record"]  # the walk sees what it must
    assert "redres.kinematics" not in graph or "redres.robots" not in graph["redres.kinematics"]
    cycle = _cycle({m: {t for t in ts if not m.startswith(t + ".")} for m, ts in graph.items()})
    assert cycle is None, " -> ".join(cycle)


@pytest.mark.parametrize("path", _sources("studies/campaign"), ids=lambda p: p.name)
def test_the_campaign_engine_never_imports_the_paper(path):
    names = _imports(path)
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names |= {f"{m}.{alias.name}" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)
              for m in _imports_of(node, _module_name(path), path) for alias in node.names}
    paper = sorted(n for n in names if n.startswith("redres_studies.paper") or n.startswith("redres_studies.case3"))
    assert not paper, f"{path.relative_to(ROOT)} imports {paper}"


def test_the_campaign_engine_loads_without_the_paper():
    import subprocess
    import sys

    code = ("import sys\nimport redres_studies.campaign, redres_studies.campaign.cli\n"
            "print(sorted(m for m in sys.modules if m.startswith('redres_studies.paper')))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


@pytest.mark.parametrize("path", [p for d in PACKAGES for p in _sources(d)], ids=lambda p: str(p.relative_to(ROOT)))
def test_no_capability_is_decided_by_class_name_exact_type_or_is_not(path):
    """Methods and the core translate by kind (``kind in constraint_kinds``), never by class."""
    text = path.read_text(encoding="utf-8")
    for pattern in ("is not ConstraintKind", "__name__ == \"SphereConstraint\"", "type(b) in (", "type(block) in ("):
        assert pattern not in text, f"{path.relative_to(ROOT)} contains {pattern!r}"


def test_the_plugin_authors_types_are_public():
    import redres

    for name in ("StepInput", "Command", "Problem", "Constraint", "ConstraintTerms", "ConstraintKind", "Task",
                 "LoopObserver", "MethodSpec", "Family", "available_families", "RedundancyResolver", "register"):
        assert name in redres.__all__ and hasattr(redres, name), name
    from redres.loop import LoopObserver
    from redres.resolver import StepInput

    assert redres.StepInput is StepInput and redres.LoopObserver is LoopObserver


def test_the_shims_are_gone():
    assert not (ROOT / "redres" / "damping.py").exists()
    import redres_baselines.hqp as hqp

    assert hqp.__all__ == ["HQPResolver", "PRIORITIES"]
