"""Byte-level edits of C3D files for the crafted-file and fuzz tests (issue 21): find a
parameter in the parameter section, set an integer parameter, cut a copy, mutate bytes."""

from __future__ import annotations

import random
import struct
from pathlib import Path


def parameter_offsets(data: bytes) -> dict[tuple[str, str], tuple[int, int]]:
    """(GROUP, NAME) -> (byte offset of the value, data type) of every parameter (Intel order)."""
    start = (data[0] - 1) * 512
    end = start + data[start + 2] * 512
    groups: dict[int, str] = {}
    found: list[tuple[int, str, int, int]] = []
    i = start + 4
    while i < end:
        nchars, gid = struct.unpack("bb", data[i : i + 2])
        if nchars == 0:
            break
        name = data[i + 2 : i + 2 + abs(nchars)].decode("latin1").upper()
        j = i + 2 + abs(nchars)
        (step,) = struct.unpack("<h", data[j : j + 2])
        if gid < 0:
            groups[-gid] = name.upper()
        else:
            (kind,) = struct.unpack("b", data[j + 2 : j + 3])
            ndims = data[j + 3]
            found.append((gid, name, j + 4 + ndims, kind))
        if step == 0:
            break
        i = j + step
    return {(groups.get(g, str(g)), n): (off, kind) for g, n, off, kind in found}


def set_int_parameter(src: Path, dst: Path, group: str, name: str, value: int) -> Path:
    """Copy of ``src`` with the int16 parameter GROUP:NAME set to ``value``."""
    data = bytearray(src.read_bytes())
    off, kind = parameter_offsets(bytes(data))[(group, name)]
    assert kind == 2, f"{group}:{name} is not an int16 parameter"
    data[off : off + 2] = struct.pack("<h", value)
    dst.write_bytes(bytes(data))
    return dst


def cut(path: Path, frac: float) -> Path:
    """``path`` cut to ``frac`` of its length, in place."""
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * frac)])
    return path


def mutations(src: Path, out: Path, count: int, seed: int) -> list[Path]:
    """``count`` mutated copies of ``src`` in ``out``, by a fixed seed: random bytes of the header,
    random bytes of the parameter section, or a cut copy, in turn."""
    rng = random.Random(seed)
    data = src.read_bytes()
    start = (data[0] - 1) * 512
    blocks = max(data[start + 2], 1)
    paths = []
    for i in range(count):
        b = bytearray(data)
        kind = ("header", "parameters", "cut")[i % 3]
        if kind == "header":
            for _ in range(rng.randint(1, 4)):
                b[rng.randrange(512)] = rng.randrange(256)
        elif kind == "parameters":
            for _ in range(rng.randint(1, 40)):
                b[min(start + rng.randrange(blocks * 512), len(b) - 1)] = rng.randrange(256)
        else:
            b = b[: int(len(b) * rng.uniform(0.01, 0.99))]
        p = out / f"{src.stem}-{i:03d}-{kind}.c3d"
        p.write_bytes(bytes(b))
        paths.append(p)
    return paths
