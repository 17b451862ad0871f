"""Where a sphere is relative to a wall: the two wall kinds' geometry, in one place (numba only).

A wall is of one of two kinds (WallState.kind):

* PLANE: the plane x_a = p (a = axis[w], p = pos[w]) that pushes towards side s = ±1. The distance
  of a sphere centre x from it, along its normal n = s·e_a (towards the sphere), is
  d = s·(x_a − p) [m].
* CYLINDER: the inside of the circular cylinder of radius R = pos[w] about the line through
  centre[w] along axis a. With ρ the centre's offset from that line in the plane normal to the
  axis, d = R − |ρ| and n = −ρ/|ρ| (towards the axis); a centre on the axis takes n = −e_b, b the
  first axis other than a (any radial direction is as good there: d = R).

A sphere of radius r overlaps the wall by un = r − d (contact iff un >= 0), as a sphere–wall
contact of Yade's ScGeom.
"""

import math

from numba import njit

from . import FASTMATH

PLANE, CYLINDER = 0, 1


@njit(cache=True, inline="always", fastmath=FASTMATH, error_model="numpy")
def wall_distance(i, w, pos, wall_kind, wall_axis, wall_side, wall_pos, wall_centre):
    """(d, nx, ny, nz): the distance d [m] of sphere i's centre from wall w's surface along the
    wall's normal n at the sphere, n pointing from the wall towards the sphere (module doc)."""
    a = wall_axis[w]
    if wall_kind[w] == PLANE:
        s = wall_side[w]
        return (s * (pos[i, a] - wall_pos[w]), s if a == 0 else 0.0, s if a == 1 else 0.0,
                s if a == 2 else 0.0)
    # the cylinder: the offset from its axis, in the plane normal to it
    ox = 0.0 if a == 0 else pos[i, 0] - wall_centre[w, 0]
    oy = 0.0 if a == 1 else pos[i, 1] - wall_centre[w, 1]
    oz = 0.0 if a == 2 else pos[i, 2] - wall_centre[w, 2]
    rho = math.sqrt(ox * ox + oy * oy + oz * oz)
    if rho == 0.0:
        return wall_pos[w], (-1.0 if a != 0 else 0.0), (-1.0 if a == 0 else 0.0), 0.0
    return wall_pos[w] - rho, -ox / rho, -oy / rho, -oz / rho
