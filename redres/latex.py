r"""LaTeX tables a user can paste into a paper: booktabs rules, siunitx numbers, symbols with a legend.

One writer, :func:`latex_table`, for every table redres generates (a study's
tables, the paper's two layouts, a campaign's summary). It takes a DataFrame
of *display strings* -- the very cells of the Markdown table -- so the
LaTeX shows the same significant digits, and typesets them:

- a cell made of numbers (``8.1e-05``, ``0.97 [0.93, 0.99]``) becomes
  siunitx's ``\num{...}`` for each number, digits unchanged (the exponent's
  leading zeros and ``+`` dropped: ``\num{8.1e-5}``);
- ✓, ×, —, ``unsupported`` and ``inf`` become symbols (:data:`SYMBOLS`), and
  a legend of the symbols that occur is added below the table;
- anything else is text, escaped; non-ASCII characters are translated
  (:data:`TEXT`), so the output is plain ASCII and needs no input encoding.

A two-level MultiIndex on the rows gives group heading rows (level 0)
spanning the table, with the rows of each group indented below; on the
columns it gives spanning headings over ``\cmidrule`` rules. The file starts
with one comment line per package it needs (``% \usepackage{booktabs}``):
only ``booktabs`` (TeX Live's latex-recommended), ``siunitx`` (science) and
``amssymb`` (base), and only those the table uses. pandas' ``Styler.to_latex``
has no group rows, notes or legend, hence this small writer.
"""

from __future__ import annotations

import numbers
import re
import unicodedata
from collections.abc import Mapping, Sequence
from typing import Any

import pandas as pd

from .errors import InputError

__all__ = ["latex_table", "cell", "escape", "split_table_title", "required_packages", "SYMBOLS",
           "COLUMN_WIDTH", "TEXT_WIDTH", "FONT_SIZES"]

#: IEEE two-column page: one column (3.5 in) and the text width [pt].
COLUMN_WIDTH = 252
TEXT_WIDTH = 516

#: Whole-cell symbols: display string → (LaTeX, default meaning in the legend).
SYMBOLS: dict[str, tuple[str, str]] = {
    "✓": (r"\checkmark", "every constraint kept"),
    "×": (r"$\times$", "a constraint exceeded"),
    "—": ("--", "no value"),
    "unsupported": (r"$\varnothing$", "unsupported (the method cannot express these constraints)"),
    "inf": (r"$\infty$", "not measurable"),
}

#: Characters of running text → LaTeX (plain ASCII out).
TEXT: dict[str, str] = {
    "\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
    "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}",
    "†": r"$^\dagger$", "‡": r"$^\ddagger$", "✓": r"\checkmark{}", "×": r"$\times$",
    "—": "---", "–": "--", "−": "$-$", "·": r"$\cdot$", "µ": r"$\mu$", "μ": r"$\mu$",
    "≥": r"$\geq$", "≤": r"$\leq$", "±": r"$\pm$", "²": r"$^2$", "³": r"$^3$", "‖": r"$\|$",
    "α": r"$\alpha$", "λ": r"$\lambda$", "ρ": r"$\rho$", "σ": r"$\sigma$", "τ": r"$\tau$",
    "∅": r"$\varnothing$", "∞": r"$\infty$", "…": r"\ldots{}", "“": "``", "”": "''", "’": "'",
    "\u00a0": "~",
}

_NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_NUMERIC_CELL = re.compile(rf"(?:{_NUMBER}|[\s\[\](),;/])+")
_PACKAGE_USE = {"siunitx": (r"\num{", r"\si{"), "amssymb": (r"\checkmark", r"\varnothing")}
_TITLE = re.compile(r"(Table\s+[\w-]+)[.:]\s+(.*)", re.DOTALL)


def escape(text: str) -> str:
    """Running text as LaTeX: specials escaped, known Unicode symbols translated.

    Other non-ASCII letters lose their accents (é → e); what is left
    becomes ``?``. Never raises on text, so a report is never lost to a
    character in a label.
    """
    out = []
    for ch in str(text):
        if ch in TEXT:
            out.append(TEXT[ch])
        elif ch.isascii():
            out.append(ch)
        else:
            folded = unicodedata.normalize("NFKD", ch).encode("ascii", "ignore").decode()
            out.append(escape(folded) if folded else "?")
    return "".join(out)


def _num(token: str) -> str:
    mantissa, _, exponent = token.lower().partition("e")
    return rf"\num{{{mantissa}e{int(exponent)}}}" if exponent else rf"\num{{{mantissa}}}"


def cell(value: Any) -> str:
    r"""One display cell as LaTeX: numbers through ``\num``, symbols, else escaped text.

    Parameters
    ----------
    value : a display string (as in the Markdown table) or an integer (a count).

    Raises
    ------
    InputError
        A float or another non-string value: cells must already carry their
        digits (format them as the Markdown table does).
    """
    if isinstance(value, numbers.Integral) and not isinstance(value, bool):
        value = str(value)
    if not isinstance(value, str):
        raise InputError(f"a LaTeX table cell must be a display string or an int, got "
                         f"{type(value).__name__} {value!r} (format it as the Markdown table does)")
    text = value.strip()
    if text in SYMBOLS:
        return SYMBOLS[text][0]
    if _NUMERIC_CELL.fullmatch(text) and re.search(r"\d", text):
        return re.sub(_NUMBER, lambda m: _num(m.group(0)), text)
    return escape(text)


def split_table_title(title: str) -> tuple[str | None, str]:
    """"Table 3. Case I, …" → ("Table 3", "Case I, …"); a title without the prefix → (None, title).

    LaTeX numbers its tables itself, so a caption must not repeat the number.
    """
    match = _TITLE.fullmatch(title.strip())
    return (match.group(1), match.group(2)) if match else (None, title.strip())


def required_packages(body: str) -> list[str]:
    """The packages a table body needs: booktabs always, siunitx and amssymb when used."""
    return ["booktabs"] + [pkg for pkg, uses in _PACKAGE_USE.items() if any(u in body for u in uses)]


def _levels(index: pd.Index, what: str) -> list[tuple[str, str]]:
    if index.nlevels > 2:
        raise InputError(f"a LaTeX table takes one or two {what} levels, got {index.nlevels}: {list(index.names)}")
    if index.nlevels == 2:
        return [(str(a), str(b)) for a, b in index]
    return [("", str(v)) for v in index]


def _runs(keys: Sequence[str]) -> list[tuple[str, int]]:
    """Consecutive equal keys as (key, count)."""
    runs: list[tuple[str, int]] = []
    for key in keys:
        if runs and runs[-1][0] == key:
            runs[-1] = (key, runs[-1][1] + 1)
        else:
            runs.append((key, 1))
    return runs


def _header(columns: list[tuple[str, str]], stub: str) -> list[str]:
    lines = []
    tops = _runs([top for top, _ in columns])
    if any(top for top, _ in tops):
        heads, rules, start = [""], [], 2
        for top, count in tops:
            heads.append(rf"\multicolumn{{{count}}}{{c}}{{{escape(top)}}}" if count > 1 else escape(top))
            if top:
                rules.append(rf"\cmidrule(lr){{{start}-{start + count - 1}}}")
            start += count
        lines += [" & ".join(heads) + r" \\", " ".join(rules)]
    lines.append(" & ".join([escape(stub)] + [escape(sub) for _, sub in columns]) + r" \\")
    return lines


#: The LaTeX font size commands a table may be set in (:func:`latex_table`'s ``size``), largest last.
FONT_SIZES = ("tiny", "scriptsize", "footnotesize", "small", "normalsize")


def latex_table(frame: pd.DataFrame, *, caption: str, label: str, wide: bool = False, stub: str = "",
                notes: Sequence[str] = (), legend: Mapping[str, str] | None = None,
                tabcolsep: str | None = None, size: str = "footnotesize") -> str:
    r"""A complete ``table`` (or ``table*``) float of display strings, with its package lines.

    Parameters
    ----------
    frame : display strings (or int counts); rows and columns with one or
        two levels (level 0: group headings). The row labels form the first
        column.
    caption, label : the caption (plain text, escaped; no "Table N." prefix,
        see :func:`split_table_title`) and the ``\label`` key.
    wide : ``table*`` spanning both columns of a two-column page instead
        of one column's ``table``.
    stub : the heading of the row-label column.
    notes : sentences (plain text, escaped) printed below the table.
    legend : symbol (a key of :data:`SYMBOLS`) → meaning, overriding the
        default meanings; only the symbols that occur are listed.
    tabcolsep : half the least space between columns (a TeX length; default
        3pt in one column, where the table is spread to the column's width
        with ``tabular*``, and 4pt in a ``table*``).
    size : the font size command of the float's text, without its backslash
        (one of :data:`FONT_SIZES`; default ``footnotesize``).

    Returns
    -------
    The LaTeX text (ASCII), starting with ``% \usepackage{...}`` lines.

    Raises
    ------
    InputError
        More than two index levels, an empty table, a cell that is not a
        display string (see :func:`cell`), or an unknown ``size``.
    """
    if size not in FONT_SIZES:
        raise InputError(f"size must be one of {', '.join(FONT_SIZES)}, got {size!r}")
    if frame.shape[0] == 0 or frame.shape[1] == 0:
        raise InputError(f"a LaTeX table needs at least one row and one column, got shape {frame.shape}")
    rows, columns = _levels(frame.index, "row"), _levels(frame.columns, "column")
    width = len(columns) + 1
    if wide:
        begin, end = r"\begin{tabular}{@{}l", r"\end{tabular}"
    else:
        begin, end = r"\begin{tabular*}{\columnwidth}{@{\extracolsep{\fill}}l", r"\end{tabular*}"
    body = [begin + "c" * len(columns) + "@{}}", r"\toprule", *_header(columns, stub), r"\midrule"]
    used = set()
    values = frame.to_numpy(dtype=object)
    start = 0
    for g, (group, count) in enumerate(_runs([top for top, _ in rows])):
        if group:
            if g:
                body.append(r"\addlinespace")
            body.append(rf"\multicolumn{{{width}}}{{@{{}}l}}{{{escape(group)}}} \\")
        for i in range(start, start + count):
            cells = []
            for v in values[i]:
                cells.append(cell(v))
                if isinstance(v, str) and v.strip() in SYMBOLS:
                    used.add(v.strip())
            head = (r"\hspace{0.5em}" if group else "") + escape(rows[i][1])
            if head.startswith("["):  # not an optional argument of the previous row's \\
                head = "{}" + head
            body.append(" & ".join([head] + cells) + r" \\")
        start += count
    body += [r"\bottomrule", end]
    meanings = {sym: meaning for sym, (_, meaning) in SYMBOLS.items()} | dict(legend or {})
    key = [f"{SYMBOLS[sym][0]}: {escape(meanings[sym])}" for sym in SYMBOLS if sym in used]
    text = [escape(n) for n in notes] + (["; ".join(key) + "."] if key else [])
    env = "table*" if wide else "table"
    sep = tabcolsep or ("4pt" if wide else "3pt")
    float_ = [rf"\begin{{{env}}}[t]", r"\centering", rf"\caption{{{escape(caption)}}}",
              rf"\label{{{label}}}", "\\" + size, rf"\setlength{{\tabcolsep}}{{{sep}}}", *body]
    if text:
        float_ += [r"\par\smallskip", r"\raggedright", "\n".join(text), r"\par"]
    float_.append(rf"\end{{{env}}}")
    tex = "\n".join(float_)
    needs = ["% Generated by redres; do not edit. Needs, in the preamble:"]
    needs += [rf"% \usepackage{{{pkg}}}" for pkg in required_packages(tex)]
    return "\n".join(needs) + "\n" + tex + "\n"
