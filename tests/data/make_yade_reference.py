"""Regenerate the small Yade reference of tests/physics/test_yade_reference.py (not run by pytest;
needs Yade)::

    python tests/data/make_yade_reference.py

It writes the test's packing (tests.helpers.yade_reference_packing: spheres on a jittered
lattice, made from a seed, so that the test makes the same packing itself) to a temporary file,
runs validation/yade_wall_forces.py in Yade on it for 100 steps, and keeps Yade's wall forces in
tests/data/yade_small_wall_forces.txt.
"""
import os
import subprocess
import tempfile
from pathlib import Path

from tests.helpers import yade_reference_packing

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "tests" / "data" / "yade_small_wall_forces.txt"

if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        packing = Path(tmp) / "packing.txt"
        yade_reference_packing(packing)
        env = dict(os.environ, PACKING=str(packing), STEPS="100", RECORD="1", OUT=str(OUT))
        subprocess.run(["yade", "-j1", "-n", "-x", str(ROOT / "validation" / "yade_wall_forces.py")], env=env,
                       check=True)
    print("wrote", OUT)
