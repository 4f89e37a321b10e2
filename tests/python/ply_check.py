"""Read a PLY file with plyfile and print, as JSON, what the Rust test compares with the
episode: the vertex count, each property's name and numpy dtype, the comments, and the values
of every property at the vertex indices given. Usage: ply_check.py FILE INDEX..."""

import json
import sys

from plyfile import PlyData


def main():
    path, indices = sys.argv[1], [int(i) for i in sys.argv[2:]]
    ply = PlyData.read(path)
    vertex = ply["vertex"]
    data = vertex.data
    out = {
        "format": ply.text and "ascii" or ply.byte_order,
        "count": len(data),
        "properties": [[p.name, str(data.dtype[p.name])] for p in vertex.properties],
        "comments": list(ply.comments),
        "rows": {
            str(i): {p.name: data[p.name][i].item() for p in vertex.properties}
            for i in indices
        },
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()
