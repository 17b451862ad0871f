# The calibration triaxial of the reference study (docs/reference_study.md) in Yade 2023.02a, for
# the stress-strain comparison with granulab (validation/compare_triaxial.py). Runs in Yade, not
# in granulab's Python:
#
#   PACKING=dense.txt STRAIN=0.10 OUT=yade_curve.csv yade -j2 -n -x validation/yade_triaxial_curve.py
#
# Loads an "x y z r" packing with its "# box" line (e.g. one written by `granulab prepare
# --packing-out` or the reference packings), sets the particle friction (FRICTION, degrees,
# default 30) with frictionless walls and platens, and loads it at 50 %/s (RATE) in z with
# Yade's TriaxialStressController holding x and y at 200 kPa (SIGMA), both platens moving. Every EVERY iterations it
# writes one CSV row: iteration, time, axial strain, x and y strains (engineering, from the
# walls, compression positive), stresses on the six walls (force / current area, Pa).
import os, time
from yade import pack

PACKING = os.environ["PACKING"]
STRAIN = float(os.environ.get("STRAIN", "0.10"))
RATE = float(os.environ.get("RATE", "0.5"))
SIGMA = float(os.environ.get("SIGMA", "200e3"))
FRICTION = float(os.environ.get("FRICTION", "30"))
EVERY = int(os.environ.get("EVERY", "500"))
OUT = os.environ.get("OUT", "yade_curve.csv")
young, poisson, rho = 2e8, 0.3, 2800.0

O.materials.append(FrictMat(young=young, poisson=poisson, frictionAngle=radians(FRICTION), density=rho, label="grains"))
O.materials.append(FrictMat(young=young, poisson=poisson, frictionAngle=0, density=0, label="walls"))
rows = [line.split() for line in open(PACKING)]
lo, hi = Vector3(*map(float, rows[0][2:5])), Vector3(*map(float, rows[0][5:8]))
O.bodies.append(aabbWalls([lo, hi], thickness=0, material="walls"))
O.bodies.append([sphere(tuple(map(float, r[:3])), float(r[3]), material="grains") for r in rows[1:]])

triax = TriaxialStressController(thickness=0, stressMask=3, internalCompaction=False)
triax.goal1 = triax.goal2 = -SIGMA
triax.goal3 = -RATE
triax.strainDamping = 0  # the platens start at the full rate, as granulab's do (Yade's default ramps it up)
O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Box_Aabb()]),
    InteractionLoop([Ig2_Sphere_Sphere_ScGeom(), Ig2_Box_Sphere_ScGeom()],
                    [Ip2_FrictMat_FrictMat_FrictPhys()],
                    [Law2_ScGeom_FrictPhys_CundallStrack()]),
    triax,
    NewtonIntegrator(damping=0.03),
]
O.dt = 0.5 * PWaveTimeStep()
ids = [triax.wall_left_id, triax.wall_right_id, triax.wall_bottom_id, triax.wall_top_id,
       triax.wall_back_id, triax.wall_front_id]  # Yade's names for x-, x+, y-, y+, z-, z+


def extent():
    p = [O.bodies[i].state.pos for i in ids]
    return p[1][0] - p[0][0], p[3][1] - p[2][1], p[5][2] - p[4][2]


L0 = extent()
out = open(OUT, "w")
out.write("iteration,time,axial_strain,strain_x,strain_y,s_xm,s_xp,s_ym,s_yp,s_zm,s_zp\n")


def record():
    L = extent()
    area = (L[1] * L[2], L[1] * L[2], L[0] * L[2], L[0] * L[2], L[0] * L[1], L[0] * L[1])
    s = [abs(O.forces.f(i)[k // 2]) / area[k] for k, i in enumerate(ids)]
    e = [(L0[a] - L[a]) / L0[a] for a in range(3)]
    out.write("%d,%.9g,%.9g,%.9g,%.9g,%s\n" % (O.iter, O.time, e[2], e[0], e[1], ",".join("%.9g" % v for v in s)))
    out.flush()
    return e[2]


t0 = time.time()
O.run(1, True)
while record() < STRAIN:
    O.run(EVERY, True)
print('{"phase": "triaxial", "iters": %d, "seconds": %.2f, "dt": %g}' % (O.iter, time.time() - t0, O.dt), flush=True)
