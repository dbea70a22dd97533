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


def test_refresh_copies_each_quoted_file_into_its_block(tmp_path):
    from redres.errors import InputError
    from redres_studies.quotes import quoted_blocks, refresh

    (tmp_path / "r").mkdir()
    (tmp_path / "r" / "a.md").write_text("new A\n", encoding="utf-8")
    (tmp_path / "r" / "b.md").write_text("B\n", encoding="utf-8")
    readme = tmp_path / "README.md"
    readme.write_text("x\n<!-- begin r/a.md -->\nold A\n<!-- end r/a.md -->\ny\n"
                      "<!-- begin r/b.md -->\nB\n<!-- end r/b.md -->\n", encoding="utf-8")
    assert refresh(readme) == ["r/a.md"]
    assert quoted_blocks(readme.read_text(encoding="utf-8")) == {"r/a.md": "new A\n", "r/b.md": "B\n"}
    assert readme.read_text(encoding="utf-8").startswith("x\n") and refresh(readme) == []
    readme.write_text("<!-- begin r/none.md -->\n<!-- end r/none.md -->\n", encoding="utf-8")
    with pytest.raises(InputError, match="none.md"):
        refresh(readme)
