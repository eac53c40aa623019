"""What an input file declares, checked against the file before Blender reads it; needs no Blender.

- PLY: every element count must fit the bytes after the header (Blender's importer
  aborts the process on a count past 2**31, and allocates whatever is declared).
- glTF: every accessor must fit its buffer view, every view its buffer, every buffer
  the bytes there are; external files (buffers, images) must lie in the input's folder.
OBJ declares no counts; Blender's importer skips faces with indices out of range.
"""

from __future__ import annotations

import base64
import json
import os
import re
import struct
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

from ..cut.errors import CommandError
from .marks import glb_json

PLY_HEADER_LIMIT = 1 << 16  # bytes searched for `end_header`
PLY_BINARY_SIZES = {
    **dict.fromkeys(("char", "uchar", "int8", "uint8"), 1),
    **dict.fromkeys(("short", "ushort", "int16", "uint16"), 2),
    **dict.fromkeys(("int", "uint", "float", "int32", "uint32", "float32"), 4),
    **dict.fromkeys(("double", "float64"), 8),
}
PLY_ASCII_BYTES = 2  # the least a value takes as text: one digit and a separator
GLTF_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}
GLTF_COMPONENT_SIZES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}


def check_input(path: Path) -> None:
    """Raise CommandError naming the first thing `path` declares that cannot be so."""
    suffix = path.suffix.lower()
    if suffix == ".ply":
        _check_ply(path)
    elif suffix in (".glb", ".gltf"):
        _check_gltf(path)


def _check_ply(path: Path) -> None:
    with path.open("rb") as file:
        head = file.read(PLY_HEADER_LIMIT)
    end = head.find(b"end_header")
    if not head.startswith(b"ply") or end < 0:
        return  # not a PLY header we can read: the importer says what is wrong
    body = os.path.getsize(path) - head.index(b"\n", end) - 1
    binary = b"format binary" in head[:end]
    elements: list[tuple[str, int, int]] = []  # name, count, least bytes each
    for line in head[:end].decode("ascii", "replace").splitlines():
        words = line.split()
        if words[:1] == ["element"] and len(words) == 3 and re.fullmatch(r"\d+", words[2]):
            elements.append((words[1], int(words[2]), 0))
        elif words[:1] == ["property"] and elements and len(words) >= 3:
            size = PLY_BINARY_SIZES.get(words[2] if words[1] == "list" else words[1], 1) if binary else PLY_ASCII_BYTES
            name, count, least = elements[-1]
            elements[-1] = (name, count, least + size)
    needed = 0
    for name, count, least in elements:
        needed += count * least
        if needed > body:
            raise CommandError(
                f"{path} declares {count:,} {name} elements, more than its {body:,} bytes of data can hold; "
                "the file is damaged"
            )


def _check_gltf(path: Path) -> None:
    data = path.read_bytes()
    try:
        if path.suffix.lower() == ".glb":
            document, rest = glb_json(data)
        else:
            document, rest = json.loads(data), b""
    except (ValueError, struct.error):
        return  # not readable as glTF: the importer says what is wrong
    if not isinstance(document, dict):
        return
    folder = path.parent
    for index, image in enumerate(_items(document, "images")):
        if isinstance(image.get("uri"), str):
            _local_file(image["uri"], folder, f"{path}: image {index}")
    sizes = []
    for index, buffer in enumerate(_items(document, "buffers")):
        what = f"{path}: buffer {index}"
        uri = buffer.get("uri")
        if isinstance(uri, str) and uri.startswith("data:"):
            available = len(base64.b64decode(uri.partition(",")[2], validate=False))
        elif isinstance(uri, str):
            file = _local_file(uri, folder, what)
            if not file.is_file():
                raise CommandError(f"{what} names {uri}, which is not there")
            available = file.stat().st_size
        else:  # a GLB's own binary chunk
            available = _CHUNK_LENGTH.unpack_from(rest)[0] if len(rest) >= 8 else 0
        sizes.append(_declared(buffer, "byteLength", what, available))
    views: list[tuple[int, int]] = []
    for index, view in enumerate(_items(document, "bufferViews")):
        what = f"{path}: buffer view {index}"
        buffer_index = view.get("buffer")
        if not isinstance(buffer_index, int) or not 0 <= buffer_index < len(sizes):
            raise CommandError(f"{what} names buffer {buffer_index}, which the file does not have")
        start = _number(view, "byteOffset", what)
        length = _declared(view, "byteLength", what, sizes[buffer_index] - start)
        views.append((length, _number(view, "byteStride", what)))
    for index, accessor in enumerate(_items(document, "accessors")):
        what = f"{path}: accessor {index}"
        count = _number(accessor, "count", what)
        element = GLTF_COMPONENTS.get(str(accessor.get("type")), 1) * GLTF_COMPONENT_SIZES.get(
            int(accessor.get("componentType") or 0), 1
        )
        view_index = accessor.get("bufferView")
        if view_index is None:
            if count * element > max(len(data), 1) << 10:  # zeros the importer would make up
                raise CommandError(f"{what} declares {count:,} elements without data; the file is damaged")
            continue
        if not isinstance(view_index, int) or not 0 <= view_index < len(views):
            raise CommandError(f"{what} names buffer view {view_index}, which the file does not have")
        length, stride = views[view_index]
        needed = _number(accessor, "byteOffset", what) + (max(count - 1, 0) * (stride or element) + element) * (
            count > 0
        )
        if needed > length:
            raise CommandError(
                f"{what} declares {count:,} elements ({needed:,} bytes), more than its buffer view's {length:,}; "
                "the file is damaged"
            )


_CHUNK_LENGTH = struct.Struct("<I")


def _items(document: dict[str, Any], key: str) -> list[dict[str, Any]]:
    items = document.get(key, [])
    return [item for item in items if isinstance(item, dict)] if isinstance(items, list) else []


def _number(item: dict[str, Any], key: str, what: str) -> int:
    value = item.get(key, 0)
    if not isinstance(value, int) or isinstance(value, bool) or value < 0:
        raise CommandError(f"{what}: {key} is {value!r}, not a count of bytes or elements; the file is damaged")
    return value


def _declared(item: dict[str, Any], key: str, what: str, available: int) -> int:
    value = _number(item, key, what)
    if value > available:
        raise CommandError(f"{what} declares {value:,} bytes, more than the {max(available, 0):,} there are")
    return value


def _local_file(uri: str, folder: Path, what: str) -> Path:
    """The file `uri` names, which must lie in `folder` (the input's): nothing else is read."""
    if urlsplit(uri).scheme:
        raise CommandError(f"{what} names {uri}, not a file beside the input; only files in {folder} are read")
    relative = unquote(uri)
    file = folder / relative
    inside = not os.path.isabs(relative) and file.resolve().is_relative_to(folder.resolve())
    if not inside:
        raise CommandError(f"{what} names {relative}, outside the input's folder {folder}; only files in it are read")
    return file
