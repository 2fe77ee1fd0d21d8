"""What a PLY file holds, read with the standard library only: the expected values the client
checks compare the programs' answers with."""
import struct

SIZES = {"char": 1, "uchar": 1, "short": 2, "ushort": 2, "int": 4, "uint": 4, "float": 4, "double": 8}


def ply_info(path):
    with open(path, "rb") as f:
        counts, props, sizes, current = {}, {}, {}, None
        while True:
            line = f.readline().decode("ascii").strip()
            if line == "end_header":
                break
            w = line.split()
            if w[0] == "element":
                current = w[1]
                counts[current] = int(w[2])
                props[current] = []
            elif w[0] == "property":
                props[current].append(w[-1])
                sizes.setdefault(current, []).append(SIZES[w[1]] if w[1] != "list" else 0)
        nv = counts["vertex"]
        stride = sum(sizes["vertex"])
        data = f.read(nv * stride)
    lo = [float("inf")] * 3
    hi = [float("-inf")] * 3
    for i in range(nv):
        xyz = struct.unpack_from("<3f", data, i * stride)
        for a in range(3):
            lo[a] = min(lo[a], xyz[a])
            hi[a] = max(hi[a], xyz[a])
    return {"vertices": nv, "faces": counts.get("face", 0), "props": props["vertex"], "min": lo, "max": hi}
