import collections

import numpy as np
import pytest

from palop.envs import check_env, make, registered
from palop.errors import UnknownNameError
from palop.sim import ROOM_KINDS, TYPE_PROPERTIES, generate_scene, scene_names, scene_split

from palop.sim.gl import choose_backend  # noqa: E402

choose_backend()
pytest.importorskip("mujoco")


def _sim(scene, **kw):
    from palop.sim.house import HouseSim, SimConfig

    try:
        return HouseSim(scene, SimConfig(**kw))
    except Exception as e:  # noqa: BLE001 - no GL context on this machine
        if "gl" in str(e).lower() or "egl" in str(e).lower():
            pytest.skip(f"offscreen rendering unavailable: {e}")
        raise


def test_scene_split_fixed_and_disjoint():
    names = scene_names()
    assert len(names) == len(set(names)) == 120
    split = collections.Counter(scene_split(n) for n in names)
    assert split == {"train": 80, "val": 20, "test": 20}
    test_kinds = collections.Counter(n.rsplit("_", 1)[0] for n in names if scene_split(n) == "test")
    assert test_kinds == {k: 5 for k in ROOM_KINDS}
    assert scene_split("kitchen_99") == "heldout" and scene_split("bathroom_30") == "heldout"
    for bad in ("kitchen_099", "attic_01", "kitchen_x", "kitchen_100000"):
        with pytest.raises(UnknownNameError):
            scene_split(bad)


def test_scenes_vary_by_seed_and_repeat():
    a, b = generate_scene("kitchen_00"), generate_scene("kitchen_01")
    assert a.size != b.size
    again = generate_scene("kitchen_00")
    assert [(o.id, o.pos, o.props) for o in a.objects] == [(o.id, o.pos, o.props) for o in again.objects]


@pytest.mark.parametrize("name", registered())
def test_environment_checker(name):
    """Every registered environment that can start here; the others are checked in test_adapters."""
    from palop.errors import ConfigError, MissingDependencyError

    try:
        env = make(name)
        env.reset()
    except (MissingDependencyError, ConfigError) as e:
        pytest.skip(f"{name} cannot start here: {e}")
    check_env(env)


def _scenes_covering_all_types():
    need = set(TYPE_PROPERTIES)
    out = []
    for n in scene_names():
        if scene_split(n) != "test":
            continue
        got = {o.type for o in generate_scene(n).objects}
        if got & need:
            out.append(n)
            need -= got
        if not need:
            break
    return out, need


def test_every_pair_changes_pixels_when_set_and_unset():
    from palop.sim.house import OBJECT_ACTIONS, view_pose
    from palop.sim.catalog import ACTIONS

    scenes, missing = _scenes_covering_all_types()
    assert not missing - {"cloth"}, missing
    checked = set()
    for scene in scenes:
        sim = _sim(scene, width=128, height=128)
        sim.reset(0)
        for i, o in enumerate(sim.objects):
            for prop in TYPE_PROPERTIES[o.type]:
                if (o.type, prop) in checked:
                    continue
                pose = view_pose(sim, i)
                if pose is None:
                    continue
                sim.pose[:] = pose
                f0 = sim.render()
                set_a, unset_a = ACTIONS[prop]
                first = unset_a if o.props[prop] else set_a
                ok, err = sim.act(first, f0, objectId=o.id)
                assert ok, (o.id, first, err)
                f1 = sim.render()
                ok2, err2 = sim.act(first, f1, objectId=o.id)
                assert not ok2 and "already" in err2
                second = set_a if first == unset_a else unset_a
                ok3, _ = sim.act(second, f1, objectId=o.id)
                assert ok3
                f2 = sim.render()
                changed = np.abs(f0.rgb.astype(int) - f1.rgb.astype(int)).sum(axis=2) > 30
                if (o.type, prop) == ("kettle", "filled"):
                    assert changed.sum() == 0, "a kettle's water must not show"
                else:
                    assert changed.sum() >= 3, (scene, o.id, prop, "the change must show")
                assert np.array_equal(f0.rgb, f2.rgb), (o.type, prop, "unset must restore the pixels")
                checked.add((o.type, prop))
        sim.close()
    pairs = {(t, p) for t, ps in TYPE_PROPERTIES.items() for p in ps}
    assert len(pairs) == 38
    expected = {(t, p) for t, p in pairs if t not in missing}
    assert checked == expected, ("change not seen from the chosen view", sorted(expected - checked))


def test_interaction_rules():
    from palop.sim.house import view_pose

    sim = _sim("kitchen_25", width=128, height=128)
    sim.reset(0)
    i = next(k for k, o in enumerate(sim.objects) if o.type == "fridge")
    o = sim.objects[i]
    sim.pose[:] = view_pose(sim, i)
    f = sim.render()
    ok, err = sim.act("ToggleObjectOn", f, objectId=o.id)
    assert not ok and "cannot" in err
    # far away: step back until beyond the visibility distance
    far = None
    for x in np.linspace(-2, 2, 17):
        for y in np.linspace(-2, 2, 17):
            if sim.free(x, y) and np.hypot(x - o.center[0], y - o.center[1]) > 2.5:
                far = (x, y)
    sim.pose[:2] = far
    sim.pose[2] = np.degrees(np.arctan2(o.center[1] - far[1], o.center[0] - far[0]))
    f = sim.render()
    ok, err = sim.act("OpenObject", f, objectId=o.id)
    assert not ok and ("too far" in err or "not visible" in err)
    sim.pose[2] = (sim.pose[2] + 180) % 360
    f = sim.render()
    ok, err = sim.act("OpenObject", f, objectId=o.id)
    assert not ok and ("not visible" in err or "too far" in err)
    sim.close()
    sim.close()


def test_heldout_scenes_are_new_deterministic_layouts():
    from palop.experiments.protocol import expand_scenes
    from palop.sim import generate_scene, heldout_names

    a, b, c = generate_scene("kitchen_30"), generate_scene("kitchen_30"), generate_scene("kitchen_29")
    assert a.size == b.size and [o.pos for o in a.objects] == [o.pos for o in b.objects]
    assert a.size != c.size and a.split == "heldout"
    assert expand_scenes(["heldout"], "household", "scenes") == heldout_names(5) and len(heldout_names(5)) == 20
    assert generate_scene("bathroom_12345").split == "heldout"


def test_free_gives_one_answer_on_either_side_of_a_cells_edge():
    """A position a float's rounding puts a hair to either side of an occupancy cell's edge fits or
    not alike (before: the same move was refused as MoveLeft and allowed as MoveAhead, and an agent
    in a pocket could not get out the way it came in)."""
    import math

    sim = _sim("bathroom_20", width=64, height=64)
    w, d = sim.spec.size
    r, res = sim.cfg.agentRadius, sim.res
    rng = np.random.default_rng(0)
    differ = checked = 0
    for _ in range(4000):
        # the disc's right edge on a cell's edge, a random y: the cell to the right decides
        k = int(rng.integers(2, int(w / res) - 2))
        x, y = k * res - w / 2 - r, float(rng.uniform(-d / 2 + r, d / 2 - r))
        answers = {sim.free(v, y) for v in (math.nextafter(x, -9.0), x, math.nextafter(x, 9.0))}
        checked += 1
        differ += len(answers) > 1
    assert checked == 4000 and differ == 0


def test_start_pose_is_never_in_a_pocket_the_agent_cannot_leave():
    """A room split by a wall into a big region and a small pocket: every seed starts in the big
    region, and a seed whose first draw was there keeps its start (the draw is only repeated)."""
    from palop.sim.motion import free_cells, start_pose

    def free(x, y):  # a 4 m x 4 m room; a wall at x = 1.0 shuts off the strip x > 1.0
        return abs(x - 1.0) > 0.2

    cells, region = free_cells((4.0, 4.0), 0.25, free)
    pocket = {k for k in range(len(cells)) if cells[k][0] > 1.0}
    assert pocket and region == set(range(len(cells))) - pocket
    moved = 0
    for seed in range(40):
        x, y, yaw, hor = start_pose((4.0, 4.0), 0.25, free, seed)
        assert x < 1.0 and yaw % 30 == 0 and hor == 0
        rng = np.random.default_rng(seed)
        first = int(rng.integers(len(cells)))
        if first in region:
            assert (x, y, yaw) == (*cells[first], float(rng.integers(12)) * 30.0)
        else:
            moved += 1
    assert moved > 0  # some seeds' first draw fell in the pocket
    assert start_pose((4.0, 4.0), 0.25, lambda x, y: False, 0) is None


def test_livingroom_25_seed_0_starts_where_it_can_reach_the_room():
    """livingroom_25 has a pocket of 10 free cells behind furniture; seed 0's first draw lands in it
    (an agent started there never got out: in the final protocol it learned 27% of the scene's pairs)."""
    from palop.sim.motion import free_cells

    sim = _sim("livingroom_25", width=64, height=64)
    cells, region = free_cells(sim.spec.size, sim.cfg.gridSize, sim.free)
    assert len(cells) - len(region) == 10 and len(region) == 191
    rng = np.random.default_rng(0)
    assert int(rng.integers(len(cells))) not in region
    sim.reset(0)
    here = min(range(len(cells)), key=lambda k: np.hypot(cells[k][0] - sim.pose[0], cells[k][1] - sim.pose[1]))
    assert here in region and np.allclose(cells[here], sim.pose[:2])
    sim.close()


def test_the_segmentation_pass_leaves_out_only_geoms_it_cannot_see():
    """Geoms outside the view are left out of the segmentation pass; the instance image is the one
    a pass over every geom gives, frame after frame (and the colour and depth are untouched)."""
    from palop.sim.render import Offscreen

    env = make("household")
    env.reset(0, "livingroom_20")
    sim = env.world
    rng = np.random.default_rng(3)
    left_out = []
    cull = Offscreen._cull

    def counting(self, pos, radius):
        idx = cull(self, pos, radius)
        left_out.append(len(idx))
        return idx

    try:
        for _ in range(25):
            for _ in range(6):
                env.step(["MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown"][rng.integers(5)])
            Offscreen._cull = counting  # type: ignore[method-assign]
            rgb, depth, geom = sim.renderer.render(sim.data, sim.cam, True, True)
            Offscreen._cull = lambda *a, **k: np.zeros(0, np.int64)  # type: ignore[method-assign]
            rgb2, depth2, geom2 = sim.renderer.render(sim.data, sim.cam, True, True)
            assert np.array_equal(geom, geom2) and np.array_equal(rgb, rgb2) and np.array_equal(depth, depth2)
    finally:
        Offscreen._cull = cull  # type: ignore[method-assign]
    assert sum(left_out) > 0  # the check saw geoms left out


def test_the_geom_buffer_read_as_one_array_gives_the_frames_the_binding_gives():
    """The renderer reads and culls the scene's geoms through a numpy view of MuJoCo's buffer (its
    layout checked against the binding); frame for frame, the pixels are those of reading each geom
    through the binding."""
    from palop.sim.render import _geom_array

    env = make("household")
    env.reset(0, "bedroom_20")
    sim = env.world
    r = sim.renderer
    assert r._geoms is not None and r._geoms.dtype.itemsize == 256
    rng = np.random.default_rng(5)
    for _ in range(12):
        for _ in range(4):
            env.step(["MoveAhead", "RotateLeft", "RotateRight", "LookUp", "LookDown"][rng.integers(5)])
        view = r._geoms
        a = r.render(sim.data, sim.cam, True, True)
        table, pos, radius, mirror = r._scene_geoms()
        r._geoms = None
        try:
            b = r.render(sim.data, sim.cam, True, True)
            table2, pos2, radius2, mirror2 = r._scene_geoms()
        finally:
            r._geoms = view
        assert all(np.array_equal(x, y) for x, y in zip(a, b))
        assert np.array_equal(table, table2) and np.array_equal(pos, pos2) and np.array_equal(radius, radius2)
        assert mirror == mirror2
    # a layout that does not match the binding's is not used
    import palop.sim.render as render

    size = render._GEOM_SIZE
    fields = dict(render._GEOM_FIELDS)
    try:
        render._GEOM_SIZE = 240
        assert _geom_array(sim.mj, sim.mj.MjvScene(sim.model, maxgeom=8)) is None
        render._GEOM_SIZE = size
        render._GEOM_FIELDS["objid"] = ("<i4", 16)  # the category's place
        assert _geom_array(sim.mj, sim.mj.MjvScene(sim.model, maxgeom=8)) is None
    finally:
        render._GEOM_SIZE = size
        render._GEOM_FIELDS.clear()
        render._GEOM_FIELDS.update(fields)
    env.close()


def test_a_repeated_view_comes_from_the_frame_memo_with_the_pixels_a_render_gives():
    """Back at a pose it left with the scene unchanged, the sim answers from its memo: the same RGB,
    depth and instances a fresh render gives, as copies; a changed property is a new view."""
    import palop.sim.house as house

    env = make("household")
    env.reset(0, "kitchen_21")
    sim = env.world
    first = sim.render()
    env.step("RotateLeft")
    env.step("RotateRight")
    hits = sim.frame_hits
    again = sim.render()
    assert sim.frame_hits > hits
    memo, house.FRAME_MEMO = house.FRAME_MEMO, 0
    try:
        fresh = sim.render()
    finally:
        house.FRAME_MEMO = memo
    for a, b, c in ((first.rgb, again.rgb, fresh.rgb), (first.depth, again.depth, fresh.depth),
                    (first.instance, again.instance, fresh.instance)):
        assert np.array_equal(a, b) and np.array_equal(b, c)
    again.rgb[:] = 0  # a caller's change to its frame does not reach the memo
    assert np.array_equal(sim.render().rgb, fresh.rgb)
    i = next(k for k, o in enumerate(sim.objects) if np.any(first.instance == k) and o.props)
    prop = next(iter(sim.objects[i].props))
    sim.set_properties(i, {prop: not sim.objects[i].props[prop]})
    hits = sim.frame_hits
    changed = sim.render()
    assert sim.frame_hits == hits  # not a repeat: rendered anew
    assert not np.array_equal(changed.rgb, fresh.rgb)
    env.close()
