"""Record the regression runs: ``python -m tests.regression.record``.

Writes tests/regression/reference.json: each case's fingerprints (compared on every machine) and
this machine's digests (compared on machines with the same signature). Run it only when a change
is meant to change results, and say so in the commit; a refactoring must pass the test unchanged.
``--add-digests`` keeps the fingerprints and adds this machine's digests.
"""

from __future__ import annotations

import json
import sys
import tempfile
from pathlib import Path

from tests.regression.cases import all_cases
from tests.regression.fingerprint import digest, fingerprint, machine_signature

REFERENCE = Path(__file__).resolve().parent / "reference.json"


def main(argv: list[str]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cases = all_cases(Path(tmp))
    old = json.loads(REFERENCE.read_text()) if REFERENCE.is_file() else {}
    ref = {"fingerprints": old.get("fingerprints", {}) if "--add-digests" in argv else {},
           "digests": old.get("digests", {}) if "--add-digests" in argv else {}}
    if "--add-digests" not in argv:
        ref["fingerprints"] = {c: {k: fingerprint(v) for k, v in arrays.items()} for c, arrays in cases.items()}
    ref["digests"][machine_signature()] = {c: {k: digest(v) for k, v in arrays.items()} for c, arrays in cases.items()}
    REFERENCE.write_text(json.dumps(ref, indent=1, sort_keys=True) + "\n")
    print(f"wrote {REFERENCE.name}: {len(cases)} cases, machine {machine_signature()}")


if __name__ == "__main__":
    main(sys.argv[1:])
