"""The README's Python examples run as written (in a temporary directory)."""

import re
from pathlib import Path

import pytest

README = Path(__file__).resolve().parents[1] / "README.md"
BLOCKS = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), flags=re.S)


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_readme_python_block_runs(index, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    exec(compile(BLOCKS[index], f"README.md block {index}", "exec"), {"__name__": "readme"})
    assert capsys.readouterr().out  # every example prints its result


def test_readme_has_the_examples():
    assert len(BLOCKS) >= 2


def test_the_architecture_section_names_every_core_module_and_every_kind_of_change():
    text = README.read_text(encoding="utf-8")
    section = text[text.index("## Architecture"):text.index("## Development")]
    core = README.parent / "redres"
    modules = {p.stem for p in core.glob("*.py") if not p.stem.startswith("_")}
    modules |= {p.name for p in core.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    missing = sorted(m for m in modules if not re.search(rf"\b{m}\b", section))
    assert not missing, f"the README's architecture section does not name {missing}"
    for change in ("A new constraint", "A new method", "A new study", "A new campaign family"):
        assert change in section


def test_the_readme_quotes_the_deployability_campaign_unedited():
    text = README.read_text(encoding="utf-8")
    name = "reports/campaign-deploy/deployability.md"
    quoted = re.search(rf"<!-- begin {name} -->\n(.*?)<!-- end {name} -->", text, flags=re.S)
    assert quoted is not None
    assert quoted.group(1).strip() == (README.parent / name).read_text(encoding="utf-8").strip()
