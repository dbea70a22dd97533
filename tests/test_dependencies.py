"""Every third-party package the installed code imports is declared in pyproject.toml.

The import statements of ``redres``, ``redres_baselines`` and ``redres_studies``
(any depth, function-level too) are read with ``ast``; each top-level name
that is neither the standard library's nor first-party must map to a
distribution in ``dependencies``, or to one of an optional extra other than
``test`` imported inside a function (behind the caller's own check, e.g.
:func:`redres.qp.check_solver` for the QP back-ends). ``pytest`` in
:mod:`redres.testing` is the one exception (its helpers build pytest cases).
"""

import ast
import functools
import re
import sys
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FIRST_PARTY = {"redres", "redres_baselines", "redres_studies"}
#: Import names whose distribution ``importlib.metadata`` cannot name (cmeel wheels install under a prefix).
CMEEL = {"pinocchio": "pin", "coal": "coal", "example_robot_data": "example-robot-data", "proxsuite": "proxsuite"}
EXCEPTED = {("redres/testing.py", "pytest")}


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _requirement_name(req: str) -> str:
    return _canonical(re.split(r"[\s<>=!~;\[(]", req, maxsplit=1)[0])


def _third_party_imports() -> dict[tuple[str, str], bool]:
    """(file, top-level import name) → whether some import of it in that file is at module level."""
    found: dict[tuple[str, str], bool] = {}
    for directory in ("redres", "baselines", "studies"):
        for path in sorted((ROOT / directory).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"))
            top_level = {id(node) for node in tree.body}
            for node in ast.walk(tree):
                if isinstance(node, ast.Import):
                    names = [alias.name for alias in node.names]
                elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split(".")[0]
                    if top in FIRST_PARTY or top in sys.stdlib_module_names:
                        continue
                    key = (path.relative_to(ROOT).as_posix(), top)
                    found[key] = found.get(key, False) or id(node) in top_level
    return found


def _declared() -> tuple[set[str], dict[str, set[str]]]:
    import tomllib  # (Python ≥ 3.11; the tests run there)

    project = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["project"]
    required = {_requirement_name(r) for r in project["dependencies"]}
    extras = {extra: {_requirement_name(r) for r in reqs}
              for extra, reqs in project.get("optional-dependencies", {}).items() if extra != "test"}
    return required, extras


@functools.cache
def _installed() -> dict[str, list[str]]:
    return metadata.packages_distributions()


def _distributions(top: str) -> set[str]:
    names = _installed().get(top, [])
    if top in CMEEL:
        names = [*names, CMEEL[top]]
    return {_canonical(n) for n in names}


def test_the_import_walk_finds_the_known_third_party_imports():
    tops = {top for _, top in _third_party_imports()}
    assert {"numpy", "pinocchio", "numba", "scipy", "coal", "umsgpack", "pytest", "daqp"} <= tops


def test_every_third_party_import_is_a_declared_dependency():
    required, extras = _declared()
    optional = set().union(*extras.values())
    problems = []
    for (path, top), at_module_level in sorted(_third_party_imports().items()):
        if (path, top) in EXCEPTED:
            continue
        dists = _distributions(top)
        if not dists:
            problems.append(f"{path}: `import {top}` maps to no installed distribution (add it to CMEEL?)")
        elif dists & required:
            continue
        elif dists & optional and not at_module_level:
            continue
        elif dists & optional:
            problems.append(f"{path}: `import {top}` (optional extra) at module level: import it where it is used")
        else:
            problems.append(f"{path}: `import {top}` ({', '.join(sorted(dists))}) is not in dependencies")
    assert not problems, "\n".join(problems)


def test_pytest_is_imported_by_redres_testing_only_inside_its_functions():
    imports = _third_party_imports()
    assert imports[("redres/testing.py", "pytest")] is False
    assert not [path for path, top in imports if top == "pytest" and path != "redres/testing.py"]
