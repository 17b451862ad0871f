"""Regenerate the small Yade reference of tests/physics/test_yade_reference.py (not run by pytest).

    python tests/data/make_yade_reference.py /path/to/reference/packing.txt
    PACKING=tests/data/yade_small_packing.txt STEPS=100 RECORD=1 OUT=tests/data/yade_small_wall_forces.txt \
        yade -j1 -n -x validation/yade_wall_forces.py

The sub-packing keeps the spheres of the big reference packing that lie inside
[0, 0.035] x [0, 0.035] x [0, 0.05] m up to an overlap of 0.3 mm with the new walls, so that
every wall has contacts from the first step.
"""
import sys

import numpy as np

from granulab.io.packing import read_packing, write_packing

HI = np.array([0.035, 0.035, 0.05])
OVERLAP = 3e-4

if __name__ == "__main__":
    big = read_packing(sys.argv[1])
    keep = np.all(big.positions + big.radii[:, None] <= HI + OVERLAP, axis=1)
    write_packing("tests/data/yade_small_packing.txt", big.positions[keep], big.radii[keep], big.lo, HI)
    print(int(keep.sum()), "spheres")
