"""Shader loading: one ``.glsl`` file per program, stages split by ``#if defined VERTEX_SHADER``.

A program file may ``#include "common_x.glsl"`` (nested; each file once). Features are switched
by ``#define``s given per variant, so a variant without flakes does not contain their code.
The expanded source keeps a map from each of its lines to (file, line), so a compile error is
reported as ``file.glsl:LINE: message`` (Mesa writes ``0:12(5): error``, NVIDIA
``0(12) : error``; both are mapped back). ``#line`` with a source-string number is not used:
Mesa ignores the number in its messages.
"""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

import moderngl

SHADER_DIR = Path(__file__).resolve().parent
#: GLSL 3.30 core is the floor of the context factory; every shader here compiles under it.
GLSL_VERSION = "#version 330 core"
STAGES = ("VERTEX_SHADER", "GEOMETRY_SHADER", "FRAGMENT_SHADER")

_INCLUDE = re.compile(r'^\s*#include\s+"([^"]+)"\s*$')
# Mesa: "0:12(5): error: ..."; NVIDIA: "0(12) : error C0000: ..."
_ERROR_LOCATIONS = (re.compile(r"(\d+):(\d+)\(\d+\)"), re.compile(r"(\d+)\((\d+)\)"))


class ShaderError(RuntimeError):
    """A shader failed to compile or link; the message names the file and line."""


@lru_cache(maxsize=None)
def _read(name: str) -> str:
    path = SHADER_DIR / name
    if not path.is_file():
        raise ShaderError(f"{name}: no such shader file in {SHADER_DIR}")
    return path.read_text()


def _expand(name: str, seen: set[str], origin: list[tuple[str, int]]) -> list[str]:
    """Lines of ``name`` with includes expanded; ``origin`` gets (file, line) of each line."""
    if name in seen:
        return []
    seen.add(name)
    out: list[str] = []
    for number, line in enumerate(_read(name).splitlines(), start=1):
        match = _INCLUDE.match(line)
        if match:
            out.extend(_expand(match.group(1), seen, origin))
        else:
            out.append(line)
            origin.append((name, number))
    return out


def build_source(name: str, stage: str, defines: dict[str, object]) -> tuple[str, list[tuple[str, int]]]:
    """The full source of one stage of ``name`` and the (file, line) of each of its lines."""
    header = [GLSL_VERSION, f"#define {stage}"]
    header += [f"#define {key} {'' if value is True else value}".rstrip() for key, value in sorted(defines.items())]
    origin: list[tuple[str, int]] = [("(generated header)", i + 1) for i in range(len(header))]
    body = _expand(name, set(), origin)
    return "\n".join(header + body) + "\n", origin


def _translate(message: str, origin: list[tuple[str, int]]) -> str:
    lines = []
    for line in message.splitlines():
        for pattern in _ERROR_LOCATIONS:
            match = pattern.search(line)
            if match and 1 <= int(match.group(2)) <= len(origin):
                file, number = origin[int(match.group(2)) - 1]
                line = f"{file}:{number}: {line[match.end():].lstrip(' :')}"
                break
        lines.append(line)
    return "\n".join(lines)


def _stages_in(name: str) -> list[str]:
    text = _read(name)
    return [stage for stage in STAGES if re.search(rf"defined\s*\(?\s*{stage}", text)]


def load_program(ctx: moderngl.Context, name: str, defines: dict[str, object] | None = None) -> moderngl.Program:
    """Compile and link the program in ``passes/<name>`` with the given ``#define``s.

    Raises
    ------
    ShaderError
        With ``file.glsl:line: message`` for each error the driver reported.
    """
    defines = dict(defines or {})
    sources: dict[str, str] = {}
    origins: dict[str, list] = {}
    for stage in _stages_in(name):
        sources[stage], origins[stage] = build_source(name, stage, defines)
    if "VERTEX_SHADER" not in sources:
        raise ShaderError(f"{name}: has no '#if defined VERTEX_SHADER' section")
    try:
        return ctx.program(
            vertex_shader=sources["VERTEX_SHADER"],
            geometry_shader=sources.get("GEOMETRY_SHADER"),
            fragment_shader=sources.get("FRAGMENT_SHADER"),
        )
    except moderngl.Error as exc:
        variant = ", ".join(f"{k}={v}" for k, v in sorted(defines.items())) or "no defines"
        text = str(exc)
        # moderngl names the failing stage ("vertex_shader" / "fragment_shader") in its message
        stage = "FRAGMENT_SHADER" if "fragment_shader" in text else "GEOMETRY_SHADER" if "geometry_shader" in text else "VERTEX_SHADER"
        raise ShaderError(f"{name} ({variant}):\n{_translate(text, origins.get(stage, []))}") from None


class ProgramCache:
    """Programs compiled once per (file, feature key) for the life of a context."""

    def __init__(self, ctx: moderngl.Context):
        self.ctx = ctx
        self._programs: dict[tuple, moderngl.Program] = {}

    def get(self, name: str, defines: dict[str, object] | None = None) -> moderngl.Program:
        key = (name, tuple(sorted((defines or {}).items())))
        program = self._programs.get(key)
        if program is None:
            program = self._programs[key] = load_program(self.ctx, name, defines)
        return program

    def __len__(self) -> int:
        return len(self._programs)

    def release(self) -> None:
        for program in self._programs.values():
            program.release()
        self._programs.clear()
