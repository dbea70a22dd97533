"""Which code computed a result, and on what: commits, source hashes, the machine.

- :func:`git_commit`: the short commit of a checkout (``+changes`` when dirty);
  ``redres bench --versus`` names its baseline by it.
- :func:`sources_hash`: a SHA-256 over the Python sources of redres, its
  baselines and its studies as installed (paths and contents), the same for
  an editable checkout and an installed copy of the same files.
- :func:`code_hash`: what a campaign row records as its code: the commit of a
  clean checkout; ``<commit>+dirty:<sources hash>`` for a checkout with
  changes (two different uncommitted states differ); ``sources:<hash>``
  outside a checkout (an installed copy).
- :func:`session_record`: a campaign session's facts: ``code``, ``code_hash``,
  versions of the packages that matter, CPU, BLAS (library, version, threads)
  and the command line.
"""

from __future__ import annotations

import hashlib
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path

__all__ = ["git_commit", "source_commit", "SOURCE_PACKAGES", "source_files", "sources_hash", "code_hash",
           "cpu_name", "blas_info", "package_versions", "session_record", "file_hash"]

#: The import packages whose sources compute the results, and their folder in a checkout.
SOURCE_PACKAGES = {"redres": "redres", "redres_baselines": "baselines", "redres_studies": "studies"}


def git_commit(root: str | Path) -> str | None:
    """The short commit of the checkout at ``root``, with ``+changes`` when its sources differ; None if not one."""
    found = _git(root)
    if found is None:
        return None
    commit, dirty = found
    return commit[:7] + ("+changes" if dirty else "")


def _git(root: str | Path) -> tuple[str, bool] | None:
    """(full commit, sources dirty) of the checkout at ``root``; None if it is not one."""
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        if rev.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--", *SOURCE_PACKAGES.values()],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return rev.stdout.strip(), bool(dirty)


def _checkout_root() -> Path | None:
    """The checkout the running redres comes from (an editable install), or None."""
    import redres

    root = Path(redres.__file__).resolve().parents[1]
    return root if (root / ".git").exists() and (root / "baselines").is_dir() else None


def source_commit() -> str:
    """:func:`git_commit` of the redres this process runs, or ``redres <version>`` outside a checkout."""
    root = _checkout_root()
    return (git_commit(root) if root else None) or f"redres {metadata.version('redres')}"


def _package_dir(name: str) -> Path:
    import importlib

    module = importlib.import_module(name)
    return Path(module.__file__).resolve().parent  # type: ignore[arg-type]


def source_files(root: str | Path | None = None) -> dict[str, Path]:
    """Every ``.py`` file of :data:`SOURCE_PACKAGES`, keyed by its checkout path (``baselines/gpm.py``).

    ``root``: a checkout (its ``redres/``, ``baselines/``, ``studies/``); default: the installed packages.
    """
    files: dict[str, Path] = {}
    for package, folder in SOURCE_PACKAGES.items():
        base = Path(root) / folder if root is not None else _package_dir(package)
        for path in sorted(base.rglob("*.py")):
            files[f"{folder}/{path.relative_to(base).as_posix()}"] = path
    return files


def file_hash(path: Path) -> str:
    """SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(path.read_bytes()).hexdigest()


def sources_hash(root: str | Path | None = None) -> str:
    """SHA-256 (hex) over the checkout paths and contents of :func:`source_files`."""
    digest = hashlib.sha256()
    for key, path in source_files(root).items():
        digest.update(key.encode() + b"\0" + file_hash(path).encode() + b"\n")
    return digest.hexdigest()


def code_hash() -> str:
    """The running code's identity, as campaign rows record it (see the module docstring)."""
    root = _checkout_root()
    found = _git(root) if root else None
    if found is None:
        return f"sources:{sources_hash()[:16]}"
    commit, dirty = found
    return f"{commit}+dirty:{sources_hash()[:16]}" if dirty else commit


def cpu_name() -> str:
    """The CPU model (``/proc/cpuinfo``), else the platform's name for it."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def blas_info() -> list[dict]:
    """The BLAS/LAPACK/OpenMP libraries loaded in this process (threadpoolctl): api, version, threads."""
    import numpy  # noqa: F401  (loads numpy's BLAS, so that it is listed)
    from threadpoolctl import threadpool_info

    return [{k: lib.get(k) for k in ("user_api", "internal_api", "version", "num_threads", "architecture")}
            for lib in threadpool_info()]


def package_versions() -> dict[str, str]:
    """Versions of Python and of the packages a result depends on."""
    out = {"python": platform.python_version()}
    for dist in ("redres", "numpy", "pin", "numba", "qpsolvers", "proxsuite", "osqp", "quadprog", "daqp",
                 "pin-pink", "cvxpy", "coal", "pandas", "pyarrow", "dask", "distributed", "threadpoolctl"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def session_record() -> dict:
    """The facts of one session: code, code_hash, sources_hash, versions, CPU, BLAS, command line."""
    return {"code": source_commit(), "code_hash": code_hash(), "sources_hash": sources_hash(),
            "versions": package_versions(), "cpu": f"{cpu_name()} ({os.cpu_count()} logical cores)",
            "platform": f"{platform.system()} {platform.release()}", "blas": blas_info(),
            "argv": list(sys.argv)}
