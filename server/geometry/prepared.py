"""A loaded mesh kept as arrays (``.mesh.npz``): what an upload worker writes once and the renderer reads.

Loading a file (parse, repair, paint choice, framing with the upload's options) is done once, in
the upload worker; the render process then reads the result in a fraction of a second instead of
parsing the file again, and the options chosen in the upload form (units, axes, paint materials)
live in the arrays themselves. ``numpy.load`` runs with ``allow_pickle=False``: nothing in the
file is executed.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import BinaryIO

import numpy as np

from server.geometry.mesh import Mesh, MeshError, make_mesh

SUFFIX = ".mesh.npz"
#: Bumped when the arrays or their meaning change; an older file is refused and re-uploaded.
VERSION = 1


def save_prepared(mesh: Mesh, path: Path | BinaryIO) -> None:
    """Write ``mesh`` to ``path`` (a path, or a binary file open for writing)."""
    meta = {"version": VERSION, "name": mesh.name, "repairs": list(mesh.repairs), "parts": mesh.parts,
            "paint_rule": mesh.paint_rule, "framing": mesh.framing}
    arrays = dict(positions=mesh.positions, normals=mesh.normals, indices=mesh.indices, painted=mesh.painted,
                  base_colour=mesh.base_colour, meta=np.frombuffer(json.dumps(meta).encode(), np.uint8))
    if mesh.uvs is not None:
        arrays["uvs"] = mesh.uvs
    if mesh.transmission is not None and mesh.transmission.any():
        arrays["transmission"] = mesh.transmission
    if not isinstance(path, (str, Path)):
        np.savez(path, **arrays)
        return
    with open(path, "wb") as handle:
        np.savez(handle, **arrays)


def load_prepared(path: str | Path) -> Mesh:
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            meta = json.loads(bytes(data["meta"]).decode())
            if meta.get("version") != VERSION:
                raise MeshError(path, f"prepared mesh version {meta.get('version')}, this server reads {VERSION}; upload the file again")
            return make_mesh(
                meta["name"], data["positions"], data["normals"], data["indices"], painted=data["painted"],
                base_colour=data["base_colour"], uvs=data["uvs"] if "uvs" in data else None,
                repairs=tuple(meta["repairs"]), parts={k: tuple(v) for k, v in meta["parts"].items()},
                paint_rule=meta["paint_rule"], framing=meta["framing"],
                transmission=data["transmission"] if "transmission" in data else 0.0,
            )
    except (OSError, ValueError, KeyError) as exc:
        raise MeshError(path, f"prepared mesh cannot be read: {exc}") from None
