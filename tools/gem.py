#!/usr/bin/env python3
"""Writes assets/models/gem.obj: a faceted gem (a 12-sided table, crown and pavilion), a
closed mesh with one normal per facet, for the glass shot. Usage: python3 tools/gem.py"""
import math
import os

SIDES = 12
TABLE = (0.55, 0.35)   # radius, height of the table's ring
GIRDLE = (1.0, 0.0)
CULET = -0.85


def ring(radius, y, turn=0.0):
    return [(radius * math.cos(2 * math.pi * (k + turn) / SIDES), y,
             radius * math.sin(2 * math.pi * (k + turn) / SIDES)) for k in range(SIDES)]


def main():
    table, girdle = ring(*TABLE, 0.5), ring(*GIRDLE)
    top, culet = (0.0, TABLE[1], 0.0), (0.0, CULET, 0.0)
    faces = []  # each a list of points, counter-clockwise seen from outside
    for k in range(SIDES):
        n = (k + 1) % SIDES
        faces.append([top, table[n], table[k]])
        faces.append([table[k], table[n], girdle[n]])
        faces.append([table[k], girdle[n], girdle[k]])
        faces.append([girdle[k], girdle[n], culet])
    lines = ["# A faceted gem: written by tools/gem.py (CC0, public domain).", "o gem"]
    normals = []
    for f in faces:
        a, b, c = f
        u = [b[i] - a[i] for i in range(3)]
        v = [c[i] - a[i] for i in range(3)]
        nrm = [u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]]
        length = math.sqrt(sum(x * x for x in nrm))
        nrm = [x / length for x in nrm]
        centre = [sum(p[i] for p in f) / 3 for i in range(3)]
        assert sum(nrm[i] * centre[i] for i in range(3)) > 0, "facet faces inwards"
        normals.append(nrm)
        for p in f:
            lines.append("v %.6f %.6f %.6f" % p)
    for nrm in normals:
        lines.append("vn %.6f %.6f %.6f" % tuple(nrm))
    for i in range(len(faces)):
        lines.append("f " + " ".join("%d//%d" % (3 * i + j + 1, i + 1) for j in range(3)))
    out = os.path.join(os.path.dirname(__file__), "..", "assets", "models", "gem.obj")
    with open(out, "w") as fh:
        fh.write("\n".join(lines) + "\n")
    print("wrote", os.path.normpath(out), len(faces), "triangles")


if __name__ == "__main__":
    main()
