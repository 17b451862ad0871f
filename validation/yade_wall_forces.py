"""Run the benchmark protocol in Yade and record the wall forces (or time the steps).

Run with Yade (it is not part of granulab; it has its own Python)::

    PACKING=packing.txt STEPS=300 RECORD=1 OUT=yade_walls.txt \\
        yade -j1 -n -x validation/yade_wall_forces.py
    PACKING=packing.txt STEPS=3000 RECORD=0 yade -j1 -n -x validation/yade_wall_forces.py
    LAW=hertz_mindlin PACKING=packing.txt STEPS=100 RECORD=1 OUT=yade_hm.txt yade -j1 -n -x validation/yade_wall_forces.py

Configuration (environment variables):

    PACKING  packing file: first line "# box xmin ymin zmin xmax ymax zmax", then one
             "x y z r" line per sphere (metres). Required.
    STEPS    number of time steps (default 300).
    RECORD   1: record the wall forces after every step and write them to OUT;
             0: run all steps in one go and print one JSON timing line (default 1).
    OUT      output file for RECORD=1 (default "yade_wall_forces.txt").
    LAW      the sphere contact law (default "linear"):
             linear         FrictMat spheres, Ip2_FrictMat_FrictMat_FrictPhys +
                            Law2_ScGeom_FrictPhys_CundallStrack;
             hertz_mindlin  FrictMat spheres and walls, Ip2_FrictMat_FrictMat_MindlinPhys +
                            Law2_ScGeom_MindlinPhys_Mindlin (no viscous damping, no adhesion, no
                            moments); young and poisson are Young's modulus and Poisson's ratio;
             rolling        CohFrictMat spheres without cohesion (isCohesive=False,
                            momentRotationLaw=True, alphaKr=ALPHA_KR, etaRoll=ETA_ROLL,
                            alphaKtw=ALPHA_KTW, etaTwist=ETA_TWIST), Ig2_Sphere_Sphere_ScGeom6D +
                            Ip2_CohFrictMat_CohFrictMat_CohFrictPhys +
                            Law2_ScGeom6D_CohFrictPhys_CohesionMoment(useIncrementalForm=True,
                            always_use_moment_law=True); the FrictMat walls keep the linear law
                            (Yade has no CohFrictMat-FrictMat functor: FrictPhys, CundallStrack).
    ALPHA_KR, ETA_ROLL, ALPHA_KTW, ETA_TWIST  the rolling and twisting stiffness and friction
             coefficients of LAW=rolling (defaults 2.0, 0.5, 0.0, 0.0).

The benchmark protocol: the spheres of the packing, FrictMat(young=2e8, poisson=0.3,
friction 30 degrees, density 2800); six zero-thickness walls on the box of the packing,
FrictMat(young=2e8, poisson=0.3, friction 0, density 0); Yade's engines with their
defaults: the contacts of LAW (linear elastic-frictional by default) and
NewtonIntegrator(damping=0.03);
dt = 0.5 * PWaveTimeStep(). The four lateral walls are fixed; the bottom z wall moves up at
0.05 m/s and the top z wall down at 0.05 m/s. Walls are told apart by their normal axis and
position, not by the order aabbWalls creates them in.

Output with RECORD=1: one header comment line (the law, with LAW=rolling its four coefficients as
"alpha_kr 2.0 ..."; dt with repr() precision, the sphere count and the column names), then one
line per step::

    step  fx fy fz (xmin)  fx fy fz (xmax)  ... (ymin, ymax, zmin)  fx fy fz (zmax)  contacts

step is 1-based, the 18 forces are O.forces.f(wall) after that step (repr() precision), and
contacts is the number of real interactions after that step.

Output with RECORD=0: one JSON line on standard output,
{"engine": "yade", "protocol": "bench", "threads", "spheres", "steps", "seconds",
"steps_per_s", "dt"}.
"""
import json
import os
import time

PACKING = os.environ.get("PACKING", "")
STEPS = int(os.environ.get("STEPS", "300"))
RECORD = int(os.environ.get("RECORD", "1"))
OUT = os.environ.get("OUT", "yade_wall_forces.txt")
LAW = os.environ.get("LAW", "linear")
ROLLING = {name: float(os.environ.get(name, default)) for name, default in
           (("ALPHA_KR", "2.0"), ("ETA_ROLL", "0.5"), ("ALPHA_KTW", "0.0"), ("ETA_TWIST", "0.0"))}
if LAW not in ("linear", "hertz_mindlin", "rolling"):
    raise SystemExit("LAW must be linear, hertz_mindlin or rolling, not %r" % LAW)
if not PACKING:
    raise SystemExit("set PACKING to a packing file ('# box ...' line, then 'x y z r' lines)")

WALL_SPEED = 0.05  # m/s; the z walls close in at this speed each
WALL_NAMES = ("xmin", "xmax", "ymin", "ymax", "zmin", "zmax")


def read_packing(path):
    """Return (lo, hi, spheres) from a packing file; spheres is a list of (x, y, z, r)."""
    with open(path) as f:
        header = f.readline().split()
        if header[:2] != ["#", "box"] or len(header) < 8:
            raise SystemExit("%s: first line must be '# box xmin ymin zmin xmax ymax zmax'" % path)
        box = [float(v) for v in header[2:8]]
        spheres = []
        for line in f:
            fields = line.split()
            if fields and not fields[0].startswith("#"):
                spheres.append(tuple(float(v) for v in fields[:4]))
    return Vector3(*box[:3]), Vector3(*box[3:]), spheres


def identify_walls(wall_ids, lo, hi):
    """Map each wall name (xmin ... zmax) to its body id, from each wall's geometry.

    A zero-thickness wall is a Box whose half-extent is zero along its normal axis; whether it is
    the min or the max wall follows from its position relative to the box centre.
    """
    centre = (lo + hi) / 2
    by_name = {}
    for i in wall_ids:
        body = O.bodies[i]
        ext = body.shape.extents
        axis = min(range(3), key=lambda k: abs(ext[k]))
        side = "min" if body.state.pos[axis] < centre[axis] else "max"
        name = "xyz"[axis] + side
        if name in by_name:
            raise SystemExit("two walls identified as %s" % name)
        by_name[name] = i
    if sorted(by_name) != sorted(WALL_NAMES):
        raise SystemExit("could not identify the six walls: %s" % sorted(by_name))
    return [by_name[name] for name in WALL_NAMES]


lo, hi, spheres = read_packing(PACKING)
if LAW == "rolling":
    O.materials.append(CohFrictMat(young=2e8, poisson=0.3, frictionAngle=radians(30), density=2800,
                                   isCohesive=False, momentRotationLaw=True, alphaKr=ROLLING["ALPHA_KR"],
                                   etaRoll=ROLLING["ETA_ROLL"], alphaKtw=ROLLING["ALPHA_KTW"],
                                   etaTwist=ROLLING["ETA_TWIST"], label="grains"))
else:
    O.materials.append(FrictMat(young=2e8, poisson=0.3, frictionAngle=radians(30), density=2800,
                                label="grains"))
O.materials.append(FrictMat(young=2e8, poisson=0.3, frictionAngle=0, density=0, label="walls"))
wall_ids = O.bodies.append(aabbWalls([lo, hi], thickness=0, material="walls"))
O.bodies.append([sphere((x, y, z), r, material="grains") for x, y, z, r in spheres])
N = len(spheres)

LOOPS = {
    "linear": lambda: InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Box_Sphere_ScGeom()],
                                      [Ip2_FrictMat_FrictMat_FrictPhys()],
                                      [Law2_ScGeom_FrictPhys_CundallStrack()]),
    "hertz_mindlin": lambda: InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Box_Sphere_ScGeom()],
                                             [Ip2_FrictMat_FrictMat_MindlinPhys()],
                                             [Law2_ScGeom_MindlinPhys_Mindlin()]),
    "rolling": lambda: InteractionLoop([Ig2_Sphere_Sphere_ScGeom6D(), Ig2_Box_Sphere_ScGeom()],
                                       [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(), Ip2_FrictMat_FrictMat_FrictPhys()],
                                       [Law2_ScGeom6D_CohFrictPhys_CohesionMoment(useIncrementalForm=True,
                                                                                 always_use_moment_law=True),
                                        Law2_ScGeom_FrictPhys_CundallStrack()]),
}
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Box_Aabb()]),
    LOOPS[LAW](),
    NewtonIntegrator(damping=0.03),
]
O.dt = 0.5 * PWaveTimeStep()

walls = identify_walls(wall_ids, lo, hi)  # ids in the order of WALL_NAMES
for i in walls:
    O.bodies[i].state.vel = Vector3(0, 0, 0)
O.bodies[walls[WALL_NAMES.index("zmin")]].state.vel = Vector3(0, 0, WALL_SPEED)
O.bodies[walls[WALL_NAMES.index("zmax")]].state.vel = Vector3(0, 0, -WALL_SPEED)

if RECORD:
    columns = " ".join("f%s_%s" % (c, name) for name in WALL_NAMES for c in "xyz")
    with open(OUT, "w") as out:
        rolling = "".join(" %s %r" % (k.lower(), v) for k, v in sorted(ROLLING.items())) if LAW == "rolling" else ""
        out.write("# yade benchmark protocol law %s%s dt %r spheres %d steps %d columns: step %s contacts\n"
                  % (LAW, rolling, O.dt, N, STEPS, columns))
        for step in range(1, STEPS + 1):
            O.step()
            row = [repr(f[k]) for f in (O.forces.f(i) for i in walls) for k in range(3)]
            out.write("%d %s %d\n" % (step, " ".join(row), O.interactions.countReal()))
else:
    t0 = time.perf_counter()
    O.run(STEPS, True)
    seconds = time.perf_counter() - t0
    print(json.dumps({"engine": "yade", "protocol": "bench", "law": LAW, "threads": O.numThreads,
                      "spheres": N, "steps": STEPS, "seconds": round(seconds, 4),
                      "steps_per_s": round(STEPS / seconds, 2), "dt": O.dt}), flush=True)
