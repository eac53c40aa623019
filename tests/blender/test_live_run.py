"""The kept live run: a pile of pieces replays, scrubs, reloads as it played live (docs/physics.md)."""

import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.cut import slicing  # noqa: E402
from blade_slice.physics import live_run, motion_record, rigid_bodies, slow_motion  # noqa: E402
from blade_slice.ui import live_run_panel, panels  # noqa: E402
from blade_slice.ui.operators import cut_objects  # noqa: E402

CUT, LEAVE, LAST = 20, 30, 70  # a stay from the cut to LEAVE, then played on to LAST (the cache ends at 250)
TOLERANCE = 1e-3


@pytest.fixture(scope="module", autouse=True)
def registered():
    modules = (motion_record, live_run, slow_motion, panels, live_run_panel)
    for module in modules:
        module.register()
    yield
    for module in reversed(modules):
        module.unregister()


def stack_scene():
    """Six boxes stacked on a slab; bodies named in the order they were made."""
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    world = rigid_bodies.ensure_rigid_body_world(scene)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, -0.5))
    ground = bpy.context.object
    ground.name, ground.scale = "Ground", (20, 20, 1)
    bpy.context.view_layer.update()
    world.collection.objects.link(ground)
    ground.rigid_body.type = "PASSIVE"
    for k in range(6):
        bpy.ops.mesh.primitive_cube_add(size=0.4, location=(0, 0, 0.2 + 0.4 * k))
        bpy.context.object.name = f"Box{k}"
        bpy.context.view_layer.update()
        world.collection.objects.link(bpy.context.object)
    return scene


def bodies(scene):
    return sorted(obj.name for obj in scene.rigidbody_world.collection.objects if obj.rigid_body.type == "ACTIVE")


def poses(scene, frames):
    """Play `frames` one by one; each body's location on each."""
    path = {}
    for frame in frames:
        scene.frame_set(frame)
        path[frame] = {name: np.array(scene.objects[name].matrix_world.translation) for name in bodies(scene)}
    return path


def gap(a, b):
    return max(np.linalg.norm(a[f][name] - b[f][name]) for f in a if f in b for name in a[f] if name in b[f])


def cut_the_stack(scene, options):
    """One cut through the middle of every box, at the frame shown."""
    reports = []
    boxes = [scene.objects[name] for name in bodies(scene)]
    assert cut_objects(
        bpy.context, boxes, (0.0, 0.0, 1.2), (1.0, 0.0, 0.05), options, lambda kinds, message: reports.append(message)
    ), reports


def live_stay(last=LAST):
    """The stack cut through its middle in slow motion; the live path from the cut to `last`."""
    scene = stack_scene()
    for frame in range(1, CUT + 1):
        scene.frame_set(frame)
    slow_motion.begin_slow_motion(scene)
    cut_the_stack(scene, slicing.SliceOptions(separation_speed=3.0))
    path = poses(scene, range(CUT + 1, LEAVE + 1))
    slow_motion.end_slow_motion(scene)
    path.update(poses(scene, range(LEAVE + 1, last + 1)))
    return scene, path


def test_a_pile_replays_from_the_first_frame_as_it_played_live():
    scene, live = live_stay()
    assert live_run.kept_frames(scene) == (1, LAST)
    for _ in range(2):
        assert gap(live, poses(scene, range(1, LAST + 1))) < TOLERANCE
    # the pieces fell and piled: a replay that simulated again would not show this run
    assert min(p[2] for frame in live.values() for p in frame.values()) > -0.01
    assert max(np.linalg.norm(live[LAST][name] - live[CUT + 1][name]) for name in live[LAST]) > 0.3


def test_scrubbing_back_then_playing_on_goes_on_as_live():
    _, reference = live_stay(last=LAST + 30)
    scene, _ = live_stay()
    scene.frame_set(45)  # back inside the kept frames
    assert gap(reference, poses(scene, range(46, LAST + 31))) < TOLERANCE
    scene.frame_set(1)  # and from the start: Bullet's world is not rebuilt, so past the kept frames it goes on
    assert gap(reference, poses(scene, range(2, LAST + 31))) < TOLERANCE


def test_a_reopened_file_shows_the_live_run_and_holds_after_it(tmp_path):
    scene, live = live_stay()
    scene.frame_set(40)
    path = str(tmp_path / "pile.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    for _ in range(2):
        bpy.ops.wm.open_mainfile(filepath=path)
        scene = bpy.context.scene
        replay = poses(scene, range(1, LAST + 11))
        assert gap(live, replay) < TOLERANCE
        # Bullet has no world after reopening: the pieces hold where the live run left them
        assert gap({LAST + 10: live[LAST]}, replay) < TOLERANCE


def test_a_cut_inside_the_kept_frames_simulates_again_from_there():
    scene, _ = live_stay()
    scene.frame_set(26)
    piece = max(
        (name for name in bodies(scene) if "_fragment" in name),
        key=lambda name: scene.objects[name].matrix_world.translation.z,
    )
    source = scene.objects[piece]
    made = cut_objects(
        bpy.context,
        [source],
        tuple(source.matrix_world.translation),
        (0.0, 1.0, 0.0),
        slicing.SliceOptions(separation_speed=2.0),
        lambda kinds, message: None,
    )
    assert made
    live = poses(scene, range(27, 60))
    for obj in made:
        assert np.linalg.norm(live[59][obj.name] - live[27][obj.name]) > 0.1  # they move
    assert live_run.kept_frames(scene) == (1, 59)
    assert gap(live, poses(scene, range(1, 60))) < TOLERANCE


def test_releasing_the_live_run_hands_the_cache_back_to_blender():
    scene, _ = live_stay()
    scene.frame_set(40)
    assert scene.rigidbody_world.point_cache.is_baked
    live_run.release(scene)
    assert not live_run.is_kept(scene) and not scene.rigidbody_world.point_cache.is_baked
    scene.frame_set(1)
    poses(scene, range(2, 11))
    assert motion_record.cached_frame_count(scene.rigidbody_world) == 10  # simulated again from the start


def test_deleting_the_bake_in_the_cache_panel_simulates_again():
    scene, _ = live_stay()
    scene.frame_set(40)
    with bpy.context.temp_override(scene=scene, point_cache=scene.rigidbody_world.point_cache):
        bpy.ops.ptcache.free_bake()
    scene.frame_set(41)
    assert not live_run.is_kept(scene)
    assert motion_record.cached_frame_count(scene.rigidbody_world) == 41  # Blender dropped the frames after it


def test_the_sidebar_says_what_is_kept_and_simulates_again_on_demand():
    scene, _ = live_stay()
    panel = live_run_panel.VIEW3D_PT_blade_live_run
    assert panel.poll(bpy.context) and live_run.goes_on(scene)
    with bpy.context.temp_override(scene=scene):
        assert bpy.ops.blade.simulate_again() == {"FINISHED"}
    assert not live_run.is_kept(scene) and not panel.poll(bpy.context)


def test_undoing_simulate_again_brings_the_kept_run_back():
    scene, live = live_stay()
    scene.frame_set(50)
    bpy.ops.ed.undo_push(message="Before")
    with bpy.context.temp_override(scene=scene):
        bpy.ops.blade.simulate_again()
    bpy.ops.ed.undo_push(message=live_run_panel.BLADE_OT_simulate_again.bl_label)
    assert bpy.ops.ed.undo() == {"FINISHED"}
    scene = bpy.context.scene  # undo replaced it
    assert live_run.kept_frames(scene) == (1, LAST)
    assert gap(live, poses(scene, range(1, LAST + 1))) < TOLERANCE


def test_a_cut_before_the_first_step_keeps_nothing():
    """Pieces that join before Bullet's first step replay as they play: the cache stays Blender's, edits re-simulate."""
    scene = stack_scene()
    scene.frame_set(1)
    cut_the_stack(scene, slicing.SliceOptions())
    first = poses(scene, range(2, 31))
    assert not live_run.is_kept(scene)
    assert not scene.rigidbody_world.point_cache.is_baked
    assert gap(first, poses(scene, range(1, 31))) < TOLERANCE  # a replay is the run that played
    scene.rigidbody_world.time_scale = 0.5  # an edit resets the cache: it is simulated again
    scene.frame_set(1)
    assert gap(first, poses(scene, range(2, 31))) > TOLERANCE
