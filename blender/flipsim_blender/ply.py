"""A small binary PLY reader (numpy only) for flipsim's particle and surface frames.

Blender's own PLY importer goes through the operator system (selection, a new object per
call) and is too slow to run on every frame change; this reads straight into arrays that
`foreach_set` takes.
"""
import numpy as np

_TYPES = {
    "char": "i1", "int8": "i1", "uchar": "u1", "uint8": "u1",
    "short": "i2", "int16": "i2", "ushort": "u2", "uint16": "u2",
    "int": "i4", "int32": "i4", "uint": "u4", "uint32": "u4",
    "float": "f4", "float32": "f4", "double": "f8", "float64": "f8",
}


class PlyError(ValueError):
    pass


def read_ply(path):
    """Returns {element name: numpy structured array}. A `face` element with a list property
    is returned as an (N, 3) int32 array of triangles under the key `face`."""
    with open(path, "rb") as f:
        data = f.read()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply") or end < 0:
        raise PlyError("%s: not a PLY file" % path)
    header = data[:end].decode("ascii", "replace").splitlines()
    offset = end + len(b"end_header\n")

    elements = []  # [name, count, [(prop name, dtype) or (name, ("list", count dtype, item dtype))]]
    for line in header[1:]:
        words = line.split()
        if not words or words[0] in ("comment", "obj_info"):
            continue
        if words[0] == "format":
            if words[1] != "binary_little_endian":
                raise PlyError("%s: format %s, expected binary_little_endian" % (path, words[1]))
        elif words[0] == "element":
            elements.append([words[1], int(words[2]), []])
        elif words[0] == "property":
            if words[1] == "list":
                elements[-1][2].append((words[4], ("list", _TYPES[words[2]], _TYPES[words[3]])))
            else:
                elements[-1][2].append((words[2], _TYPES[words[1]]))

    result = {}
    for name, count, props in elements:
        lists = [p for p in props if isinstance(p[1], tuple)]
        if not lists:
            dtype = np.dtype([(p, "<" + t) for p, t in props])
            size = dtype.itemsize * count
            if offset + size > len(data):
                raise PlyError("%s: truncated %s data" % (path, name))
            result[name] = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
            offset += size
        elif len(props) == 1:
            # flipsim writes triangles only: read them as fixed-size records and check the counts.
            _, (_, count_t, item_t) = props[0]
            dtype = np.dtype([("n", "<" + count_t), ("v", "<" + item_t, (3,))])
            size = dtype.itemsize * count
            if offset + size > len(data):
                raise PlyError("%s: truncated %s data" % (path, name))
            rec = np.frombuffer(data, dtype=dtype, count=count, offset=offset)
            if count and not np.all(rec["n"] == 3):
                raise PlyError("%s: only triangle faces are supported" % path)
            result[name] = rec["v"].astype(np.int32)
            offset += size
        else:
            raise PlyError("%s: element %s mixes list and scalar properties" % (path, name))
    return result
