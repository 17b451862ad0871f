"""Regenerate the small Yade reference of tests/physics/test_yade_reference.py (not run by pytest;
needs Yade)::

    python tests/data/make_yade_reference.py

It writes the test's packing (tests.helpers.yade_reference_packing: spheres on a jittered
lattice, made from a seed, so that the test makes the same packing itself) to a temporary file,
runs validation/yade_wall_forces.py in Yade on it for 100 steps under each contact law, and keeps
Yade's wall forces in tests/data/yade_small_wall_forces.txt (linear) and
tests/data/yade_small_wall_forces_<law>.txt (the others).
"""
import os
import subprocess
import tempfile
from pathlib import Path

from tests.helpers import yade_reference_packing

ROOT = Path(__file__).resolve().parents[2]
DATA = ROOT / "tests" / "data"
OUT = {"linear": DATA / "yade_small_wall_forces.txt",
       "hertz_mindlin": DATA / "yade_small_wall_forces_hertz_mindlin.txt",
       "rolling": DATA / "yade_small_wall_forces_rolling.txt"}
# the rolling law with rolling and twisting resistance both on
ROLLING = {"ALPHA_KR": "2.0", "ETA_ROLL": "0.5", "ALPHA_KTW": "1.0", "ETA_TWIST": "0.3"}

if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        packing = Path(tmp) / "packing.txt"
        yade_reference_packing(packing)
        for law, out in OUT.items():
            env = dict(os.environ, PACKING=str(packing), STEPS="100", RECORD="1", OUT=str(out), LAW=law, **ROLLING)
            subprocess.run(["yade", "-j1", "-n", "-x", str(ROOT / "validation" / "yade_wall_forces.py")], env=env,
                           check=True)
            print("wrote", out)
