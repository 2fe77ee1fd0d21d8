"""What a PLY file holds, read with the standard library only: the expected values the client
checks compare the programs' answers with."""
import struct


def ply_info(path):
    with open(path, "rb") as f:
        counts, props, current = {}, {}, None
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
        nv = counts["vertex"]
        stride = 4 * len(props["vertex"])
        data = f.read(nv * stride)
    lo = [float("inf")] * 3
    hi = [float("-inf")] * 3
    for i in range(nv):
        xyz = struct.unpack_from("<3f", data, i * stride)
        for a in range(3):
            lo[a] = min(lo[a], xyz[a])
            hi[a] = max(hi[a], xyz[a])
    return {"vertices": nv, "faces": counts.get("face", 0), "props": props["vertex"], "min": lo, "max": hi}
