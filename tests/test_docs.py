"""The code's own references to its configuration stay true."""

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_yaml_file_a_docstring_or_comment_names_exists():
    """Schemas say which ``conf/…yaml`` they are the schema of: each named file exists."""
    named, missing = 0, []
    for folder in ("mjnav", "mapping", "policy", "tools"):
        for path in (ROOT / folder).rglob("*.py"):
            for n, line in enumerate(path.read_text().splitlines(), 1):
                for ref in re.findall(r"conf/[\w/.-]+\.yaml", line):
                    named += 1
                    if not (ROOT / ref).is_file():
                        missing.append(f"{path.relative_to(ROOT)}:{n}: {ref}")
    assert named >= 20 and not missing, "\n".join(missing)


def test_every_schema_docstring_names_a_config_that_exists():
    schemas = 0
    for folder in ("mjnav", "mapping", "policy", "tools"):
        for path in (ROOT / folder).rglob("*.py"):
            for ref in re.findall(r"Schema of [^.]*?``(conf/[^`]+)``", path.read_text()):
                schemas += 1
                assert (ROOT / ref).is_file(), f"{path.relative_to(ROOT)} names {ref}"
    assert schemas >= 15


def test_the_readme_and_the_reference_docs_carry_no_dated_prose():
    """Docs describe; dated measurements live in generated records (docs/results.md, runs/) and
    history in CHANGELOG.md. The README stays a front page (≤ 150 lines, no commit hashes)."""
    date = re.compile(r"\b20\d\d-\d\d-\d\d\b")
    docs = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
    dated = [
        f"{p.relative_to(ROOT)}:{n}"
        for p in docs
        if p.name not in ("results.md", "benchmarks.md")  # generated records (make_report,
        # make_benchmarks)
        for n, line in enumerate(p.read_text().splitlines(), 1)
        if date.search(line)
    ]
    assert len(docs) >= 7 and not dated, dated
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 150
    assert not re.search(r"\bcommit [0-9a-f]{7}\b|\bat [0-9a-f]{7}\b", readme)


def test_every_tool_is_thin_starts_through_run_tool_and_imports_no_other_tool():
    """Programs hold no library logic (DESIGN.md): each tool starts through mjnav.cli.run_tool
    (one-line errors), imports no other tool, and is short."""
    import ast

    tools = sorted((ROOT / "tools").glob("*.py"))
    names = {p.stem for p in tools}
    assert len(tools) >= 20
    for path in tools:
        tree = ast.parse(path.read_text())
        imported = {
            a.name.split(".")[0]
            for n in ast.walk(tree)
            if isinstance(n, ast.Import)
            for a in n.names
        } | {
            n.module.split(".")[0]
            for n in ast.walk(tree)
            if isinstance(n, ast.ImportFrom) and n.module
        }
        assert not imported & (names | {"tools"}), f"{path.name} imports a tool: {imported & names}"
        assert "run_tool" in path.read_text(), f"{path.name} does not start through run_tool"
        longest = max(
            (n.end_lineno - n.lineno + 1 for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)),
            default=0,
        )
        assert longest <= 80, f"{path.name}: a function of {longest} lines"
