#!/usr/bin/python3
"""Writes the seed corpus of the fuzz targets into tests/fuzz/corpus/<target>/.

Small valid inputs of every variant each reader accepts (so libFuzzer starts from the grammar,
not from nothing), plus a few near misses. csv/obj/off/ply/stl need only Python; the .vtp seeds
need VTK's Python module (Debian: /usr/bin/python3 with python3-vtk9) and are skipped without
it; the .om seeds are written by OpenMesh's own writer (tests/fuzz/make_om_seeds.cpp, see README).
Run from anywhere: /usr/bin/python3 tests/fuzz/make_corpus.py
"""
import os
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
CORPUS = os.path.join(HERE, "corpus")

TETRA_V = [(0, 0, 0), (1, 0, 0), (0, 1, 0), (0, 0, 1)]
TETRA_F = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]


def put(target, name, data):
    folder = os.path.join(CORPUS, target)
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, name), "wb") as f:
        f.write(data.encode() if isinstance(data, str) else data)


def csv():
    # The first byte picks the column count: (byte % 8) + 1.
    three, six = b"\x02", b"\x05"
    put("csv", "points_header", three + b"x,y,z\n0,0,0\n1.5,-2e3,+4\n")
    put("csv", "points_ids_comments_crlf", three + b"# viewpoints\r\nid,x,y,z\r\n\r\n7,1,2,3\r\n-1, 4 ,\t5,6\r\n")
    put("csv", "points_no_header_id", three + b"0,1,2,3\n1,4,5,6\n")
    put("csv", "points_bom", three + b"\xef\xbb\xbfx,y,z\n1,2,3\n")
    put("csv", "pairs", six + b"x0,y0,z0,x1,y1,z1\n0,0,0,1,1,1\n.5,1e-30,3e38,-0,1E+2,7\n")
    put("csv", "pairs_bad_count", six + b"x0,y0,z0,x1,y1,z1\n0,0,0,1,1\n")
    put("csv", "pairs_nan", six + b"0,0,0,1,1,nan\n")
    put("csv", "one_column", b"\x00v\n1\n2\n3\n")
    put("csv", "eight_columns", b"\x07a,b,c,d,e,f,g,h\n1,2,3,4,5,6,7,8\n")


def obj():
    v = "".join("v %g %g %g\n" % p for p in TETRA_V)
    put("mesh_obj", "tetra.obj", v + "".join("f %d %d %d\n" % tuple(i + 1 for i in f) for f in TETRA_F))
    put("mesh_obj", "slashes_negative.obj",
        "# comment\n" + v + "vn 0 0 1\nvt 0 0\nvt 1 0\ng group\nusemtl m\ns 1\n"
        "f 1//1 3//1 2//1\nf 1/1/1 2/2/1 4/1/1\nf -4 -1 -2 -2\nf 2/1 3/2 4/1\n")
    put("mesh_obj", "quad_polygon_normals.obj",
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0.5 1.5 0\nvn 0 0 1\n"
        "f 1//1 2//1 3//1 4//1\nf 4//1 3//1 5//1\n")
    put("mesh_obj", "line_continuation.obj", v + "f 1 2 \\\n 3\nf 1 3 4\n")


def off():
    v = "".join("%g %g %g\n" % p for p in TETRA_V)
    f = "".join("3 %d %d %d\n" % t for t in TETRA_F)
    put("mesh_off", "tetra.off", "OFF\n4 4 6\n" + v + f)
    put("mesh_off", "noff.off", "NOFF\n4 4 0\n" + "".join("%g %g %g 0 0 1\n" % p for p in TETRA_V) + f)
    put("mesh_off", "coff.off", "COFF\n4 4 0\n" + "".join("%g %g %g 255 0 0 255\n" % p for p in TETRA_V)
        + "".join("3 %d %d %d 1 0 0\n" % t for t in TETRA_F))
    put("mesh_off", "quad.off", "OFF\n# a quad\n4 1 0\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n4 0 1 2 3\n")
    b = b"OFF BINARY\n" + struct.pack("<3i", 4, 4, 0)
    b += b"".join(struct.pack("<3f", *p) for p in TETRA_V)
    b += b"".join(struct.pack("<4i", 3, *t) for t in TETRA_F)
    put("mesh_off", "binary.off", b)


def ply():
    head = "ply\nformat %s 1.0\ncomment seed\nelement vertex 4\nproperty float x\nproperty float y\nproperty float z\n"
    put("mesh_ply", "ascii.ply", head % "ascii" + "element face 4\nproperty list uchar int vertex_indices\n"
        "property uchar red\nend_header\n" + "".join("%g %g %g\n" % p for p in TETRA_V)
        + "".join("3 %d %d %d 9\n" % t for t in TETRA_F))
    put("mesh_ply", "ascii_normals.ply", head % "ascii" + "property float nx\nproperty float ny\nproperty float nz\n"
        "element face 4\nproperty list uchar int vertex_index\nend_header\n"
        + "".join("%g %g %g 0 0 1\n" % p for p in TETRA_V) + "".join("3 %d %d %d\n" % t for t in TETRA_F))
    for order, fmt in (("<", "binary_little_endian"), (">", "binary_big_endian")):
        h = head % fmt + "element face 4\nproperty list uchar int vertex_indices\nend_header\n"
        b = h.encode() + b"".join(struct.pack(order + "3f", *p) for p in TETRA_V)
        b += b"".join(struct.pack(order + "B3i", 3, *t) for t in TETRA_F)
        put("mesh_ply", fmt + ".ply", b)
    h = ("ply\nformat binary_little_endian 1.0\nelement vertex 4\nproperty double x\nproperty double y\n"
         "property double z\nproperty uchar red\nelement face 4\nproperty list uint8 uint32 vertex_indices\n"
         "element edge 0\nproperty int vertex1\nend_header\n")
    b = h.encode() + b"".join(struct.pack("<3dB", *p, 7) for p in TETRA_V)
    b += b"".join(struct.pack("<B3I", 3, *t) for t in TETRA_F)
    put("mesh_ply", "doubles_extra.ply", b)


def stl():
    s = "solid seed\n"
    for t in TETRA_F:
        s += " facet normal 0 0 0\n  outer loop\n"
        for i in t:
            s += "   vertex %g %g %g\n" % TETRA_V[i]
        s += "  endloop\n endfacet\n"
    put("mesh_stl", "ascii.stl", s + "endsolid seed\n")
    b = b"solid but binary".ljust(80, b" ") + struct.pack("<I", len(TETRA_F))
    for t in TETRA_F:
        b += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *TETRA_V[i]) for i in t) + b"\0\0"
    put("mesh_stl", "binary.stl", b)


def vtp():
    try:
        import vtk
    except ImportError:
        print("no VTK Python module: .vtp seeds not written")
        return
    poly = vtk.vtkPolyData()
    points = vtk.vtkPoints()
    points.SetDataTypeToFloat()
    for p in TETRA_V:
        points.InsertNextPoint(*p)
    poly.SetPoints(points)
    cells = vtk.vtkCellArray()
    for t in TETRA_F:
        cells.InsertNextCell(3, t)
    poly.SetPolys(cells)
    lines = vtk.vtkCellArray()
    lines.InsertNextCell(2, (0, 3))
    poly.SetLines(lines)
    verts = vtk.vtkCellArray()
    verts.InsertNextCell(1, (1,))
    poly.SetVerts(verts)
    ao = vtk.vtkFloatArray()
    ao.SetName("AmbientOcclusion")
    for i in range(4):
        ao.InsertNextValue(i / 4)
    poly.GetPointData().AddArray(ao)
    n = vtk.vtkFloatArray()
    n.SetName("Normals")
    n.SetNumberOfComponents(3)
    for i in range(4):
        n.InsertNextTuple3(0, 0, 1)
    poly.GetPointData().SetNormals(n)
    vis = vtk.vtkUnsignedCharArray()
    vis.SetName("Visible")
    for i in range(6):
        vis.InsertNextValue(i % 2)
    poly.GetCellData().AddArray(vis)
    hit = vtk.vtkIntArray()
    hit.SetName("HitTriangle")
    for i in range(6):
        hit.InsertNextValue(i - 1)
    poly.GetCellData().AddArray(hit)
    s = vtk.vtkStringArray()
    s.SetName("quadvis_version")
    s.InsertNextValue("0.1.0")
    poly.GetFieldData().AddArray(s)
    d = vtk.vtkDoubleArray()
    d.SetName("samples")
    d.InsertNextValue(64)
    poly.GetFieldData().AddArray(d)
    folder = os.path.join(CORPUS, "vtp")
    os.makedirs(folder, exist_ok=True)

    def write(name, setup):
        w = vtk.vtkXMLPolyDataWriter()
        w.SetInputData(poly)
        w.SetFileName(os.path.join(folder, name))
        setup(w)
        w.Write()

    def appended_raw_zlib(w):  # what quadvis writes
        w.SetDataModeToAppended()
        w.EncodeAppendedDataOff()
        w.SetCompressorTypeToZLib()

    def appended_raw(w):
        w.SetDataModeToAppended()
        w.EncodeAppendedDataOff()
        w.SetCompressorTypeToNone()

    def appended_base64_uint64(w):
        w.SetDataModeToAppended()
        w.EncodeAppendedDataOn()
        w.SetHeaderTypeToUInt64()

    def inline_binary_lz4(w):
        w.SetDataModeToBinary()
        w.SetCompressorTypeToLZ4()

    def ascii(w):
        w.SetDataModeToAscii()

    for name, setup in (("appended_raw_zlib.vtp", appended_raw_zlib), ("appended_raw.vtp", appended_raw),
                        ("appended_base64_uint64.vtp", appended_base64_uint64),
                        ("inline_binary_lz4.vtp", inline_binary_lz4), ("ascii.vtp", ascii)):
        write(name, setup)


if __name__ == "__main__":
    csv()
    obj()
    off()
    ply()
    stl()
    vtp()
