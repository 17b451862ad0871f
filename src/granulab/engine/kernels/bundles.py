"""The arrays the step loop works on, grouped per object: what ``advance`` and its phases take.

Each bundle is a named tuple of arrays (numba compiles a named tuple into a plain struct: reading
a field costs what reading an argument does) and is filled in one place, by the object that owns
the arrays (``kernel_arrays()`` of engine.state, engine.neighbors and engine.membrane). Within a
bundle the fields come in three groups, in this order:

- static: set when the sample is built or the lists are rebuilt, only read by the step;
- per step: the state the step advances (positions, velocities, contact history);
- scratch: written and read within one step, meaningless between steps (the ``Scratch`` bundle).

Units are SI throughout: m, s, kg, N, N·m, Pa, rad.

A kernel with a prange loop takes every array it needs out of its bundles before the loop, and
the per-element functions the loop calls (wall_contact, leapfrog_sphere, ...) take arrays: numba
loses writes made through a named tuple's field inside a parallel loop (numba issues 5872, 7135).
"""

from collections import namedtuple

StepControl = namedtuple("StepControl", "nsteps step0 dt damping gx gy gz mem_update_every")
StepControl.__doc__ = """What a call of the loop does: nsteps steps from step number step0, time step dt [s],
Cundall damping ratio λ [-], gravity (gx, gy, gz) [m/s²]; the membrane's slow forces are refreshed
every mem_update_every steps."""

Materials = namedtuple("Materials", "young poisson tan_friction law rolling")
Materials.__doc__ = """Static, per material: the elastic constants E [Pa] and ν [-] (the linear law's modulus
and ks/kn ratio, or Hertz–Mindlin's Young modulus and Poisson ratio); per pair of materials: tan φ
of the contact friction angle (M, M); the normal law of every contact (laws.LINEAR or
laws.HERTZ_MINDLIN); the rolling resistance of sphere pairs, (αr, ηr, αt, ηt) [-]: rolling and
twisting stiffness and friction coefficients (none where η is 0; laws.rolling_moment, twisting_moment)."""

Spheres = namedtuple("Spheres", "radius inv_mass inv_inertia material fixed clump offset external "
                                "pos vel angvel ori force torque")
Spheres.__doc__ = """Per sphere (N). Static: radius [m], 1/m [1/kg], 1/I [1/(kg·m²)], material index,
fixed (moved only by its velocity), clump index (-1: a body of its own), offset from its clump's
centre in the clump's body frame [m], external: a constant force the lab applies [N] (the
equivalent-force boundary). Per step: pos [m], vel [m/s], angvel [rad/s], ori (unit quaternion
w, x, y, z), force [N] and torque [N·m] of the step."""

Clumps = namedtuple("Clumps", "member_start members inv_mass inertia fixed pos vel angvel angmom ori force torque")
Clumps.__doc__ = """Per rigid clump (C). Static: members[member_start[c]:member_start[c + 1]] are its
spheres, 1/M [1/kg], principal moments of inertia (C, 3) [kg·m²], fixed. Per step: centre of
mass [m], velocity [m/s], angular velocity [rad/s], angular momentum [kg·m²/s], orientation
(quaternion), and the force [N] and torque about the centre [N·m] its members sum to."""

Walls = namedtuple("Walls", "kind axis side material centre cand_start cand_list cand_owner "
                            "pos vel force normal_force contacts shear active contact_force normal")
Walls.__doc__ = """Per wall (W), a plane or the inside of a cylinder (wall_geometry). Static: kind
(wall_geometry.PLANE or CYLINDER), axis (0, 1, 2: a plane's normal, a cylinder's axis), side (+1:
a plane's normal points along +axis; -1 for a cylinder), material index, a point on a cylinder's
axis [m]; the (sphere, wall) candidates of the last list build, in sphere order:
cand_list[cand_start[i]:cand_start[i + 1]] are sphere i's walls, cand_owner[c] the sphere of
slot c. Per step: position (a plane's coordinate along its axis, a cylinder's radius) [m], its
velocity [m/s], total force of the spheres on it [N], its outward normal part [N] and its
contact count; per (sphere, wall) candidate c: the shear force [N], active flag and last normal
of the contact, and the force of the sphere on the wall [N] (0 where not in contact)."""

Pairs = namedtuple("Pairs", "row_start neighbor first col_start col_slot col_owner "
                            "stiffness shear normal active force overlap col_force col_torque moment twist")
Pairs.__doc__ = """The candidate sphere pairs of the half neighbour list (P), built with the lists.
Static: row i is neighbor[row_start[i]:row_start[i + 1]] (the second spheres j > i), first[k]
the first sphere of pair k; the transposed list's slots col_start (per sphere), col_slot (per
pair) and col_owner (per slot). Per step: the law's constants, set when the contact forms ((kn, ks) [N/m] or (kno, kso) [N/m^1.5]), shear
force [N], last normal, active flag, force on the first sphere [N], overlap [m]; per transposed
slot, what the second sphere gets: the force [N] it subtracts and its torque [N·m]; the rolling and
twisting moments of the contact [N·m] (0 without rolling resistance)."""

Travel = namedtuple("Travel", "sphere_pos_at_build sphere_sq wall_pos_at_build wall_sq node_sq")
Travel.__doc__ = """The travel allowances since the last build (static between builds): a sphere
farther than sqrt(sphere_sq[i]) from sphere_pos_at_build[i], a wall farther than sqrt(wall_sq)
from wall_pos_at_build[w], or a membrane node farther than sqrt(node_sq[n]) from its place at
the candidates' build ends the call for a rebuild [m, m²]."""

MembraneLaw = namedtuple("MembraneLaw", "stiffness tension_only pressure follower material damping chamfer "
                                        "inward_only")
MembraneLaw.__doc__ = """Static scalars of the membrane: edge-spring stiffness [N/m], tension_only,
pressure [Pa], follower (pressure normal to the current triangle rather than fixed), contact
material index, the nodes' Cundall damping [-], the cover plates' chamfer [m], inward_only."""

MembraneSheet = namedtuple("MembraneSheet", "node_inv_mass node_normal node_plane node_hold_axis node_hold_at "
                                            "tri tri_dir edge_start edge_other edge_rest tri_start tri_list region "
                                            "node_pos node_vel node_force node_slow slow_at tri_force")
MembraneSheet.__doc__ = """Per membrane node (M), triangle (T) and edge. Static: 1/m [1/kg], the
outward normal and plane n·x [m] of a node's face, the axis and coordinate a node is held at
(-1: free), triangles' nodes and initial outward normals, each node's edges
(edge_other[edge_start[n]:edge_start[n + 1]], rest lengths [m]) and triangles, the wall indices
bounding the active region. Per step: node positions [m], velocities [m/s], total forces [N],
the slow force (springs and pressure) [N] and the step it was computed at (slow_at[0], -1: not
yet), and each triangle's pressure force [N]."""

MembraneContacts = namedtuple("MembraneContacts", "node_pos_at_build start owners tri dist region node_start "
                                                  "node_slot node_corner geom shear normal active react load")
MembraneContacts.__doc__ = """The (sphere, triangle) candidates of the last candidate build. Static:
each node's place at the build [m]; sphere i's candidates are slots start[i]:start[i + 1] with
their triangle, centre-to-triangle distance at the build [m] and closest region; owners, the
spheres with candidates (ascending); each node's slots (node_start, node_slot, node_corner). Per
step: the contact's geometry, shear force [N], normal, active flag and the reaction on the
triangle's three nodes [N]; per owner k, the force [N] and torque [N·m] of the membrane on
sphere owners[k], load[k] = (Fx, Fy, Fz, Tx, Ty, Tz)."""

Scratch = namedtuple("Scratch", "touching clip node_moved")
Scratch.__doc__ = """Scratch of one step: touching (per pair, the pair loop's packed list of
touching pairs), clip (per triangle, the pressure's polygon clipping), node_moved (per node, its
distance from its place at the candidates' build [m], set at the start of a call and kept by the
node motion)."""
