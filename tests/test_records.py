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


def test_a_record_round_trips_through_the_typed_object_byte_for_byte(tmp_path):
    """Typed in memory, a dict only at the file: what is read back is written back unchanged,
    the first runs' records (no `interpreter`, no `speech`) included."""
    from exorun.records.interaction import Interaction
    from exorun.records.store import ParticipantStore
    from exorun.records.validate import check_record, read_interactions
    from tests.records import make_record

    new = make_record(decision={"arms": {"scale": 3}}).with_context(recaptured=True).to_dict()
    old = {k: v for k, v in make_record(iteration=2).to_dict().items() if k not in ("interpreter", "speech")}
    for line in (new, old):
        assert check_record(line) == []
        assert Interaction.from_dict(line).to_dict() == line
    path = tmp_path / "interactions.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in (new, old)))
    store = ParticipantStore(tmp_path / "store", "p1")
    store.reconcile(read_interactions(path))  # a resume writes a killed run's records into the history
    store.close()
    history = read_jsonl(tmp_path / "store" / "p1" / "history.jsonl", check=check_record)
    assert history == [new, old]
    # The typed object is its own: changing the dict it came from changes nothing recorded.
    rec = Interaction.from_dict(new)
    new["decision"]["arms"]["scale"] = 99
    assert rec.decision == {"arms": {"scale": 3}}
