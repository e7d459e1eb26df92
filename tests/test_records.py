import json

from exorun.records.jsonl import JsonlWriter, read_jsonl


def test_torn_tail_is_ignored_and_repaired(tmp_path):
    path = tmp_path / "x.jsonl"
    with JsonlWriter(path) as w:
        w.append({"a": 1})
        w.append({"a": 2})
    with open(path, "a") as fh:
        fh.write('{"a": 3')  # killed mid-write
    assert read_jsonl(path) == [{"a": 1}, {"a": 2}]
    with JsonlWriter(path) as w:
        w.append({"a": 4})
    assert read_jsonl(path) == [{"a": 1}, {"a": 2}, {"a": 4}]
    assert all(json.loads(line) for line in path.read_text().splitlines())


def test_documented_fields_match_schema():
    from pathlib import Path

    from exorun.records.interaction import RECORD_SCHEMA

    doc = (Path(__file__).resolve().parent.parent / "docs" / "records.md").read_text()
    for field in RECORD_SCHEMA["properties"]:
        assert f"`{field}`" in doc, f"docs/records.md does not document {field}"
