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

KEPT_KEY = "blade_slice_live_run"  # on a scene while its live run is kept: {"start": the cache's own first frame}
_baked_by_us: dict[str, bool] = {}  # by scene: whether this module last marked its cache baked


def keep(scene: bpy.types.Scene) -> None:
    """Keep the run about to be cut into: from now on its frames are what replays show."""
    if scene.get(KEPT_KEY) is None:
        scene[KEPT_KEY] = {}
    _know_start(scene)


def _know_start(scene: bpy.types.Scene) -> None:
    """Note the cache's own first frame, once there is a world (a cut may make it), before it is moved."""
    kept, world = scene.get(KEPT_KEY), scene.rigidbody_world
    if kept is not None and world is not None and "start" not in kept:
        kept["start"] = world.point_cache.frame_start


def is_kept(scene: bpy.types.Scene) -> bool:
    """Whether the rigid body cache holds a live run that replays show as it played."""
    return scene.rigidbody_world is not None and scene.get(KEPT_KEY) is not None


def kept_frames(scene: bpy.types.Scene) -> tuple[int, int] | None:
    """The first and last frame of the kept live run, or None when none is kept."""
    world, kept = scene.rigidbody_world, scene.get(KEPT_KEY)
    if world is None or kept is None or "start" not in kept:
        return None
    start = int(kept["start"])
    return start, start + max(motion_record.cached_frame_count(world), 1) - 1


def goes_on(scene: bpy.types.Scene) -> bool:
    """Whether Bullet stands at the kept run's last frame, so playing past it simulates on as live."""
    frames = kept_frames(scene)
    return frames is not None and motion_record.live_frame(scene) == frames[1]


def release(scene: bpy.types.Scene) -> None:
    """Stop keeping the live run: the cache is Blender's again, and the next playback from the start re-simulates."""
    world = scene.rigidbody_world
    kept = scene.pop(KEPT_KEY, None)
    start = None if kept is None else kept.get("start")
    _baked_by_us.pop(scene.name, None)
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
    _know_start(scene)
    frames = kept_frames(scene)
    world = scene.rigidbody_world
    if frames is None or world is None or frames[1] <= frames[0]:
        return  # nothing simulated past the start yet: nothing to keep, and Bullet must build its world
    cache = world.point_cache
    if _baked_by_us.get(scene.name) and not cache.is_baked:
        release(scene)  # the artist deleted the "bake" (the cache panel's Delete Bake): simulate again
        return
    start, last = frames
    frame = scene.frame_current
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
    _baked_by_us[scene.name] = baked


@persistent
def _forget(*_args: object) -> None:
    _baked_by_us.clear()  # a loaded file, or an undo step, has the cache as it was saved


@persistent
def _protect_on_frame_change(scene: bpy.types.Scene, *_args: object) -> None:
    protect(scene)


_HANDLERS = (
    (bpy.app.handlers.frame_change_pre, _protect_on_frame_change),
    (bpy.app.handlers.load_post, _forget),
    (bpy.app.handlers.undo_post, _forget),
    (bpy.app.handlers.redo_post, _forget),
)


def register() -> None:
    for handlers, handler in _HANDLERS:
        handlers.append(handler)


def unregister() -> None:
    for handlers, handler in _HANDLERS:
        if handler in handlers:
            handlers.remove(handler)
    _baked_by_us.clear()
