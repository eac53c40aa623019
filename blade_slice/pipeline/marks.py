"""The mark a bake leaves on its outputs, and reading it back without Blender (the batch runner skips marked files).

A .blend carries it as the scene's custom property MARK_KEY (a JSON string, which
an uncompressed .blend stores as it is); a .glb as `asset.extras[MARK_KEY]`.
"""

from __future__ import annotations

import json
import mmap
import struct
from pathlib import Path
from typing import Any

MARK_KEY = "blade_slice_bake"
_BLEND_NEEDLE = f'{{"{MARK_KEY}": '.encode()
GLB_MAGIC, GLB_JSON_CHUNK = b"glTF", 0x4E4F534A
_GLB_HEADER, _CHUNK_HEADER = struct.Struct("<4sII"), struct.Struct("<II")


def mark(pieces: int, seed: int, input_name: str) -> str:
    """The mark of one bake, as a JSON string."""
    return json.dumps({MARK_KEY: 1, "pieces": pieces, "seed": seed, "input": input_name})


def mark_glb(path: Path, mark_text: str) -> None:
    """Add `mark_text` to the GLB at `path` (as `asset.extras`), in place."""
    data = path.read_bytes()
    document, rest = glb_json(data)
    document.setdefault("asset", {}).setdefault("extras", {})[MARK_KEY] = json.loads(mark_text)
    chunk = json.dumps(document, separators=(",", ":")).encode()
    chunk += b" " * (-len(chunk) % 4)  # chunks are 4-byte aligned; JSON pads with spaces
    body = _CHUNK_HEADER.pack(len(chunk), GLB_JSON_CHUNK) + chunk + rest
    _, version, _ = _GLB_HEADER.unpack_from(data)
    path.write_bytes(_GLB_HEADER.pack(GLB_MAGIC, version, _GLB_HEADER.size + len(body)) + body)


def read_mark(path: Path) -> dict[str, Any] | None:
    """The mark of a file a bake wrote, or None (not marked, or not readable as such)."""
    try:
        suffix = path.suffix.lower()
        if suffix == ".blend":
            return _blend_mark(path)
        if suffix in (".glb", ".gltf"):
            data = path.read_bytes()
            document = glb_json(data)[0] if suffix == ".glb" else json.loads(data)
            found = document.get("asset", {}).get("extras", {}).get(MARK_KEY)
            return found if isinstance(found, dict) else None
    except (OSError, ValueError, struct.error, AttributeError):
        return None
    return None


def glb_json(data: bytes) -> tuple[dict[str, Any], bytes]:
    """A GLB's JSON chunk, parsed, and the bytes of the chunks after it."""
    magic, _, _ = _GLB_HEADER.unpack_from(data)
    length, kind = _CHUNK_HEADER.unpack_from(data, _GLB_HEADER.size)
    if magic != GLB_MAGIC or kind != GLB_JSON_CHUNK:
        raise ValueError("not a GLB file")
    start = _GLB_HEADER.size + _CHUNK_HEADER.size
    return json.loads(data[start : start + length]), data[start + length :]


def _blend_mark(path: Path) -> dict[str, Any] | None:
    with path.open("rb") as file, mmap.mmap(file.fileno(), 0, access=mmap.ACCESS_READ) as data:
        if not data[:7] == b"BLENDER":  # compressed: not one of ours
            return None
        start = data.find(_BLEND_NEEDLE)
        if start < 0:
            return None
        end = data.find(b"\0", start)
        found = json.loads(data[start:end])
    return found if isinstance(found, dict) else None
