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
