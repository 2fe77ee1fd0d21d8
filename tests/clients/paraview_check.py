"""ParaView (pvpython paraview_check.py OUT_DIR): reads a particle PLY and a surface PLY and
checks their point counts against the files."""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from plyinfo import ply_info  # noqa: E402
from paraview.simple import PLYReader  # noqa: E402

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
print("paraview: ok")
