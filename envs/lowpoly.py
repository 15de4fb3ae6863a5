"""Low-polygon copies of the Panda's visual meshes, so a software (llvmpipe) render stays fast.

robosuite's Panda visual meshes hold about 135k triangles, more than the whole rest of the scene
and far more than 416 x 224 pixels can show; rendering them dominates a frame. ``decimate`` merges
vertices on a grid of ``cell`` metres (vertex clustering); at 8 mm a vertex moves by about a pixel
at the camera distances used here. The copies are written once into ``envs/assets/panda_lowpoly``
(shipped as package data) by::

    python -m h2r_bench.envs.lowpoly

Collision meshes are never touched: physics is the same with or without the copies.
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np

# Where the copies live and how the scene finds them: envs/scene.py (this builder sits above the scene it reads)
from h2r_bench.envs.scene import LOWPOLY_DIR as ASSET_DIR
from h2r_bench.envs.scene import lowpoly_path, panda_xml_root

CELL = 0.008


def read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (N, 3) float64, triangles (F, 3) int) of an OBJ (v/f lines) or binary STL file."""
    if path.suffix.lower() == ".stl":
        raw = path.read_bytes()
        (count,) = struct.unpack_from("<I", raw, 80)
        rec = np.frombuffer(raw, dtype=np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("a", "<u2")]), count=count, offset=84)
        verts = rec["v"].reshape(-1, 3).astype(np.float64)
        return verts, np.arange(len(verts)).reshape(-1, 3)
    verts, faces = [], []
    for line in path.read_text().splitlines():
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f "):
            idx = [int(tok.split("/")[0]) for tok in line.split()[1:]]
            idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
            faces.extend([idx[0], idx[k], idx[k + 1]] for k in range(1, len(idx) - 1))
    return np.asarray(verts, dtype=np.float64), np.asarray(faces, dtype=np.int64).reshape(-1, 3)


def decimate(verts: np.ndarray, faces: np.ndarray, cell: float = CELL) -> tuple[np.ndarray, np.ndarray]:
    """Vertex clustering: one vertex (the mean) per occupied grid cell; degenerate and repeated faces dropped."""
    keys = np.floor(verts / cell).astype(np.int64)
    _, cluster, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    cluster = cluster.reshape(-1)
    new_verts = np.zeros((len(counts), 3))
    np.add.at(new_verts, cluster, verts)
    new_verts /= counts[:, None]
    tri = cluster[faces]
    keep = (tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])
    tri = tri[keep]
    _, first = np.unique(np.sort(tri, axis=1), axis=0, return_index=True)
    tri = tri[np.sort(first)]
    used, tri = np.unique(tri, return_inverse=True)
    return new_verts[used], tri.reshape(-1, 3)


def write_obj(path: Path, verts: np.ndarray, faces: np.ndarray) -> None:
    lines = [f"v {x:.5f} {y:.5f} {z:.5f}" for x, y, z in verts]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in faces]
    path.write_text("\n".join(lines) + "\n")


def visual_mesh_files() -> dict[str, Path]:
    """Mesh name -> source file of every Panda / gripper mesh used only by visual geoms."""
    root = panda_xml_root()
    visual = {
        g.get("mesh")
        for g in root.iter("geom")
        if g.get("mesh") and g.get("contype") == "0" and g.get("conaffinity") == "0"
    }
    return {m.get("name"): Path(m.get("file")) for m in root.find("asset").iter("mesh") if m.get("name") in visual}


def build(cell: float = CELL) -> tuple[int, int]:
    """Write the low-poly copies; returns (triangles before, after)."""
    ASSET_DIR.mkdir(parents=True, exist_ok=True)
    before = after = 0
    for name, src in sorted(visual_mesh_files().items()):
        verts, faces = read_mesh(src)
        small_v, small_f = decimate(verts, faces, cell)
        if len(small_f) < 4:  # tiny part: keep as is
            small_v, small_f = decimate(verts, faces, cell / 8)
        write_obj(lowpoly_path(name), small_v, small_f)
        before, after = before + len(faces), after + len(small_f)
    return before, after


if __name__ == "__main__":
    b, a = build()
    print(f"Panda visual meshes: {b} -> {a} triangles in {ASSET_DIR}")
