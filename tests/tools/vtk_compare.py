#!/usr/bin/python3
"""lamina-reconstruct beside VTK's vtkVoxelContoursToSurfaceFilter on the same contours.

    tests/tools/vtk_compare.py BUILD_DIR [--meshes NAME,...] [--levels 60,120] [--runs 5]
                               [--voxel SPACINGS,...] [--min-points N] [--max-points N]
                               [--reconstruct PATH]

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
and gives more triangles. At 0.4 spacings VTK makes about six times Lamina's
triangles, the setting of issue 20's comparison ("about a sixth of its
triangles").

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


def time_vtk(data, voxel_mm, spacing_mm):
    """(CPU s, wall s, triangles) of one Update() of a fresh filter."""
    f = vtk.vtkVoxelContoursToSurfaceFilter()
    f.SetInputData(data)
    f.SetSpacing(voxel_mm, voxel_mm, spacing_mm)
    cpu, wall = time.process_time(), time.perf_counter()
    f.Update()
    cpu, wall = time.process_time() - cpu, time.perf_counter() - wall
    return cpu, wall, f.GetOutput().GetNumberOfPolys()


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
                lamina_ms, lamina_cpu, vtk_cpu, vtk_tris = [], [], {v: [] for v in voxels}, {}
                topology = None
                for _ in range(args.runs):  # alternately: both see the same load
                    total, cpu, tris, topology = time_lamina(reconstruct, contours, tmp)
                    lamina_ms.append(total)
                    lamina_cpu.append(cpu * 1000)
                    for v in voxels:
                        c, _, t = time_vtk(inputs[v], v * spacing, spacing)
                        vtk_cpu[v].append(c * 1000)
                        vtk_tris[v] = t
                lamina = statistics.median(lamina_cpu)
                line = (f'{name:<14} {levels:>6} {points:>7} | {statistics.median(lamina_ms):>9.1f} {lamina:>7.1f} '
                        f'{tris:>7} |')
                for v in voxels:
                    vtk_ms = statistics.median(vtk_cpu[v])
                    ratios[v].append(vtk_ms / lamina)
                    line += f' {vtk_ms:>13.1f} {vtk_tris[v]:>8} {vtk_ms / lamina:>6.2f} |'
                line += (f' genus {topology["genus"]}, {topology["components"]} part(s), '
                         f'{topology["self_intersections"]} self-intersections')
                print(line, flush=True)
    for v in voxels:
        if ratios[v]:
            print(f'voxel {v} spacings: VTK filter time / lamina whole run: min {min(ratios[v]):.2f}, '
                  f'median {statistics.median(ratios[v]):.2f}, max {max(ratios[v]):.2f} over {len(ratios[v])} cases')
    return 0


if __name__ == '__main__':
    sys.exit(main())
