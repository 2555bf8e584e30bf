#!/usr/bin/python3
"""lamina-reconstruct beside VTK's vtkVoxelContoursToSurfaceFilter on the same contours.

    tests/tools/vtk_compare.py BUILD_DIR [--meshes NAME,...] [--levels 60,120] [--runs 5]
                               [--voxel SPACINGS,...] [--min-points N] [--max-points N]
                               [--reconstruct PATH] [--hausdorff]

For each mesh (CGAL's data in BUILD_DIR/cgal-data/data/meshes, scaled to 100 mm
as in the tests) and level count: lamina-slice writes the exact sections at
generic levels; lamina-reconstruct turns that file into a PLY with its report
(the whole process: start, read, build, check, write), then the same contours
go to VTK 9.1's filter, whose Update() alone is timed. Both are CPU times (the
process's, and this one's during Update()): on a shared machine wall time is
mostly waiting. The ratio is VTK's time over lamina-reconstruct's. Each figure
is the median of --runs, taken alternately in one run.

VTK's filter wants every contour point on an integer grid in x and y (its
voxels) and the levels at consecutive integers z: the levels become z = index
(they are evenly spaced, to h/1000), and x, y are divided by the voxel size,
--voxel level spacings (default 1, 0.5, 0.4 and 0.25: the voxel edge one
spacing, half, 0.4 and a quarter). Its output is scaled back to mm (SetSpacing). The
triangle counts are printed beside the times: a finer voxel costs VTK more time
and gives more triangles. At 1 spacing VTK makes 4.5 to 7.3 times Lamina's
triangles on the development meshes (femur: 0.6 times), which matches issue
20's comparison ("about a sixth of its triangles"); at 0.4 spacings it makes
11 to 27 times as many. Report every column, not the kindest.

With --hausdorff, each case also gets the symmetric Hausdorff distance of
lamina-reconstruct's PLY and of VTK's output (its z put back at the levels'
heights) to the original mesh as lamina-slice scaled it, in % of the
original's bounding-box diagonal. Both are measured alike with VTK's
vtkHausdorffDistancePointSetFilter, point to cell: every vertex of each mesh
to the other's surface. That is a lower bound of the true distance (a dense
sampling can only find more), the same bound for both.

Prints one line per case and a summary; exit status 0 (the caller judges).
Debian's python3-vtk9 (scripts/install-deps) runs under /usr/bin/python3.
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

import vtk  # noqa: E402  (python3-vtk9)


def read_contours(path):
    """Levels of a contour file (DESIGN.md 4.2) as [(z, [[(x, y), ...], ...]), ...], by increasing z."""
    levels = []
    current = None
    remaining = 0
    with open(path) as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith('#') or line.startswith('lamina-contours'):
                continue
            word = line.split()
            if remaining > 0:
                current[1][-1].append((float(word[0]), float(word[1])))
                remaining -= 1
            elif word[0] == 'level':
                current = (float(word[1]), [])
                levels.append(current)
            elif word[0] == 'contour':
                remaining = int(word[1])
                current[1].append([])
    levels.sort(key=lambda level: level[0])
    return levels


def vtk_input(levels, voxel_mm):
    """The contours as polys on the filter's grid: x, y in voxels, z = level index."""
    points = vtk.vtkPoints()
    polys = vtk.vtkCellArray()
    for k, (_, contours) in enumerate(levels):
        for contour in contours:
            polys.InsertNextCell(len(contour))
            for x, y in contour:
                polys.InsertCellPoint(points.InsertNextPoint(x / voxel_mm, y / voxel_mm, float(k)))
    data = vtk.vtkPolyData()
    data.SetPoints(points)
    data.SetPolys(polys)
    return data


def time_vtk(data):
    """(CPU s, wall s, triangles, output) of one Update() of a fresh filter.

    The spacing stays 1: the filter puts its output at its grid's origin plus
    index times the spacing, the origin half a voxel below the input's least
    x and y, so any other spacing shifts it by that origin times (spacing - 1).
    The output is in voxels and level indices; to_mm() scales it back."""
    f = vtk.vtkVoxelContoursToSurfaceFilter()
    f.SetInputData(data)
    f.SetSpacing(1, 1, 1)
    cpu, wall = time.process_time(), time.perf_counter()
    f.Update()
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    return cpu, wall, f.GetOutput().GetNumberOfPolys(), f.GetOutput()


def to_mm(mesh, voxel_mm, spacing_mm, z0_mm):
    """VTK's output (voxels, level indices) in mm."""
    t = vtk.vtkTransform()
    t.Translate(0, 0, z0_mm)
    t.Scale(voxel_mm, voxel_mm, spacing_mm)
    f = vtk.vtkTransformPolyDataFilter()
    f.SetInputData(mesh)
    f.SetTransform(t)
    f.Update()
    return f.GetOutput()


def read_off_scaled(path, size_mm=100.0):
    """An OFF mesh scaled about the origin to a largest extent of size_mm, as lamina-slice scales it."""
    with open(path) as f:
        words = [w for line in f for w in line.split('#')[0].split()]
    if words[0] != 'OFF':
        raise ValueError(f'{path}: not an OFF file')
    nv, nf, i = int(words[1]), int(words[2]), 4
    xyz = [tuple(float(w) for w in words[i + 3 * k:i + 3 * k + 3]) for k in range(nv)]
    i += 3 * nv
    scale = size_mm / max(max(p[a] for p in xyz) - min(p[a] for p in xyz) for a in range(3))
    points = vtk.vtkPoints()
    for p in xyz:
        points.InsertNextPoint(p[0] * scale, p[1] * scale, p[2] * scale)
    polys = vtk.vtkCellArray()
    for _ in range(nf):
        n = int(words[i])
        polys.InsertNextCell(n)
        for j in range(n):
            polys.InsertCellPoint(int(words[i + 1 + j]))
        i += 1 + n
    mesh = vtk.vtkPolyData()
    mesh.SetPoints(points)
    mesh.SetPolys(polys)
    return mesh


def hausdorff_mm(a, b):
    """Symmetric Hausdorff distance, every vertex of each to the other's surface."""
    h = vtk.vtkHausdorffDistancePointSetFilter()
    h.SetInputData(0, a)
    h.SetInputData(1, b)
    h.SetTargetDistanceMethodToPointToCell()
    h.Update()
    return h.GetOutput(0).GetFieldData().GetArray('HausdorffDistance').GetValue(0)


def diagonal(mesh):
    b = mesh.GetBounds()
    return sum((b[2 * a + 1] - b[2 * a]) ** 2 for a in range(3)) ** 0.5


def time_lamina(reconstruct, contours, out_dir):
    """(total ms from the report, child CPU s, triangles) of one lamina-reconstruct run."""
    ply = os.path.join(out_dir, 'skin.ply')
    report = os.path.join(out_dir, 'report.json')
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([reconstruct, contours, ply, '--report', report], check=True, stdout=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    with open(report) as f:
        r = json.load(f)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    topology = r['topology']
    return r['timings_ms']['total'], cpu, r['triangles'], topology


def main():
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('build_dir')
    parser.add_argument('--meshes', default='sphere966,handle,rotor_small,knot1,femur,elephant,couplingdown')
    parser.add_argument('--levels', default='60,120')
    parser.add_argument('--runs', type=int, default=5)
    parser.add_argument('--voxel', default='1,0.5,0.4,0.25', help='voxel edge, in level spacings')
    parser.add_argument('--reconstruct', help='lamina-reconstruct to time (default: the one in BUILD_DIR)')
    parser.add_argument('--min-points', type=int, default=10000)
    parser.add_argument('--max-points', type=int, default=70000)
    parser.add_argument('--hausdorff', action='store_true', help='also each mesh\'s Hausdorff distance to the original')
    args = parser.parse_args()
    build = os.path.abspath(args.build_dir)
    slicer = os.path.join(build, 'tests', 'tools', 'lamina-slice')
    reconstruct = args.reconstruct or os.path.join(build, 'reconstruct', 'lamina-reconstruct')
    meshes = os.path.join(build, 'cgal-data', 'data', 'meshes')
    voxels = [float(v) for v in args.voxel.split(',')]
    print(f'load {os.getloadavg()[0]:.1f}; VTK {vtk.vtkVersion.GetVTKVersion()}; medians of {args.runs} runs')
    print(f'{"mesh":<14} {"levels":>6} {"points":>7} | {"wall ms":>9} {"cpu ms":>7} {"tris":>7} |'
          + ''.join(f' {"vtk@" + str(v) + "h ms":>13} {"tris":>8} {"ratio":>6} |' for v in voxels))
    ratios = {v: [] for v in voxels}
    distances = {'lamina': [], **{v: [] for v in voxels}}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.meshes.split(','):
            for levels in [int(n) for n in args.levels.split(',')]:
                contours = os.path.join(tmp, f'{name}_{levels}.contours')
                subprocess.run([slicer, os.path.join(meshes, name + '.off'), str(levels), contours], check=True,
                               stdout=subprocess.DEVNULL)
                data_levels = read_contours(contours)
                points = sum(len(c) for _, cs in data_levels for c in cs)
                if not args.min_points <= points <= args.max_points:
                    continue
                spacing = (data_levels[-1][0] - data_levels[0][0]) / (len(data_levels) - 1)
                inputs = {v: vtk_input(data_levels, v * spacing) for v in voxels}
                lamina_ms, lamina_cpu, vtk_cpu, vtk_tris, vtk_out = [], [], {v: [] for v in voxels}, {}, {}
                topology = None
                for _ in range(args.runs):  # alternately: both see the same load
                    total, cpu, tris, topology = time_lamina(reconstruct, contours, tmp)
                    lamina_ms.append(total)
                    lamina_cpu.append(cpu * 1000)
                    for v in voxels:
                        c, _, t, vtk_out[v] = time_vtk(inputs[v])
                        vtk_cpu[v].append(c * 1000)
                        vtk_tris[v] = t
                lamina = statistics.median(lamina_cpu)
                line = (f'{name:<14} {levels:>6} {points:>7} | {statistics.median(lamina_ms):>9.1f} {lamina:>7.1f} '
                        f'{tris:>7} |')
                for v in voxels:
                    vtk_ms = statistics.median(vtk_cpu[v])
                    ratios[v].append(vtk_ms / lamina)
                    line += f' {vtk_ms:>13.1f} {vtk_tris[v]:>8} {vtk_ms / lamina:>6.2f} |'
                if args.hausdorff:
                    original = read_off_scaled(os.path.join(meshes, name + '.off'))
                    diag = diagonal(original) / 100  # one percent
                    ply = vtk.vtkPLYReader()
                    ply.SetFileName(os.path.join(tmp, 'skin.ply'))
                    ply.Update()
                    h = hausdorff_mm(original, ply.GetOutput()) / diag
                    distances['lamina'].append(h)
                    line += f' H% lamina {h:.2f}, vtk'
                    for v in voxels:
                        h = hausdorff_mm(original, to_mm(vtk_out[v], v * spacing, spacing, data_levels[0][0])) / diag
                        distances[v].append(h)
                        line += f' @{v}h {h:.2f}'
                    line += ' |'
                line += (f' genus {topology["genus"]}, {topology["components"]} part(s), '
                         f'{topology["self_intersections"]} self-intersections')
                print(line, flush=True)
    for v in voxels:
        if ratios[v]:
            print(f'voxel {v} spacings: VTK filter time / lamina whole run: min {min(ratios[v]):.2f}, '
                  f'median {statistics.median(ratios[v]):.2f}, max {max(ratios[v]):.2f} over {len(ratios[v])} cases')
    for key, values in distances.items():
        if values:
            label = 'lamina' if key == 'lamina' else f'vtk at voxel {key} spacings'
            print(f'Hausdorff, % of the bounding-box diagonal, {label}: median {statistics.median(values):.2f}, '
                  f'max {max(values):.2f} over {len(values)} cases')
    return 0


if __name__ == '__main__':
    sys.exit(main())
