"""Open a quadvis output in ParaView, colour it by an array, save a screenshot.

Run with ParaView's own Python (pvbatch or pvpython), under xvfb-run when there is no display:

    xvfb-run -a pvbatch tools/paraview/show.py OUT.vtp --array AmbientOcclusion -o shot.png

(OUT.pvtp, the pieces of a distributed run, opens as one dataset the same way.) On Debian 12 with libvtk9-dev installed, ParaView's Python modules come from python3-paraview
unpacked beside it (tools/install_deps.sh puts them in /opt/quadvis/python3-paraview):

    PYTHONPATH=/opt/quadvis/python3-paraview/usr/lib/python3/dist-packages \\
        xvfb-run -a pvbatch tools/paraview/show.py OUT.vtp --array AmbientOcclusion -o shot.png

What it does: reads the file with ParaView's reader, lists every point and cell array with its
type, component count and range (as ParaView sees them) on stdout, and with --json into a file;
colours the data by --array (a point array, else a cell array of that name), with a colour bar
unless --bare; frames it from a three-quarter view and saves the screenshot.

Exit status: 0 done, 2 bad usage (missing file, unknown array: the message names them),
1 ParaView failed.
"""

import argparse
import json
import math
import os
import sys

# VTK data type names as quadvis's types (SPEC.md: AmbientOcclusion is float32, Visible uint8, ...).
_TYPE_NAMES = {
    "float": "float32",
    "double": "float64",
    "int": "int32",
    "unsigned char": "uint8",
    "char": "int8",
    "signed char": "int8",
    "short": "int16",
    "unsigned short": "uint16",
    "unsigned int": "uint32",
    "long long": "int64",
    "unsigned long long": "uint64",
    "long": "int64",
    "unsigned long": "uint64",
    "vtkIdType": "int64",
}


def fail(message, status=2):
    print("show.py: error: " + message, file=sys.stderr)
    sys.exit(status)


def describe(arrays):
    """type, components, tuples and per-component range of every numeric array of a vtkFieldData."""
    out = {}
    for i in range(arrays.GetNumberOfArrays()):
        a = arrays.GetArray(i)
        if a is None:  # string arrays
            continue
        comps = a.GetNumberOfComponents()
        ranges = []
        for c in range(comps):
            lo, hi = a.GetRange(c)
            ranges.append([lo, hi])
        out[a.GetName()] = {
            "type": _TYPE_NAMES.get(a.GetDataTypeAsString(), a.GetDataTypeAsString()),
            "components": comps,
            "tuples": a.GetNumberOfTuples(),
            "range": ranges[0] if comps == 1 else ranges,
        }
    return out


def main():
    parser = argparse.ArgumentParser(description="Open a quadvis .vtp in ParaView, colour it by an array, save a screenshot.")
    parser.add_argument("file", help="a .vtp written by quadvis (ao, los, visibility)")
    parser.add_argument("--array", help="colour by this point (or cell) array; default: the first point array, else the first cell array")
    parser.add_argument("-o", "--output", help="screenshot .png (default: none)")
    parser.add_argument("--size", default="800x600", help="screenshot size WxH (default 800x600)")
    parser.add_argument("--json", help="also write what ParaView read (counts, arrays with type, components, range) to this file")
    parser.add_argument("--bare", action="store_true", help="the data only: no colour bar, no orientation axes")
    parser.add_argument("--background", default="1,1,1", help="background colour r,g,b in [0,1] (default white)")
    args = parser.parse_args()

    if not os.path.isfile(args.file):
        fail(args.file + ": no such file")
    try:
        width, height = (int(v) for v in args.size.lower().split("x"))
        if width < 16 or height < 16 or width > 8192 or height > 8192:
            raise ValueError
    except ValueError:
        fail("--size must be WxH with sides of 16 to 8192 pixels, got '%s'" % args.size)
    try:
        background = [float(v) for v in args.background.split(",")]
        if len(background) != 3 or not all(0 <= v <= 1 for v in background):
            raise ValueError
    except ValueError:
        fail("--background must be r,g,b in [0,1], got '%s'" % args.background)

    from paraview import servermanager
    from paraview import simple

    # .pvtp: the index of a distributed run's pieces, read as one dataset.
    if args.file.endswith(".pvtp"):
        reader = simple.OpenDataFile(os.path.abspath(args.file))
    else:
        reader = simple.XMLPolyDataReader(FileName=[os.path.abspath(args.file)])
    reader.UpdatePipeline()
    data = servermanager.Fetch(reader)
    if data is None or data.GetNumberOfPoints() == 0:
        fail(args.file + ": ParaView read no points", 1)
    summary = {
        "file": args.file,
        "points": data.GetNumberOfPoints(),
        "cells": data.GetNumberOfCells(),
        "polys": data.GetNumberOfPolys(),
        "lines": data.GetNumberOfLines(),
        "verts": data.GetNumberOfVerts(),
        "point_data": describe(data.GetPointData()),
        "cell_data": describe(data.GetCellData()),
        "field_data": sorted(data.GetFieldData().GetAbstractArray(i).GetName() for i in range(data.GetFieldData().GetNumberOfArrays())),
    }

    name = args.array
    if name is None:
        name = next(iter(summary["point_data"]), None) or next(iter(summary["cell_data"]), None)
    association = None
    if name is not None:
        if name in summary["point_data"]:
            association = "POINTS"
        elif name in summary["cell_data"]:
            association = "CELLS"
        else:
            known = list(summary["point_data"]) + list(summary["cell_data"])
            fail("%s: has no array '%s' (its arrays: %s)" % (args.file, name, ", ".join(known) or "none"))
    summary["coloured_by"] = [association, name] if name else None

    for kind in ("point_data", "cell_data"):
        for key, info in summary[kind].items():
            print("%-10s %-20s %-8s x%d  %d tuples  range %s" % (kind, key, info["type"], info["components"], info["tuples"], info["range"]))

    if args.output:
        view = simple.CreateView("RenderView")
        view.ViewSize = [width, height]
        if hasattr(view, "UseColorPaletteForBackground"):
            view.UseColorPaletteForBackground = 0
        view.Background = background
        view.OrientationAxesVisibility = 0 if args.bare else 1
        display = simple.Show(reader, view)
        display.SetRepresentationType("Surface")
        if summary["lines"] and not summary["polys"]:
            display.LineWidth = 3.0
        if summary["verts"] and not summary["polys"]:
            display.PointSize = 6.0
        if name:
            simple.ColorBy(display, (association, name))
            display.RescaleTransferFunctionToDataRange(True, False)
            display.SetScalarBarVisibility(view, not args.bare)
        # A three-quarter view of the bounds, whatever the file's up axis: from the front-right, above.
        bounds = data.GetBounds()
        centre = [(bounds[0] + bounds[1]) / 2, (bounds[2] + bounds[3]) / 2, (bounds[4] + bounds[5]) / 2]
        extent = [bounds[1] - bounds[0], bounds[3] - bounds[2], bounds[5] - bounds[4]]
        up = [0.0, 0.0, 1.0] if extent[2] <= max(extent[0], extent[1]) else [0.0, 1.0, 0.0]
        direction = [math.cos(math.radians(25)) * math.sin(math.radians(35)), -math.cos(math.radians(25)) * math.cos(math.radians(35)), math.sin(math.radians(25))]
        if up[1] == 1.0:
            direction = [direction[0], direction[2], -direction[1]]
        view.CameraFocalPoint = centre
        view.CameraPosition = [centre[i] + direction[i] for i in range(3)]
        view.CameraViewUp = up
        view.ResetCamera()
        simple.Render(view)
        simple.SaveScreenshot(args.output, view, ImageResolution=[width, height])
        if not os.path.isfile(args.output):
            fail(args.output + ": ParaView wrote no screenshot", 1)
        summary["screenshot"] = args.output
        summary["background"] = background

    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=2)


if __name__ == "__main__":
    main()
