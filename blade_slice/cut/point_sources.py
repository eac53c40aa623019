"""Seed points that live in Blender: an object's particles, grease pencil and annotation strokes (world space)."""

from __future__ import annotations

from typing import Any

import bpy
import numpy as np

PENCIL_OBJECT_TYPES = {"GPENCIL", "GREASEPENCIL"}  # 4.2's legacy grease pencil, and 5.0's


def particle_points(obj: bpy.types.Object, depsgraph: bpy.types.Depsgraph) -> np.ndarray:
    """Where every particle of every particle system of `obj` is (born or not), world space."""
    evaluated = obj.evaluated_get(depsgraph)
    found = []
    for system in getattr(evaluated, "particle_systems", ()):
        particles = system.particles
        locations = np.empty(3 * len(particles), dtype=np.float32)
        particles.foreach_get("location", locations)
        found.append(locations.reshape(-1, 3).astype(np.float64))
    return np.concatenate(found) if found else np.zeros((0, 3))


def pencil_points(scene: bpy.types.Scene) -> np.ndarray:
    """The points of the scene's annotation strokes and of its visible grease pencil objects, world space."""
    found = []
    annotation = getattr(scene, "annotation", None) or getattr(scene, "grease_pencil", None)
    if annotation is not None:
        found.append(_stroke_points(annotation))
    for obj in scene.objects:
        if obj.type in PENCIL_OBJECT_TYPES and obj.visible_get():
            local = _stroke_points(obj.data)
            if len(local):
                matrix = np.array(obj.matrix_world)
                found.append(local @ matrix[:3, :3].T + matrix[:3, 3])
    return np.concatenate(found) if found else np.zeros((0, 3))


def _stroke_points(data: Any) -> np.ndarray:  # annotation, 4.2's or 5.0's grease pencil data: no common type
    """Every stroke point of every layer and frame of annotation or grease pencil data (its own space)."""
    found: list[tuple[float, ...]] = []
    for layer in data.layers:
        for frame in layer.frames:
            drawing = getattr(frame, "drawing", None)  # grease pencil 3 keeps strokes in a drawing
            strokes = drawing.strokes if drawing is not None else frame.strokes
            for stroke in strokes:
                found.extend(
                    tuple(point.position if hasattr(point, "position") else point.co) for point in stroke.points
                )
    return np.array(found, dtype=np.float64).reshape(-1, 3)
