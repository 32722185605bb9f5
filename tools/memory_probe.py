"""What the render process holds, step by step: ``PYTHONPATH=. python tools/memory_probe.py``.

Builds a :class:`server.render.renderer.Renderer` in this process (what the server's render
process does), runs the warm-up steps, then the frames of N sessions orbiting (interactive and
still frames at 1280 x 720 from N azimuths), then the idle release; after each phase it prints
the PSS broken down by mapping (server/bench/smaps.py) and a census of what Python holds: GL
objects by kind with their storage (on llvmpipe textures, render buffers and buffers are CPU
memory) and the NumPy arrays reachable from Python objects. Issue 16, item 6.
"""

from __future__ import annotations

import argparse
import ctypes
import gc
import json
import os
import sys
import time

import numpy as np

DTYPE_BYTES = {"f1": 1, "u1": 1, "i1": 1, "f2": 2, "u2": 2, "i2": 2, "f4": 4, "u4": 4, "i4": 4}


def gl_census() -> dict[str, dict]:
    """GL objects alive (by moderngl class): count and storage in MiB (mip chains counted 4/3)."""
    import moderngl

    from server.render.passes.resources import ENV_CUBE_FORMAT, ENV_CUBE_TEXEL_BYTES

    out: dict[str, dict] = {}
    for obj in gc.get_objects():
        kind = type(obj).__name__
        if not isinstance(obj, (moderngl.Texture, moderngl.TextureCube, moderngl.Renderbuffer, moderngl.Buffer,
                                moderngl.Texture3D, moderngl.TextureArray)):
            continue
        try:
            if isinstance(obj, moderngl.Buffer):
                nbytes = obj.size
            else:
                w, h = obj.size[:2]
                depth = obj.size[2] if len(obj.size) > 2 else 1
                comps = getattr(obj, "components", 1)
                per = DTYPE_BYTES.get(getattr(obj, "dtype", "f1"), 4)
                if getattr(obj, "depth", False):
                    per, comps = 4, 1
                nbytes = w * h * depth * comps * per * max(1, getattr(obj, "samples", 0) or 1)
                if isinstance(obj, moderngl.TextureCube):  # the environment's, in its storage format
                    nbytes = w * h * 6 * ENV_CUBE_TEXEL_BYTES[ENV_CUBE_FORMAT]
                if getattr(obj, "filter", (0,))[0] in (moderngl.LINEAR_MIPMAP_LINEAR, moderngl.NEAREST_MIPMAP_NEAREST,
                                                       moderngl.LINEAR_MIPMAP_NEAREST, moderngl.NEAREST_MIPMAP_LINEAR):
                    nbytes = nbytes * 4 // 3
        except Exception:  # a released object
            continue
        entry = out.setdefault(kind, {"count": 0, "mb": 0.0, "largest": []})
        entry["count"] += 1
        entry["mb"] += nbytes / 2**20
        entry["largest"].append(round(nbytes / 2**20, 2))
    for entry in out.values():
        entry["largest"] = sorted(entry["largest"], reverse=True)[:8]
        entry["mb"] = round(entry["mb"], 1)
    return out


def numpy_census(top: int = 12) -> dict:
    """NumPy arrays reachable from gc-tracked Python objects (owners' data counted once), and
    from the containers they hold that gc does not track (a dict of only floats and arrays is
    untracked: arrays are not gc objects; an environment's blur cache is one)."""
    seen: dict[int, tuple[int, str]] = {}
    for obj in gc.get_objects():
        refs = gc.get_referents(obj)
        refs += [r for c in refs if isinstance(c, (dict, list, tuple)) and not gc.is_tracked(c)
                 for r in gc.get_referents(c)]  # fmt: skip
        for ref in refs:
            if isinstance(ref, np.ndarray):
                base = ref
                while isinstance(base.base, np.ndarray):
                    base = base.base
                if id(base) not in seen and base.flags.owndata:
                    seen[id(base)] = (base.nbytes, f"{base.dtype}{base.shape} in {type(obj).__name__}")
    sizes = sorted(seen.values(), reverse=True)
    return {"count": len(sizes), "mb": round(sum(s for s, _ in sizes) / 2**20, 1),
            "largest": [f"{s / 2**20:.1f} MiB {what}" for s, what in sizes[:top]]}


class _Mallinfo2(ctypes.Structure):
    _fields_ = [(name, ctypes.c_size_t) for name in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                     "fsmblks", "uordblks", "fordblks", "keepcost")]


def mallinfo_mb() -> dict:
    """glibc's view of its arenas (all of them): bytes in use, free inside the arenas, mmapped."""
    libc = ctypes.CDLL("libc.so.6")
    libc.mallinfo2.restype = _Mallinfo2
    info = libc.mallinfo2()
    return {"in_use": round(info.uordblks / 2**20, 1), "free_in_arenas": round(info.fordblks / 2**20, 1),
            "mmapped": round(info.hblkhd / 2**20, 1), "arena_bytes": round(info.arena / 2**20, 1)}


def snapshot(label: str, t0: float) -> dict:
    from server.bench.smaps import pss_breakdown_mb

    gc.collect()
    breakdown = pss_breakdown_mb(os.getpid())
    heavy = [m for m in ("matplotlib", "scipy", "colour", "trimesh", "networkx", "PIL") if m in sys.modules]
    row = {"step": label, "t_s": round(time.monotonic() - t0, 1), "pss_mb": round(sum(breakdown.values()), 1),
           "by_mapping_mb": {k: round(v, 1) for k, v in breakdown.items()}, "gl": gl_census(),
           "numpy": numpy_census(), "heavy_modules": heavy,
           "malloc_mb": mallinfo_mb()}
    print(f"{label:40s} PSS {row['pss_mb']:7.1f}  " + ", ".join(f"{k} {v:.0f}" for k, v in row["by_mapping_mb"].items()
                                                            if v >= 1), flush=True)  # fmt: skip
    print("    GL " + ", ".join(f"{k} {v['count']}x {v['mb']} MiB" for k, v in row["gl"].items())
          + f"; numpy {row['numpy']['mb']} MiB in {row['numpy']['count']}; malloc {row['malloc_mb']}", flush=True)
    return row


def trim() -> None:
    ctypes.CDLL("libc.so.6").malloc_trim(0)


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--clients", type=int, default=8)
    parser.add_argument("--frames", type=int, default=3, help="interactive frames per client")
    parser.add_argument("--out", default="")
    parser.add_argument("--no-warm", action="store_true")
    parser.add_argument("--until-ready", action="store_true", help="stop after the warm-up's ready step")
    args = parser.parse_args()
    t0 = time.monotonic()
    rows = [snapshot("start", t0)]
    from server.paint.catalog import load_builtin_paints
    from server.paint.environment import load_environment
    from server.render.renderer import Renderer
    from server.scene import SceneState, Viewport

    rows.append(snapshot("imports", t0))
    paints = load_builtin_paints()
    renderer = Renderer(paints=paints, environments=load_environment)
    rows.append(snapshot("Renderer()", t0))
    state = SceneState(paints=["silver-metallic"], mesh="car")
    if not args.no_warm:
        for step in renderer.warm_up_steps(state):
            renderer.warm_up(state, step)
            trim()
            if not step.startswith("variants") or step.endswith("still"):
                rows.append(snapshot(step, t0))
            if step == "ready" and args.until_ready:
                return 0
    viewport = Viewport(width_px=1280, height_px=720)
    for client in range(args.clients):
        for k in range(args.frames):
            camera = state.camera.model_copy(update={"azimuth_deg": 35 + 45 * client + 5 * k})
            s = state.model_copy(update={"viewport": viewport, "camera": camera})
            renderer.render_with_depth(s, "interactive")
        renderer.render(s, "still")
    rows.append(snapshot(f"{args.clients} clients' frames", t0))
    renderer.release_idle()
    trim()
    rows.append(snapshot("release_idle + malloc_trim", t0))
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
