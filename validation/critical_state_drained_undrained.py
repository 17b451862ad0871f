"""The critical state of one material reached drained and undrained: its friction angle
φcs = asin(3M/(6 + M)), M = q/p' at the end of each test, agrees between the two.

    python validation/critical_state_drained_undrained.py --out results/critical_state_check

Prepares one sample of particle A (2,000 spheres, particle friction 30°) compacted to 100 kPa at
a void ratio a little below its critical one at 200 kPa (compaction.target_void_ratio, default
0.735; e ≈ 0.73 after consolidation, where the critical-state line of the stages tutorial's
campaign has e = 0.75), then runs on it, each into its own folder under --out:

* ``drained``: isotropic consolidation to 200 kPa, drained triaxial compression at constant σ3;
* ``undrained``: the same consolidation, then undrained (constant-volume) compression;

both to --strain axial strain (default 30 %). The drained test ends near 270 kPa at almost
constant volume; the undrained one dilates towards the critical state of its void ratio (p'
rising to about 0.6 MPa). A looser sample liquefies undrained (at e = 0.75 it did, at 13 %), and a
dense one's path still climbs at 30 % at a stress ratio above the critical one: neither gives an
undrained critical state. Prints each test's critical state (the means over the last 5 % of axial
strain of its last stage, with whether q, p' and e were steady there) and the difference of the
two friction angles.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import granulab
from granulab.config import PreparationSpec
from granulab.engine.threads import use_threads
from granulab.io.samples import save_sample
from granulab.lab.preparation import prepare


def sample_spec(void_ratio: float) -> dict:
    """The tutorial's particle-A cloud compacted to 100 kPa at ``void_ratio``."""
    return {"material": {"young": 2e8, "poisson": 0.3, "density": 2800.0, "friction_deg": 30.0},
            "cloud": {"box": [0.06, 0.06, 0.12], "r_mean": 0.0022, "r_rel_fuzz": 0.4, "count": 2000, "seed": 7},
            "compaction": {"stress": 100e3, "friction_deg": 30.0, "target_void_ratio": void_ratio}}


def test_spec(sample: Path, drainage: str, strain: float, folder: Path) -> dict:
    return {"sample": {"file": str(sample)},
            "test": {"confining_stress": 200e3, "strain_rate": 0.5, "max_axial_strain": strain + 0.05,
                     "stages": [{"type": "isotropic"}, {"type": drainage, "until_axial_strain": strain}]},
            "record": {"every_steps": 1000},
            "output": {"folder": str(folder), "vtk": False}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default="results/critical_state_check")
    ap.add_argument("--void-ratio", type=float, default=0.735, help="the sample's void ratio at 100 kPa")
    ap.add_argument("--strain", type=float, default=0.30, help="axial strain of each test's shearing stage")
    ap.add_argument("--threads", default="auto")
    args = ap.parse_args()
    use_threads(args.threads)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    sample = out / "sample.h5"
    if not sample.is_file():
        sim, meta = prepare(PreparationSpec.model_validate(sample_spec(args.void_ratio)))
        save_sample(sample, sim, meta)
    ends = {}
    for drainage in ("drained", "undrained"):
        res = granulab.run(test_spec(sample.resolve(), drainage, args.strain, out / drainage), progress=False,
                           log=lambda m: None)
        cs = res.summary["critical_state"]
        ends[drainage] = cs
        if cs is None:  # a liquefied undrained stage (too loose a sample): no critical state
            print(f"{drainage:9}: no critical state ({res.summary['stages'][-1]['end_reason']}); try a denser sample")
            return
        print(f"{drainage:9}: p' = {cs['p'] / 1e3:7.1f} kPa, q = {cs['q'] / 1e3:7.1f} kPa, e = {cs['void_ratio']:.3f}, "
              f"M = {cs['stress_ratio']:.3f}, φcs = {cs['friction_deg']:.2f}°, steady: {cs['reached']}")
    gap = ends["undrained"]["friction_deg"] - ends["drained"]["friction_deg"]
    print(f"undrained − drained φcs = {gap:+.2f}° (asin(3M/(6 + M)) from M = q/p')")
    (out / "critical_states.json").write_text(json.dumps(dict(ends, difference_deg=gap), indent=1))


if __name__ == "__main__":
    main()
