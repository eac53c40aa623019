"""The live run is kept: what played live is what a replay, a render and a reopened file show.

Pieces join Bullet mid-run, which marks the rigid body cache outdated. Blender
then drops the cached frames after any frame it reads, and a playback from the
first frame rebuilds Bullet's world and simulates again, with the bodies
entering it in another order: piles part otherwise (docs/physics.md, "Keeping
the live run"). While the cache holds a run with cuts in it (`keep`), a
`frame_change_pre` handler:

* marks the cache baked while the frame shown is one of its frames, so
  reading a frame drops nothing (a baked cache is never cleared);
* leaves it unbaked after its last frame, so Bullet, still standing where
  the live run left it, steps on and the cache grows as it did live;
* moves the cache's start one frame back while its first frame is shown (and
  back two frames later): Blender rebuilds Bullet's world only on the frame
  after the start following the start, so a playback from the start does not
  rebuild it, and the simulation still goes on live after the last frame.

Where Bullet has no world (a reopened file), Blender steps nothing past the
last frame: the pieces hold there until a cut, blade mode or `release`
simulates again from the start.
"""

from __future__ import annotations

import bpy
from _bpy import ops as _operators  # bpy.ops re-evaluates the frame first, which would drop the frames
from bpy.app.handlers import persistent

from . import motion_record, rigid_bodies

KEPT_KEY = "blade_slice_live_run"  # on a scene: the cache's own first frame, while its live run is kept


def keep(scene: bpy.types.Scene) -> None:
    """Keep the run about to be cut into: from now on its frames are what replays show."""
    world = scene.rigidbody_world
    if world is not None and scene.get(KEPT_KEY) is None:
        scene[KEPT_KEY] = world.point_cache.frame_start


def is_kept(scene: bpy.types.Scene) -> bool:
    """Whether the rigid body cache holds a live run that replays show as it played."""
    return scene.rigidbody_world is not None and scene.get(KEPT_KEY) is not None


def kept_frames(scene: bpy.types.Scene) -> tuple[int, int] | None:
    """The first and last frame of the kept live run, or None when none is kept."""
    world = scene.rigidbody_world
    start = scene.get(KEPT_KEY)
    if world is None or start is None:
        return None
    start = int(start)
    return start, start + max(motion_record.cached_frame_count(world), 1) - 1


def release(scene: bpy.types.Scene) -> None:
    """Stop keeping the live run: the cache is Blender's again, and the next playback from the start re-simulates."""
    world = scene.rigidbody_world
    start = scene.pop(KEPT_KEY, None)
    if world is None:
        return
    if world.point_cache.is_baked:
        _mark_baked(scene, False)
    if start is not None and world.point_cache.frame_start != start:
        world.point_cache.frame_start = start


def rerun_to(scene: bpy.types.Scene, frame: int) -> None:
    """Simulate again from the start to `frame`, so Bullet stands there (the kept run after it is gone)."""
    kept = is_kept(scene)
    release(scene)
    rigid_bodies.simulate_to(scene, frame)
    motion_record.mark_live(scene)
    if kept:
        keep(scene)


def protect(scene: bpy.types.Scene) -> None:
    """Set the cache up for the frame about to be shown (see the module's docstring)."""
    frames = kept_frames(scene)
    world = scene.rigidbody_world
    if frames is None or world is None:
        return
    start, last = frames
    frame = scene.frame_current
    cache = world.point_cache
    if cache.is_baked != (frame <= last):
        _mark_baked(scene, frame <= last)
    if frame != start + 1:  # on start + 1 a start moved back must stay so: that is the step that rebuilds
        wanted = start - 1 if frame == start else start
        if cache.frame_start != wanted:
            cache.frame_start = wanted


def _mark_baked(scene: bpy.types.Scene, baked: bool) -> None:
    world = scene.rigidbody_world
    assert world is not None
    operator = "ptcache.bake_from_cache" if baked else "ptcache.free_bake"
    with bpy.context.temp_override(scene=scene, point_cache=world.point_cache):
        _operators.call(operator, {})


@persistent
def _protect_on_frame_change(scene: bpy.types.Scene, *_args: object) -> None:
    protect(scene)


def register() -> None:
    bpy.app.handlers.frame_change_pre.append(_protect_on_frame_change)


def unregister() -> None:
    if _protect_on_frame_change in bpy.app.handlers.frame_change_pre:
        bpy.app.handlers.frame_change_pre.remove(_protect_on_frame_change)
