"""LaTeX tables: the writer's cells and structure, and real pdflatex runs on every table.

Every ``.tex`` committed under ``reports/``, every one ``redres reproduce``
writes now, the generic study table and a campaign ``summary.tex`` (from a
small fake set of runs) are compiled in a two-column article whose column
is IEEE's 252 pt (text width 516 pt), loading exactly the packages the file
declares in its ``% \\usepackage{...}`` lines; any LaTeX error, overfull box,
float too large for the page or bitmap font fails. Without ``pdflatex`` these
tests are skipped, except in CI (``CI=true``), where that is a failure.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from redres.errors import InputError
from redres.latex import SYMBOLS, cell, escape, latex_table, required_packages, split_table_title
from redres.report import study_latex, write_study
from redres.study import StudyResult
from redres_studies import paper
from redres_studies.campaign.report import summary_latex
from redres_studies.campaign.stats import summarize
from redres_studies.paper import scenarios as paper_scenarios

REPORTS = Path(__file__).resolve().parents[1] / "reports"
README = REPORTS.parent / "README.md"
TABLES = ("table3", "table4", "table5")
PAPER_LABELS = ["LN", "Proposed", "GPM", "[23]†", "[23]‡"]

#: The only packages a table may ask for, with the TeX Live collection (Debian package) holding each.
ALLOWED = {"booktabs": "latex-recommended", "siunitx": "science", "amssymb": "base (amsfonts)"}

DOCUMENT = r"""\documentclass[twocolumn,10pt]{article}
\setlength{\textwidth}{516pt}
\setlength{\columnsep}{12pt}
\setlength{\textheight}{650pt}
%s
\begin{document}
\typeout{REDRES-WIDTHS=\the\columnwidth/\the\textwidth}
\input{table}
\end{document}
"""
PROBLEMS = re.compile(r"^!.*|Overfull \\[hv]box.*|.*Float too large.*|.*mktexpk.*|Missing character.*", re.M)


def _pdflatex() -> str:
    found = shutil.which("pdflatex")
    if found:
        return found
    if os.environ.get("CI") == "true":
        pytest.fail("CI=true but pdflatex is missing: .ci/run installs texlive-latex-base, "
                    "texlive-latex-recommended and texlive-science")
    pytest.skip("pdflatex not found: install TeX Live (Debian: texlive-latex-base texlive-latex-recommended "
                "texlive-science) to compile the generated LaTeX tables")


def _declared(text: str) -> list[str]:
    """The packages of the leading comment lines ``% \\usepackage[opts]{name}``."""
    head = []
    for line in text.splitlines():
        if not line.startswith("%"):
            break
        head.append(line)
    return [m.group(1) for line in head if (m := re.fullmatch(r"% \\usepackage(?:\[[^]]*\])?\{([^}]+)\}", line))]


def compile_table(text: str, workdir: Path, preamble: str | None = None) -> str:
    """Compile a table in the two-column test document, with the packages it declares
    (or ``preamble``); return pdflatex's log."""
    exe = _pdflatex()
    workdir.mkdir(parents=True, exist_ok=True)
    (workdir / "table.tex").write_text(text, encoding="ascii")
    if preamble is None:
        preamble = "\n".join(rf"\usepackage{{{name}}}" for name in _declared(text))
    (workdir / "doc.tex").write_text(DOCUMENT % preamble, encoding="ascii")
    run = subprocess.run([exe, "-interaction=nonstopmode", "-halt-on-error", "-no-shell-escape", "doc.tex"],
                         cwd=workdir, capture_output=True, text=True, errors="replace", timeout=120)
    log = (workdir / "doc.log").read_text(errors="replace") if (workdir / "doc.log").exists() else ""
    problems = PROBLEMS.findall(log + "\n" + run.stdout + "\n" + run.stderr)
    assert run.returncode == 0 and not problems, f"pdflatex: exit {run.returncode}, {problems}\n{log[-3000:]}"
    assert "REDRES-WIDTHS=252.0pt/516.0pt" in log  # the layout the tables must fit
    return log


def check_file(text: str, name: str, tmp_path: Path) -> None:
    """The rules of a generated table, then a real compilation."""
    assert text.isascii(), f"{name}: non-ASCII characters"
    packages = _declared(text)
    assert packages and packages[0] == "booktabs", f"{name}: no package lines at its top"
    assert set(packages) <= set(ALLOWED), f"{name}: packages outside {ALLOWED}: {packages}"
    assert not re.search(r"^[^%]*\\usepackage", text, re.M), f"{name} loads a package itself"
    assert packages == required_packages(text), f"{name}: declares {packages}"
    wide = name.endswith("-full.tex") or name.endswith("summary.tex")
    assert (r"\begin{table*}" in text) == wide and (r"\begin{table}" in text) != wide, name
    caption = re.search(r"\\caption\{(.*)\}", text).group(1)
    assert not caption.startswith("Table"), f"{name}: the caption repeats the table number: {caption}"
    compile_table(text, tmp_path / name.replace("/", "_"))


# ---------------------------------------------------------------- the writer


@pytest.mark.parametrize("shown, tex", [
    ("8.1e-05", r"\num{8.1e-5}"), ("0.00011", r"\num{0.00011}"), ("6.0e-05", r"\num{6.0e-5}"),
    ("1.07e+03", r"\num{1.07e3}"), ("0", r"\num{0}"), ("7.46", r"\num{7.46}"),
    ("0.97 [0.93, 0.99]", r"\num{0.97} [\num{0.93}, \num{0.99}]"), ("✓", r"\checkmark"), ("×", r"$\times$"),
    ("—", "--"), ("unsupported", r"$\varnothing$"), ("inf", r"$\infty$"), ("failed", "failed"),
    ("a_b & 5%", r"a\_b \& 5\%"), (25, r"\num{25}"), (np.int64(3), r"\num{3}"),
])
def test_cells_keep_their_digits_and_become_numbers_or_symbols(shown, tex):
    assert cell(shown) == tex


def test_a_float_cell_is_refused_with_the_value():
    with pytest.raises(InputError, match=r"float 0\.123"):
        cell(0.123)
    with pytest.raises(InputError, match="bool"):
        cell(True)


def test_text_is_ascii_latex_whatever_the_characters():
    assert escape("µs/step, m·s, [23]†") == r"$\mu$s/step, m$\cdot$s, [23]$^\dagger$"
    assert escape("Méthode ☃") == "Methode ?"
    assert escape("{x}^2 \\ ~") == r"\{x\}\textasciicircum{}2 \textbackslash{} \textasciitilde{}"


def test_captions_lose_the_table_number_latex_gives_them():
    assert split_table_title("Table 3. Case I, constraint (48): methods comparison") == (
        "Table 3", "Case I, constraint (48): methods comparison")
    assert split_table_title("Panda, 10 cm circle") == (None, "Panda, 10 cm circle")


def test_grouped_rows_and_columns_and_a_legend_of_the_symbols_used():
    frame = pd.DataFrame([["0.1", "✓"], ["2.5e-07", "×"]], columns=pd.MultiIndex.from_tuples(
        [("IAE", "ours"), ("Kept", "ours")]), index=pd.MultiIndex.from_tuples([("Group", "a"), ("Group", "[b]")]))
    tex = latex_table(frame, caption="C", label="tab:x", notes=["A note."], legend={"✓": "fine"})
    assert tex.splitlines()[:4] == ["% Generated by redres; do not edit. Needs, in the preamble:",
                                    r"% \usepackage{booktabs}", r"% \usepackage{siunitx}", r"% \usepackage{amssymb}"]
    assert r"\multicolumn{3}{@{}l}{Group} \\" in tex and r"\cmidrule(lr){2-2} \cmidrule(lr){3-3}" in tex
    assert r"{}\hspace{0.5em}[b]" not in tex and r"\hspace{0.5em}[b] & \num{2.5e-7}" in tex
    assert r"\checkmark: fine; $\times$: a constraint exceeded." in tex and r"\varnothing" not in tex
    assert r"\begin{tabular*}{\columnwidth}" in tex and r"\label{tab:x}" in tex
    plain = latex_table(pd.DataFrame({"x": ["[1]"]}, index=["[a]"]), caption="C", label="l", wide=True)
    assert "{}[a] & [\\num{1}]" in plain and required_packages(plain) == ["booktabs", "siunitx"]
    assert r"\begin{table*}" in plain and r"\begin{tabular}{@{}lc@{}}" in plain
    assert "\\footnotesize\n" in plain and "\\tiny" not in plain  # the default size
    tiny = latex_table(pd.DataFrame({"x": ["1"]}, index=["a"]), caption="C", label="l", size="tiny")
    assert "\\tiny\n" in tiny and "\\footnotesize" not in tiny


def test_bad_tables_are_refused():
    with pytest.raises(InputError, match="at least one row"):
        latex_table(pd.DataFrame(), caption="C", label="l")
    with pytest.raises(InputError, match="size must be one of tiny, .*got 'huge'"):
        latex_table(pd.DataFrame({"x": ["1"]}, index=["a"]), caption="C", label="l", size="huge")
    three = pd.DataFrame({"x": ["1"]}, index=pd.MultiIndex.from_tuples([("a", "b", "c")]))
    with pytest.raises(InputError, match="two row levels, got 3"):
        latex_table(three, caption="C", label="l")


def test_a_bad_latex_suffix_writes_nothing(tmp_path):
    result = StudyResult(paper.STUDIES["table3"], pd.read_csv(REPORTS / "table3.csv"), None, {}, {})
    with pytest.raises(InputError, match="'/x'"):
        write_study(result, tmp_path / "out", latex=lambda r: {"/x": ""})
    assert not (tmp_path / "out").exists()


# ------------------------------------------------------- the paper's tables


def _from_csv(name: str) -> StudyResult:
    return StudyResult(paper.STUDIES[name], pd.read_csv(REPORTS / f"{name}.csv"), None, {}, {})


@pytest.mark.parametrize("name", TABLES)
def test_the_committed_tables_are_what_the_code_writes_from_the_committed_results(name):
    for suffix, text in paper.paper_latex(_from_csv(name)).items():
        assert (REPORTS / f"{name}{suffix}.tex").read_text(encoding="ascii") == text, f"{name}{suffix}.tex"


@pytest.mark.parametrize("name", TABLES)
def test_the_paper_layout_has_the_papers_columns_and_the_full_one_every_method(name):
    result = _from_csv(name)
    tex = paper.paper_latex(result)
    expected = [lab for lab in PAPER_LABELS if not (name == "table5" and lab == "GPM")]
    header = next(line for line in tex[""].splitlines() if line.startswith(" & "))
    assert header == " & " + " & ".join(escape(lab) for lab in expected) + r" \\"
    assert rf"\label{{tab:{name}}}" in tex[""] and rf"\label{{tab:{name}-full}}" in tex["-full"]
    assert "“paper”" not in tex[""] and "``paper''" in tex[""]  # the note of which rows are whose
    for label in result.table["label"]:
        assert re.search(rf"^(\{{\}})?{re.escape(escape(label))} & ", tex["-full"], re.M), label


@pytest.mark.parametrize("name", TABLES)
def test_the_numbers_are_the_markdown_tables(name):
    """Every number of the Markdown table is in the LaTeX, in order, with the same digits."""
    result = _from_csv(name)
    cells = paper.paper_layout(result.table).T.to_numpy().ravel()  # the full table's order
    md = [v for v in cells if re.fullmatch(r"[-+]?[\d.]+(e[-+]\d+)?", v)]
    tex = re.findall(r"\\num\{([^}]*)\}", paper.paper_latex(result)["-full"])
    assert len(tex) == len(md) > 10
    for ours, theirs in zip(tex, md, strict=True):
        assert ours.split("e")[0] == theirs.split("e")[0] and float(ours) == float(theirs), (ours, theirs)
    for sym in {v for v in cells if v in SYMBOLS}:
        assert SYMBOLS[sym][0] in paper.paper_latex(result)["-full"], sym


# ---------------------------------------------------------- real compilation


COMMITTED = sorted(p.relative_to(REPORTS).as_posix() for p in REPORTS.rglob("*.tex"))


def test_the_paper_tables_are_committed_in_both_layouts():
    assert {f"{n}{s}.tex" for n in TABLES for s in ("", "-full")} <= set(COMMITTED)


@pytest.mark.parametrize("name", COMMITTED)
def test_every_committed_table_compiles_in_its_layout(name, tmp_path):
    check_file((REPORTS / name).read_text(encoding="ascii"), name, tmp_path)


def test_every_freshly_reproduced_table_compiles_in_its_layout(reproduced, tmp_path):
    written = sorted(p.relative_to(reproduced).as_posix() for p in reproduced.rglob("*.tex"))
    assert written == sorted(f"{n}{s}.tex" for n in (*TABLES, "case3", "case3-dual") for s in ("-full", ""))
    for name in written:
        check_file((reproduced / name).read_text(encoding="ascii"), name, tmp_path)


def test_the_generic_study_table_compiles_in_one_column(tmp_path):
    text = study_latex(_from_csv("table4"))[""]  # every method as a row, one unsupported
    assert r"\varnothing" in text and "GWLN &" in text
    check_file(text, "table4-generic.tex", tmp_path)


def test_the_campaign_summary_compiles_across_the_page(tmp_path):
    methods = [m for m, *_ in paper_scenarios._METHODS]
    rng = np.random.default_rng(7)
    rows = []
    for family, robot in (("case1", "paper-arm"), ("case1-vel", "paper-arm"), ("urdf", "panda")):
        for seed in range(20):
            for method in methods:
                status = rng.choice(["completed", "failed"], p=[0.9, 0.1])
                if method == "gwln" and family == "case1-vel":
                    status = "unsupported"
                rows.append({"family": family, "robot": robot, "seed": seed, "method": method, "status": status,
                             "satisfied": bool(rng.random() < 0.8), "iae": rng.lognormal(-8, 2),
                             "max_violation": np.inf if rng.random() < 0.02 else rng.lognormal(-10, 3),
                             "us_per_step_median": rng.uniform(10, 1500)})
    summary = summarize(pd.DataFrame(rows), methods)
    text = summary_latex(summary)
    first = summary.iloc[0]
    rate = rf"\num{{{first['success_rate']:.2f}}} [\num{{{first['success_ci_low']:.2f}}}, " \
           rf"\num{{{first['success_ci_high']:.2f}}}]"
    assert rate in text and r"\varnothing" in text and r"\infty" in text
    check_file(text, "campaign/summary.tex", tmp_path)


def test_the_compilation_check_catches_a_table_too_wide_for_its_column(tmp_path):
    _pdflatex()
    wide = pd.DataFrame([["8.1e-05"] * 9], index=["IAE"], columns=[f"Method {i}" for i in range(9)])
    with pytest.raises(AssertionError, match=r"Overfull \\\\hbox"):
        compile_table(latex_table(wide, caption="C", label="l"), tmp_path / "one")
    compile_table(latex_table(wide, caption="C", label="l", wide=True), tmp_path / "two")  # fits the page
    with pytest.raises(AssertionError, match="Undefined control sequence"):
        compile_table(latex_table(wide.iloc[:, :2], caption="C", label="l").replace(r"\centering", r"\nope"),
                      tmp_path / "three")


def test_the_readmes_two_line_preamble_compiles_every_table(tmp_path):
    block = re.search(r"```latex\n(.*?)```", README.read_text(encoding="utf-8"), re.S).group(1)
    lines = [line.split("%")[0].strip() for line in block.splitlines() if line.strip()]
    assert len(lines) == 2 and all(line.startswith(r"\usepackage{") for line in lines)
    named = {p for line in lines for p in re.fullmatch(r"\\usepackage\{([^}]*)\}", line).group(1).split(",")}
    texts = [(REPORTS / name).read_text(encoding="ascii") for name in COMMITTED]
    assert named == set(ALLOWED) >= {p for text in texts for p in _declared(text)}
    compile_table("\n".join(texts), tmp_path, preamble="\n".join(lines))


def test_a_campaign_across_plants_or_tuned_gets_one_float_per_variant_that_fits(tmp_path):
    """`M @ PLANT` and `M@tuned` rows: one float per (plant or tuned, family), methods by their own ids."""
    plant = "sensed(delay=1, noise_dq=0.001, noise_q=0.0001)"
    labels = [f"hqp-constraints-first @ {p}" for p in ("exact", plant)] + ["hqp-constraints-first@tuned"]
    rows = [{"family": "urdf", "robot": "panda", "seed": seed, "method": label, "status": "completed",
             "satisfied": seed != 1, "iae": 1e-4 * (seed + 1), "max_violation": -1.0, "us_per_step_median": 50.0}
            for label in labels for seed in range(4)]
    text = summary_latex(summarize(pd.DataFrame(rows), labels))
    assert text.count(r"\begin{table*}") == 3 and "(urdf, exact)" in text and "(urdf, tuned)" in text
    assert r"\label{tab:campaign-urdf-sensed-delay-1-noise-dq-0-001-noise-q-0-0001}" in text
    assert " @ " not in text and "@tuned" not in text and "hqp-constraints-first &" in text  # rows: plain ids
    check_file(text, "campaign-variants/summary.tex", tmp_path)
