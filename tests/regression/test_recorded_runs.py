"""The recorded runs (tests/regression/cases.py) against reference.json: the demo, the triaxial
test on each of the four lateral boundaries, a clump sample and a checkpoint-and-resume.

Everywhere: each array's fingerprint within 1e-5 of its scale. A generic x86-64 build's round-off
moves them by up to about 5e-7 over these 400 steps from a lattice (which starts out of
equilibrium); a change to the physics moves them by far more. Not for the demo, whose preparation ends where the
unbalanced force crosses a threshold, nor for the equivalent-force boundary, whose choice of the
outermost grains a round-off can flip: another CPU changes both by more than round-off, so they
are compared by digest only. On a machine with a recorded signature: every array bit for bit.
"""

import json

import numpy as np
import pytest

from tests.regression.cases import all_cases
from tests.regression.fingerprint import digest, fingerprint, machine_signature
from tests.regression.record import REFERENCE


@pytest.fixture(scope="module")
def outcomes(tmp_path_factory):
    return all_cases(tmp_path_factory.mktemp("regression"))


@pytest.fixture(scope="module")
def reference():
    return json.loads(REFERENCE.read_text())


def test_every_case_and_array_is_recorded(outcomes, reference):
    assert {c: sorted(a) for c, a in outcomes.items()} == {c: sorted(a) for c, a in reference["fingerprints"].items()}


@pytest.mark.parametrize("case", ["rigid", "membrane", "sleeve", "clumps", "resume"])
def test_fingerprints_match_the_record(outcomes, reference, case):
    for name, values in outcomes[case].items():
        got, want = np.array(fingerprint(values)), np.array(reference["fingerprints"][case][name])
        scale = max(want[0], 1e-300)
        assert np.all(np.abs(got - want) <= 1e-5 * scale), f"{case}: {name} {got} != {want}"


def test_bit_identical_on_a_recorded_machine(outcomes, reference):
    recorded = reference["digests"].get(machine_signature())
    if recorded is None:
        pytest.skip("no digests recorded on this kind of machine (python -m tests.regression.record --add-digests)")
    differ = [f"{c}: {k}" for c, arrays in outcomes.items() for k, v in arrays.items() if digest(v) != recorded[c][k]]
    assert not differ, "not bit-identical: " + ", ".join(differ)
