"""ParaView (pvpython paraview_check.py OUT_DIR): reads a particle PLY and a surface PLY and
checks their point counts against the files; opens vtk/particles.pvd and vtk/surface.pvd as the
time series they are (one step a frame, at frame / fps) and checks that each step's velocity
array is the particle PLY's vx vy vz, point for point, and that the attributes came along."""
import os
import struct
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plyinfo import ply_info  # noqa: E402
from paraview import servermanager  # noqa: E402
from paraview.simple import PLYReader, PVDReader, UpdatePipeline  # noqa: E402
from vtk.util.numpy_support import vtk_to_numpy  # noqa: E402

out = sys.argv[1]
for rel in ("particles/frame_0001.ply", "surface/frame_0001.ply"):
    path = os.path.join(out, rel)
    r = PLYReader(FileNames=[path])
    r.UpdatePipeline()
    info = r.GetDataInformation()
    n, cells = info.GetNumberOfPoints(), info.GetNumberOfCells()
    expect = ply_info(path)
    print("paraview: %s: %d points, %d cells (file: %d vertices, %d faces)" % (rel, n, cells, expect["vertices"], expect["faces"]))
    assert n == expect["vertices"], rel
    if expect["faces"]:
        assert cells == expect["faces"], rel


def ply_velocities(path):
    """vx vy vz of a flipsim particle PLY (its header's float properties come first)."""
    data = open(path, "rb").read()
    head_end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:head_end].decode().splitlines()
    count = int([h for h in header if h.startswith("element vertex")][0].split()[2])
    props = [h.split() for h in header if h.startswith("property")]
    sizes = {"float": 4, "int": 4, "uint": 4, "uchar": 1}
    stride = sum(sizes[p[1]] for p in props)
    vel = []
    for i in range(count):
        row = data[head_end + i * stride: head_end + i * stride + 24]
        vel.append(struct.unpack("<6f", row)[3:])
    return vel


frames = 3  # frames 0, 1, 2
reader = PVDReader(FileName=os.path.join(out, "vtk", "particles.pvd"))
steps = list(reader.TimestepValues)
print("paraview: vtk/particles.pvd: %d time steps %s" % (len(steps), steps))
assert len(steps) == frames, steps
for k, t in enumerate(steps):
    assert abs(t - k / 30.0) < 1e-9, (k, t)
    UpdatePipeline(time=t, proxy=reader)
    data = servermanager.Fetch(reader)
    arrays = {data.GetPointData().GetArrayName(a) for a in range(data.GetPointData().GetNumberOfArrays())}
    assert {"velocity", "age", "source", "id", "color"} <= arrays, arrays
    vel = vtk_to_numpy(data.GetPointData().GetArray("velocity"))
    expect = ply_velocities(os.path.join(out, "particles", "frame_%04d.ply" % k))
    assert len(vel) == len(expect), (k, len(vel), len(expect))
    worst = max(abs(float(a) - b) for row, exp in zip(vel, expect) for a, b in zip(row, exp)) if expect else 0.0
    print("paraview: frame %d (t = %.4f s): %d particles, velocity = the PLY's vx vy vz to %.1g" % (k, t, len(vel), worst))
    assert worst == 0.0, worst
surface = PVDReader(FileName=os.path.join(out, "vtk", "surface.pvd"))
assert len(surface.TimestepValues) == frames, surface.TimestepValues
UpdatePipeline(time=surface.TimestepValues[-1], proxy=surface)
info = surface.GetDataInformation()
expect = ply_info(os.path.join(out, "surface", "frame_0002.ply"))
print("paraview: vtk/surface.pvd: %d steps; the last has %d points, %d cells (PLY: %d, %d)" %
      (len(surface.TimestepValues), info.GetNumberOfPoints(), info.GetNumberOfCells(), expect["vertices"], expect["faces"]))
assert info.GetNumberOfPoints() == expect["vertices"] and info.GetNumberOfCells() == expect["faces"]
print("paraview: ok")
