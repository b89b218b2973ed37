"""docs/benchmarks.md is generated from the benchmarks' JSON records, each figure beside the
commit and machine its record names."""

import json

import pytest

from mjnav.benchmarks import BenchmarksConfig, find_records, flatten, render, run
from mjnav.cli import machine_info, record_header
from mjnav.errors import ConfigError


def test_flatten_keeps_numbers_and_summarises_long_parts():
    data = {
        "machine": {"cpu_count": 2},
        "commit": "abc1234",
        "threads": 2,
        "shape": [144, 236],
        "rates": [1.0, 2.0, 3.0, 10.0],
        "per_house": {f"h{i}": {"s": i} for i in range(20)},
        "evaluation": {"a": {"wall_s": 12.345, "sittings": [{"wall_s": 1}], "done": True}},
        "label": "text is not a number",
    }
    rows = dict(flatten(data, max_children=16))
    assert rows == {
        "threads": "2",
        "shape": "144 × 236",
        "rates": "median 2.5 of 4",
        "per_house": "20 entries",
        "evaluation.a.wall_s": "12.35",
        "evaluation.a.done": "true",
    }


def test_the_report_names_each_records_commit_and_machine(tmp_path):
    (tmp_path / "bench").mkdir()
    rec = {**record_header(), "fps": 123.4}
    (tmp_path / "bench" / "sim.json").write_text(json.dumps(rec))
    old = {"machine": machine_info(), "fps": 99.0}  # a record made before commits were recorded
    (tmp_path / "bench" / "old.json").write_text(json.dumps(old))
    (tmp_path / "bench" / "other.json").write_text(json.dumps({"not": "a record"}))
    (tmp_path / "bench" / "broken.json").write_text("{")
    assert [p.name for p in find_records([tmp_path / "bench"])] == ["old.json", "sim.json"]
    out = run(BenchmarksConfig(records=[str(tmp_path / "bench")], output=str(tmp_path / "b.md")))
    text = out.read_text()
    sim = text.split("## sim")[1]
    assert f"- commit: {rec['commit']}" in sim and "| fps | 123.4 |" in sim
    assert f"{rec['machine']['cpu_count']} cores" in sim
    assert "- commit: not recorded" in text.split("## old")[1]
    # records are named relative to the repository (here: tmp_path), never by absolute path
    text = render(find_records([tmp_path / "bench"]), root=tmp_path)
    assert "- record: `bench/sim.json`" in text and str(tmp_path) not in text


def test_a_missing_records_path_is_refused_with_its_name(tmp_path):
    with pytest.raises(ConfigError, match="nowhere does not exist"):
        run(BenchmarksConfig(records=[str(tmp_path / "nowhere")], output=str(tmp_path / "b.md")))
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="no benchmark record"):
        run(BenchmarksConfig(records=[str(tmp_path / "empty")], output=str(tmp_path / "b.md")))
    assert not (tmp_path / "b.md").exists()
