import pytest

bpy = pytest.importorskip("bpy")

from blade_slice.core.motion.time_ramp import ramp_value  # noqa: E402
from blade_slice.physics import rigid_bodies, slow_motion  # noqa: E402

# A replay of keyed slow motion lands where the first run did (the handler sets the keyed time scale).
REPLAY_TOLERANCE = 1e-4


@pytest.fixture(scope="module", autouse=True)
def registered():
    slow_motion.register()
    yield
    slow_motion.unregister()


@pytest.fixture
def scene():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    rigid_bodies.ensure_rigid_body_world(scene)
    return scene


def falling_box(scene, height=40.0):
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.0, 0.0, height))
    obj = bpy.context.object
    scene.rigidbody_world.collection.objects.link(obj)
    return obj


def time_scales(scene, frames):
    """The world's time scale on each frame, stepping through them in order."""
    values = {}
    for f in frames:
        scene.frame_set(f)
        values[f] = scene.rigidbody_world.time_scale
    return values


def test_unregister_removes_the_settings():
    slow_motion.unregister()
    try:
        assert not hasattr(bpy.types.Scene, "blade_slow_motion")
    finally:
        slow_motion.register()
    assert hasattr(bpy.context.scene, "blade_slow_motion")


def test_time_scale_eases_to_the_target_and_back_frame_by_frame(scene):
    settings = scene.blade_slow_motion
    settings.target_scale, settings.ramp_frames = 0.2, 6
    scene.rigidbody_world.time_scale = 0.8
    scene.frame_set(10)
    assert slow_motion.begin_slow_motion(scene)
    assert (settings.active, settings.begin_frame) == (True, 10)
    assert settings.original_scale == pytest.approx(0.8)
    assert scene.frame_current == 10
    going = time_scales(scene, range(1, 25))
    for f, value in going.items():
        assert value == pytest.approx(ramp_value(0.8, 0.2, 6, f - 10), abs=1e-6), f
    assert slow_motion.end_slow_motion(scene)
    assert not settings.active
    back = time_scales(scene, range(24, 40))
    for f, value in back.items():
        assert value == pytest.approx(ramp_value(0.2, 0.8, 6, f - 24), abs=1e-6), f
    assert rigid_bodies.time_scale_at(scene, 100) == pytest.approx(0.8)


def test_ending_mid_ramp_eases_back_from_where_it_got(scene):
    settings = scene.blade_slow_motion
    settings.ramp_frames = 8
    scene.frame_set(10)
    slow_motion.begin_slow_motion(scene)
    time_scales(scene, range(11, 14))
    reached = ramp_value(1.0, settings.target_scale, 8, 3)
    assert scene.rigidbody_world.time_scale == pytest.approx(reached, abs=1e-6)
    slow_motion.end_slow_motion(scene)
    back = time_scales(scene, range(13, 24))
    for f, value in back.items():
        assert value == pytest.approx(ramp_value(reached, 1.0, 8, f - 13), abs=1e-6), f


def test_slow_motion_off_changes_nothing(scene):
    scene.blade_slow_motion.enabled = False
    scene.rigidbody_world.time_scale = 0.7
    assert not slow_motion.begin_slow_motion(scene)
    assert not slow_motion.end_slow_motion(scene)
    assert scene.animation_data is None
    assert all(value == pytest.approx(0.7) for value in time_scales(scene, range(1, 20)).values())
    assert not scene.blade_slow_motion.active


def test_without_a_world_there_is_nothing_to_slow():
    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    assert not slow_motion.begin_slow_motion(scene)
    assert scene.rigidbody_world is None and not scene.blade_slow_motion.active


def test_slow_motion_slows_the_fall_and_replays(scene):
    box = falling_box(scene)
    settings = scene.blade_slow_motion
    settings.ramp_frames = 4
    heights = {}
    for f in range(1, 31):
        scene.frame_set(f)
        heights[f] = box.matrix_world.translation.z
        if f == 10:
            slow_motion.begin_slow_motion(scene)

    def fall_per_frame_squared(f, k):
        return (2 * heights[f] - heights[f + k] - heights[f - k]) / k**2

    # gravity moves the box g x (frame time x time scale)^2 further each frame
    normal, slowed = fall_per_frame_squared(5, 3), fall_per_frame_squared(24, 4)
    assert normal == pytest.approx(9.81 * rigid_bodies.frame_time(scene) ** 2, rel=0.05)
    assert slowed / normal == pytest.approx(0.1**2, rel=0.2)
    scene.frame_set(1)
    replay = {f: box.matrix_world.translation.z for f in range(1, 31) if scene.frame_set(f) is None}
    assert max(abs(replay[f] - heights[f]) for f in heights) < REPLAY_TOLERANCE


def test_slowing_down_during_a_cached_playback_does_not_jump(scene):
    box = falling_box(scene)
    for f in range(1, 41):  # fills the cache; Bullet ends at frame 40
        scene.frame_set(f)
    scene.frame_set(1)
    for f in range(2, 16):  # read from the cache
        scene.frame_set(f)
    slow_motion.begin_slow_motion(scene)
    replayed = {f: box.matrix_world.translation.z for f in range(16, 30) if scene.frame_set(f) is None}

    bpy.ops.wm.read_factory_settings(use_empty=True)
    scene = bpy.context.scene
    rigid_bodies.ensure_rigid_body_world(scene)
    box = falling_box(scene)
    for f in range(1, 16):
        scene.frame_set(f)
    slow_motion.begin_slow_motion(scene)
    fresh = {f: box.matrix_world.translation.z for f in range(16, 30) if scene.frame_set(f) is None}
    # a stale Bullet would put the box where it was at frame 40, 11 m lower
    assert max(abs(replayed[f] - fresh[f]) for f in fresh) < REPLAY_TOLERANCE


def test_settings_and_slow_motion_survive_save_and_load(scene, tmp_path):
    settings = scene.blade_slow_motion
    settings.target_scale, settings.ramp_frames = 0.25, 5
    settings.start_playback = False
    falling_box(scene)
    scene.frame_set(7)
    slow_motion.begin_slow_motion(scene)
    path = str(tmp_path / "slow.blend")
    bpy.ops.wm.save_as_mainfile(filepath=path)
    bpy.ops.wm.read_factory_settings(use_empty=True)
    assert not bpy.context.scene.blade_slow_motion.active

    bpy.ops.wm.open_mainfile(filepath=path)
    scene = bpy.context.scene
    settings = slow_motion.settings(scene)
    assert settings.active and settings.begin_frame == 7 and not settings.start_playback
    assert (settings.target_scale, settings.ramp_frames) == (pytest.approx(0.25), 5)
    assert settings.original_scale == pytest.approx(1.0)
    for f, value in time_scales(scene, range(1, 16)).items():
        assert value == pytest.approx(ramp_value(1.0, 0.25, 5, f - 7), abs=1e-6), f
    assert slow_motion.end_slow_motion(scene)
    for f, value in time_scales(scene, range(15, 24)).items():
        assert value == pytest.approx(ramp_value(0.25, 1.0, 5, f - 15), abs=1e-6), f


def test_keyed_ramps_replay_the_same_twenty_times_in_twenty(scene):
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0, 0, -0.5))
    ground = bpy.context.object
    ground.scale = (30, 30, 1)
    scene.rigidbody_world.collection.objects.link(ground)
    ground.rigid_body.type = "PASSIVE"
    boxes = [falling_box(scene, 3.0 + k) for k in range(4)]
    for k, box in enumerate(boxes):
        box.location.x, box.rotation_euler = k, (0.3, 0.2, 0.1)

    def run(live: bool):
        world = scene.rigidbody_world
        world.time_scale = world.time_scale  # frees the cache at the start: a replay re-simulates
        path = []
        for f in range(1, 90):
            scene.frame_set(f)
            if live and f == 20:
                slow_motion.begin_slow_motion(scene)
            if live and f == 60:
                slow_motion.end_slow_motion(scene)
            path.append([tuple(box.matrix_world.translation) for box in boxes])
        return path

    first = run(live=True)
    # Without the handler, 2 to 8 replays in 20 were off by 0.1-1 m (bpy 4.2; docs/physics.md).
    for _ in range(20):
        replay = run(live=False)
        assert (
            max(
                abs(a - b)
                for frame_a, frame_b in zip(first, replay)
                for pa, pb in zip(frame_a, frame_b)
                for a, b in zip(pa, pb)
            )
            < REPLAY_TOLERANCE
        )


def test_the_handler_follows_the_keys_and_goes_with_unregister(scene):
    falling_box(scene)
    scene.frame_set(5)
    slow_motion.begin_slow_motion(scene)
    scene.rigidbody_world.time_scale = 0.7  # not the keyed value
    scene.frame_set(6)
    assert scene.rigidbody_world.time_scale == pytest.approx(ramp_value(1.0, 0.1, 8, 1), abs=1e-6)
    slow_motion.unregister()
    try:
        assert not any("follow" in handler.__name__ for handler in bpy.app.handlers.frame_change_pre)
    finally:
        slow_motion.register()
