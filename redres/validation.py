"""Argument checks shared by the whole package (numbers, choices, shapes, finiteness).

Every constructor of a resolver, a constraint or a trajectory checks its
arguments with these helpers, once, at set-up: strings, ``None`` and bools
given where numbers are expected are rejected (never coerced: ``'1'`` is not
1.0 and ``True`` is not a gain), as are NaN and, unless allowed, ±inf. Each
error is an :class:`~redres.errors.InputError` naming the argument, the value
received and what was expected. Nothing here is meant for a per-step path.
"""

from __future__ import annotations

import numbers
from collections.abc import Iterable
from typing import Any

import numpy as np

from .errors import InputError, NonFiniteError, ShapeError

__all__ = [
    "MAX_ROWS",
    "array_ndim",
    "as_vector",
    "check_finite",
    "real_number",
    "positive_number",
    "gain_vector",
    "check_gain",
    "choice",
    "positive_integer",
    "check_callable",
    "flag",
    "fraction",
]


def array_ndim(value: Any, what: str) -> int:
    """``np.ndim(value)``, or :class:`InputError` for a value numpy cannot make an array of (a ragged list)."""
    try:
        return int(np.ndim(value))
    except (ValueError, TypeError) as exc:
        raise InputError(f"{what} must be a number or a vector of numbers, got {value!r}") from exc


def _is_real_scalar(value: Any) -> bool:
    """A real number that is not a bool (Python or NumPy)."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def real_number(value: Any, what: str, *, allow_inf: bool = False) -> float:
    """``value`` as a float; it must be a real number (not str, None, bool), never NaN.

    Parameters
    ----------
    value : the argument to check.
    what : its name in the error message, e.g. ``"vjwln: alpha"``.
    allow_inf : accept ±inf.

    Returns
    -------
    float

    Raises
    ------
    InputError
        For anything that is not a real number, NaN, or an infinity not allowed.
    """
    if not _is_real_scalar(value):
        raise InputError(f"{what} must be a real number, got {value!r} ({type(value).__name__})")
    x = float(value)
    if np.isnan(x) or (np.isinf(x) and not allow_inf):
        kind = "a number (not NaN)" if allow_inf else "a finite number"
        raise InputError(f"{what} must be {kind}, got {value!r}")
    return x


def positive_number(value: Any, what: str, *, allow_zero: bool = False, allow_inf: bool = False) -> float:
    """``value`` as a float > 0 (``>= 0`` with ``allow_zero``), finite unless ``allow_inf``.

    Parameters
    ----------
    value : the argument to check.
    what : its name in the error message (with units where they help).
    allow_zero : accept 0.
    allow_inf : accept +inf.

    Returns
    -------
    float

    Raises
    ------
    InputError
        For str, None, bool, NaN, a disallowed infinity, or a value out of range.
    """
    if allow_zero:
        desc = "number >= 0" if allow_inf else "finite number >= 0"
    else:
        desc = "positive number" if allow_inf else "positive finite number"
    if not _is_real_scalar(value):
        raise InputError(f"{what} must be a {desc}, got {value!r} ({type(value).__name__})")
    x = float(value)
    if np.isnan(x) or (np.isinf(x) and not allow_inf) or x < 0 or (x == 0 and not allow_zero):
        raise InputError(f"{what} must be a {desc}, got {value!r}")
    return x


def check_gain(value: Any, what: str) -> Any:
    """Check a diagonal gain given as a scalar or a vector: finite and > 0 entries.

    The size is not known before a run (it is the task's dimension), so this
    only checks the type and the values; :func:`gain_vector` checks the size
    at reset. Returns ``value`` unchanged (so a resolver can store it as given).

    Raises
    ------
    InputError
        For str, None, bool, NaN, inf, or an entry <= 0 (a negative K_P
        makes a CLIK diverge).
    """
    if np.ndim(value) == 0 and not isinstance(value, np.ndarray):
        positive_number(value, what)
        return value
    array = as_vector(value, None, what)
    bad = np.flatnonzero(array <= 0)
    if bad.size:
        i = int(bad[0])
        raise InputError(f"{what} must have entries > 0, got {array[i]!r} at index {i}")
    return value


def gain_vector(value: Any, size: int, what: str) -> np.ndarray:
    """A diagonal gain (size,) from a scalar or a (size,) vector, every entry finite and > 0.

    Raises
    ------
    InputError
        As :func:`check_gain`; :class:`ShapeError` for a vector of another size.
    """
    check_gain(value, what)
    return as_vector(value, size, what)


#: The most rows a constraint, or dimensions a trajectory, may declare (their arrays are dense).
MAX_ROWS = 100_000


def positive_integer(value: Any, what: str, *, maximum: int | None = None) -> int:
    """``value`` as an int >= 1 (an integer, not a float, str, None or bool), at most ``maximum``.

    Raises
    ------
    InputError
        For anything else.
    """
    ok = isinstance(value, numbers.Integral) and not isinstance(value, (bool, np.bool_))
    if not ok or int(value) < 1:
        raise InputError(f"{what} must be an integer >= 1, got {value!r}")
    if maximum is not None and int(value) > maximum:
        raise InputError(f"{what} must be at most {maximum:,}, got {value!r}")
    return int(value)


def flag(value: Any, what: str) -> bool:
    """``value`` if it is a bool (Python's or numpy's), else an :class:`InputError`."""
    if not isinstance(value, (bool, np.bool_)):
        raise InputError(f"{what} must be True or False, got {value!r}")
    return bool(value)


def fraction(value: Any, what: str) -> float:
    """``value`` as a float strictly between 0 and 1 (not a str, None or bool)."""
    number = positive_number(value, what)
    if number >= 1.0:
        raise InputError(f"{what} must be in (0, 1), got {value!r}")
    return number


def check_callable(value: Any, what: str, *, optional: bool = False) -> Any:
    """``value`` if it is callable (or None with ``optional``), else an :class:`InputError`."""
    if value is None and optional:
        return None
    if not callable(value):
        raise InputError(f"{what} must be a callable, got {value!r}")
    return value


def choice(value: Any, options: Iterable[str], what: str) -> str:
    """``value`` if it is one of the strings ``options``, else an :class:`InputError` listing them."""
    options = list(options)
    if not isinstance(value, str) or value not in options:
        raise InputError(f"{what} must be one of {options}, got {value!r}")
    return value


def _check_elements(array: np.ndarray, value: Any, name: str) -> None:
    """Refuse arrays of strings, bools or objects that are not real numbers."""
    kind = array.dtype.kind
    if kind in "iuf":
        return
    if kind == "O" and all(_is_real_scalar(x) for x in array.flat):
        return
    raise ShapeError(f"{name} must be a numeric vector (not strings, None or bools), got {value!r}")


def as_vector(value, size: int | None, name: str, *, allow_inf: bool = False) -> np.ndarray:
    """Return ``value`` as a float vector of ``size`` entries, or raise.

    A scalar is broadcast to ``size`` entries (when ``size`` is given).
    ``allow_inf`` accepts ±inf (thresholds) but never NaN. Strings, None and
    bools are refused (not coerced).

    Raises
    ------
    ShapeError
        For non-numeric entries or a wrong shape.
    NonFiniteError
        For NaN (or ±inf without ``allow_inf``).
    """
    if isinstance(value, (str, bytes)) or value is None:
        raise ShapeError(f"{name} must be a numeric vector, got {value!r}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be a numeric vector, got {value!r}") from exc
    _check_elements(raw, value, name)
    try:
        array = np.array(raw, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ShapeError(f"{name} must be a numeric vector, got {value!r}") from exc
    if array.ndim == 0 and size is not None:
        array = np.full(size, float(array))
    if array.ndim != 1 or (size is not None and array.shape[0] != size):
        expected = f"({size},)" if size is not None else "a 1-D vector"
        raise ShapeError(f"{name} must have shape {expected}, got shape {array.shape}")
    check_finite(array, name, allow_inf=allow_inf)
    return array


def check_finite(array: np.ndarray, name: str, *, allow_inf: bool = False) -> None:
    """Raise :class:`NonFiniteError` naming the first bad entry of ``array``."""
    bad = np.isnan(array) if allow_inf else ~np.isfinite(array)
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        where = index[0] if len(index) == 1 else index
        raise NonFiniteError(
            f"{name} must be finite, got {array[index]} at index {where}"
        )
