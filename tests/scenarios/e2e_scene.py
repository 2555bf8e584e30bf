#!/usr/bin/env python3
"""Writes the parts of an acquisition scenario, placed on the table, as one OFF.

    e2e_scene.py OUT.off REGION BODY [BODY ...]

REGION is X0,Y0,X1,Y1: the search region, mm. Each BODY is

    MESH:SIZE:ROTATE:WHERE

  MESH    an OFF file (CGAL's development meshes), or a primitive written by
          this script: torus:R,r (lying), box:X,Y,Z, cylinder:R,H
  SIZE    the largest bounding-box extent after scaling, mm (0: keep the size)
  ROTATE  degrees about z (a part turned on the table); AXIS DEG+Z turns about
          AXIS (x or y) first, then about z: x90+37 stands a lying part up
  WHERE   centre | corner | edge | X,Y | random  where its bounding-box centre
          goes in the region: centred, 10 mm from the region's lower-left
          corner, 10 mm from its left edge halfway up, at X,Y, or anywhere
          inside it (drawn from the seed in $LAMINA_E2E_SEED)

Every body stands on the table (its lowest point at z = 0) and must lie
inside the region; bodies must not overlap (their boxes, 2 mm apart at
least). Prints one JSON line: the scene's bounding box, its bottom centre
(the --place that keeps these coordinates) and each body's box.
"""
import json
import math
import os
import random
import sys


def read_off(path):
    tokens = []
    with open(path) as f:
        for line in f:
            tokens += line.split('#', 1)[0].split()
    if not tokens or not tokens[0].endswith('OFF'):
        sys.exit(f'e2e_scene.py: {path}: not an OFF file')
    i = 1
    nv, nf = int(tokens[i]), int(tokens[i + 1])
    i += 3
    vertices = []
    for _ in range(nv):
        vertices.append([float(tokens[i]), float(tokens[i + 1]), float(tokens[i + 2])])
        i += 3
    faces = []
    for _ in range(nf):
        n = int(tokens[i])
        faces.append([int(t) for t in tokens[i + 1:i + 1 + n]])
        i += 1 + n
    return vertices, faces


def torus(major, minor, segments=96, rings=48):
    vertices, faces = [], []
    for a in range(segments):
        u = 2 * math.pi * a / segments
        for b in range(rings):
            v = 2 * math.pi * b / rings
            rho = major + minor * math.cos(v)
            vertices.append([rho * math.cos(u), rho * math.sin(u), minor * math.sin(v)])
    for a in range(segments):
        for b in range(rings):
            p = a * rings + b
            q = ((a + 1) % segments) * rings + b
            r = ((a + 1) % segments) * rings + (b + 1) % rings
            s = a * rings + (b + 1) % rings
            faces += [[p, q, r], [p, r, s]]
    return vertices, faces


def box(x, y, z):
    vertices = [[sx * x / 2, sy * y / 2, sz * z / 2] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    # index = 4 * ix + 2 * iy + iz; outward counter-clockwise quads, split.
    quads = [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]]
    faces = []
    for a, b, c, d in quads:
        faces += [[a, b, c], [a, c, d]]
    return vertices, faces


def cylinder(radius, height, segments=128):
    vertices = [[0, 0, 0], [0, 0, height]]
    for k in range(segments):
        t = 2 * math.pi * k / segments
        vertices += [[radius * math.cos(t), radius * math.sin(t), 0], [radius * math.cos(t), radius * math.sin(t), height]]
    faces = []
    for k in range(segments):
        a, b = 2 + 2 * k, 2 + 2 * ((k + 1) % segments)
        faces += [[0, b, a], [1, a + 1, b + 1], [a, b, b + 1], [a, b + 1, a + 1]]
    return vertices, faces


def load(spec):
    head, _, rest = spec.partition(':')
    if head == 'torus' and rest:
        return torus(*[float(v) for v in rest.split(',')])
    if head == 'box' and rest:
        return box(*[float(v) for v in rest.split(',')])
    if head == 'cylinder' and rest:
        return cylinder(*[float(v) for v in rest.split(',')])
    return read_off(spec)


def bounds(vertices):
    return ([min(v[k] for v in vertices) for k in range(3)], [max(v[k] for v in vertices) for k in range(3)])


def rotate(vertices, axis, degrees):
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    out = []
    for x, y, z in vertices:
        if axis == 'z':
            out.append([c * x - s * y, s * x + c * y, z])
        elif axis == 'x':
            out.append([x, c * y - s * z, s * y + c * z])
        else:
            out.append([c * x + s * z, y, -s * x + c * z])
    return out


def main(argv):
    if len(argv) < 4:
        sys.exit(__doc__)
    out, region = argv[1], [float(v) for v in argv[2].split(',')]
    rng = random.Random(int(os.environ.get('LAMINA_E2E_SEED', '1')))
    all_vertices, all_faces, boxes = [], [], []
    for body in argv[3:]:
        fields = body.rsplit(':', 3)
        if len(fields) != 4:
            sys.exit(f'e2e_scene.py: bad body {body!r} (want MESH:SIZE:ROTATE:WHERE)')
        mesh, size, rotation, where = fields
        vertices, faces = load(mesh)
        lo, hi = bounds(vertices)
        scale = float(size) / max(h - l for l, h in zip(lo, hi)) if float(size) > 0 else 1.0
        centre = [(l + h) / 2 for l, h in zip(lo, hi)]
        vertices = [[(v[k] - centre[k]) * scale for k in range(3)] for v in vertices]
        about_z = rotation
        if '+' in rotation:  # e.g. x90+37: about x first, then about z
            first, about_z = rotation.split('+', 1)
            vertices = rotate(vertices, first[0], float(first[1:]))
        vertices = rotate(vertices, 'z', float(about_z))
        lo, hi = bounds(vertices)
        half = [(h - l) / 2 for l, h in zip(lo, hi)]
        x0, y0, x1, y1 = region
        if where == 'centre':
            at = [(x0 + x1) / 2, (y0 + y1) / 2]
        elif where == 'corner':
            at = [x0 + 10 + half[0], y0 + 10 + half[1]]
        elif where == 'edge':
            at = [x0 + 10 + half[0], (y0 + y1) / 2]
        elif where == 'random':
            at = [rng.uniform(x0 + half[0] + 1, x1 - half[0] - 1), rng.uniform(y0 + half[1] + 1, y1 - half[1] - 1)]
        else:
            at = [float(v) for v in where.split(',')]
        shift = [at[0] - (lo[0] + hi[0]) / 2, at[1] - (lo[1] + hi[1]) / 2, -lo[2]]
        vertices = [[v[k] + shift[k] for k in range(3)] for v in vertices]
        lo, hi = bounds(vertices)
        if lo[0] < x0 or lo[1] < y0 or hi[0] > x1 or hi[1] > y1:
            sys.exit(f'e2e_scene.py: {body}: the part ({lo[0]:.1f}..{hi[0]:.1f}, {lo[1]:.1f}..{hi[1]:.1f}) '
                     f'does not fit the region {region}')
        for other_lo, other_hi in boxes:
            if all(lo[k] < other_hi[k] + 2 and other_lo[k] < hi[k] + 2 for k in range(2)):
                sys.exit(f'e2e_scene.py: {body}: overlaps another body')
        boxes.append((lo, hi))
        base = len(all_vertices)
        all_vertices += vertices
        all_faces += [[base + i for i in f] for f in faces]
    lo, hi = bounds(all_vertices)
    with open(out, 'w') as f:
        f.write(f'OFF\n{len(all_vertices)} {len(all_faces)} 0\n')
        for v in all_vertices:
            f.write('%.9g %.9g %.9g\n' % tuple(v))
        for face in all_faces:
            f.write(f'{len(face)} ' + ' '.join(map(str, face)) + '\n')
    print(json.dumps({'bbox_min': lo, 'bbox_max': hi, 'place': [(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]],
                      'bodies': [{'bbox_min': b[0], 'bbox_max': b[1]} for b in boxes]}))


if __name__ == '__main__':
    main(sys.argv)
