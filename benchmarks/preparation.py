"""Sample preparation time of granulab against Yade's reference script, back to back.

    python benchmarks/preparation.py [--friction 30] [--threads 1] [--reference-dir ../shared/reference]

Runs, in turn: Yade's reference compaction of the calibration sample (8,300 spheres to 200 kPa
and 3 % unbalanced force; ``yade -jT -n -x <reference-dir>/yade_triaxial.py`` with
COMPACTION_FRICTION and DEV_STEPS=1), then ``granulab prepare`` on the same set-up
(examples/prepare_calibration.toml with the same compaction friction). Prints each one's
iterations, seconds, porosity and unbalanced force, and the time ratio. Yade is a reference only
(``apt-get install yade``); without it only granulab runs.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run_yade(reference_dir: Path, friction: float, threads: int, timeout: float) -> dict:
    env = dict(os.environ, COMPACTION_FRICTION=str(friction), DEV_STEPS="1")
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run(["yade", f"-j{threads}", "-n", "-x", str(reference_dir / "yade_triaxial.py")],
                              cwd=tmp, env=env, capture_output=True, text=True, timeout=timeout)
    for line in proc.stdout.splitlines():
        if line.startswith("{") and '"compaction"' in line:
            row = json.loads(line)
            return dict(engine="yade", steps=row["iters"], seconds=row["seconds"], porosity=row["porosity"],
                        unbalanced=row["unbalanced"])
    raise RuntimeError("yade printed no compaction line:\n" + proc.stdout[-2000:] + proc.stderr[-2000:])


def run_granulab(friction: float, threads: int, timeout: float) -> dict:
    spec = (ROOT / "examples" / "prepare_calibration.toml").read_text()
    spec = re.sub(r"(\[compaction\][^\[]*?friction_deg = )[0-9.]+", rf"\g<1>{friction}", spec, flags=re.S)
    with tempfile.TemporaryDirectory() as tmp:
        spec_path = Path(tmp) / "spec.toml"
        spec_path.write_text(spec)
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "granulab.cli", "prepare", str(spec_path), "-o",
                               str(Path(tmp) / "sample.h5"), "--threads", str(threads)],
                              capture_output=True, text=True, timeout=timeout)
        wall = time.perf_counter() - t0
    m = re.search(r"porosity ([0-9.]+), unbalanced force ([0-9.]+), (\d+) steps in ([0-9.]+) s", proc.stdout)
    if proc.returncode != 0 or not m:
        raise RuntimeError("granulab prepare failed:\n" + proc.stdout + proc.stderr[-2000:])
    return dict(engine="granulab", steps=int(m.group(3)), seconds=float(m.group(4)), porosity=float(m.group(1)),
                unbalanced=float(m.group(2)), wall_seconds=round(wall, 2))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--friction", type=float, default=30.0, help="compaction friction [degree] (default 30)")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--reference-dir", default="../shared/reference")
    parser.add_argument("--timeout", type=float, default=3600)
    args = parser.parse_args(argv)
    rows = []
    if shutil.which("yade"):
        rows.append(run_yade(Path(args.reference_dir).resolve(), args.friction, args.threads, args.timeout))
    else:
        print("yade not found: granulab only", file=sys.stderr)
    rows.append(run_granulab(args.friction, args.threads, args.timeout))
    print(f"compaction of the calibration sample, friction {args.friction:g}°, {args.threads} thread(s)")
    print(f"{'engine':<10} {'steps':>8} {'seconds':>9} {'porosity':>9} {'unbalanced':>11}")
    for r in rows:
        print(f"{r['engine']:<10} {r['steps']:>8} {r['seconds']:>9.1f} {r['porosity']:>9.4f} {r['unbalanced']:>11.3f}")
    if len(rows) == 2:
        print(f"time ratio yade / granulab: {rows[0]['seconds'] / rows[1]['seconds']:.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
