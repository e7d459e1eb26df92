"""`exorun-enroll ID`: register a participant (pseudonymous id, local data directory)."""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from datetime import UTC, datetime
from pathlib import Path

ID_PATTERN = re.compile(r"[A-Za-z0-9_-]{1,32}")


def enroll(participant_id: str, data_dir: Path, notes: str = "") -> Path:
    if not ID_PATTERN.fullmatch(participant_id):
        raise ValueError("use a pseudonymous id of letters, digits, - or _ (e.g. P07), never a name")
    d = data_dir / participant_id
    meta = d / "participant.json"
    if meta.exists():
        raise FileExistsError(f"{participant_id} is already enrolled in {data_dir}")
    d.mkdir(parents=True, exist_ok=True)
    meta.write_text(
        json.dumps(
            {
                "id": participant_id,
                "enrolled": datetime.now(UTC).isoformat(timespec="seconds"),
                "pseudonymous": True,
                "notes": notes,
            },
            indent=2,
        )
    )
    return meta


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="exorun-enroll", description=__doc__)
    parser.add_argument("id", help="pseudonymous participant id, e.g. P07")
    parser.add_argument(
        "--data-dir",
        type=Path,
        default=Path("data/participants"),
        help="the study's participant data directory (stays on this disk)",
    )
    parser.add_argument("--notes", default="")
    args = parser.parse_args(argv)
    os.umask(0o077)  # participant data: files 0600, directories 0700
    try:
        meta = enroll(args.id, args.data_dir, args.notes)
    except (ValueError, FileExistsError) as exc:
        print(f"exorun-enroll: {exc}", file=sys.stderr)
        return 2
    print(f"enrolled {args.id}: {meta.parent}")
    print(
        f"first session (calibrates): exorun participant=human user=human user.id={args.id} "
        f"store=lab store.dir={args.data_dir}"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
