"""The AI2-THOR adapter against a fake controller that behaves as ai2thor 5.0.0 does, and, where the
installed ``ai2thor`` package can tell without Unity, against the package itself."""

import inspect
import sys
import types

import numpy as np
import pytest

from fake_ai2thor import FakeController
from palop.envs import check_env, make
from palop.envs.ai2thor import AI2ThorEnv, resolve_platform
from palop.errors import ConfigError, MissingDependencyError, UnknownNameError

try:
    import ai2thor.controller as real_controller
    import ai2thor.platform as real_platform
    import ai2thor.server as real_server
except ImportError:  # the extra is not installed
    real_controller = real_platform = real_server = None
needs_ai2thor = pytest.mark.skipif(
    real_controller is None, reason="the ai2thor package is not installed (pip install 'palop[ai2thor]')"
)
W = 96


@pytest.fixture()
def thor(monkeypatch):
    """`from ai2thor.controller import Controller` gives the fake; ai2thor.platform is the real one when
    installed (else a stand-in with its four names)."""
    made = []

    def controller(**kw):
        made.append(kw)
        return FakeController(**kw)

    pkg = types.ModuleType("ai2thor")
    mod = types.ModuleType("ai2thor.controller")
    mod.Controller = controller
    if real_platform is not None:
        plat = real_platform
    else:
        plat = types.ModuleType("ai2thor.platform")
        plat.STR_PLATFORM_MAP = {
            n: type(n, (), {"name": classmethod(lambda c: c.__name__)})
            for n in ("CloudRendering", "Linux64", "OSXIntel64", "WebGL")
        }
    monkeypatch.setitem(sys.modules, "ai2thor", pkg)
    monkeypatch.setitem(sys.modules, "ai2thor.controller", mod)
    monkeypatch.setitem(sys.modules, "ai2thor.platform", plat)
    return made


def _env(**kw):
    return AI2ThorEnv("FloorPlan26", width=W, height=W, **kw)


def test_the_adapter_starts_where_the_old_settings_failed(thor):
    """Point 1: rotateStepDegrees=30 needs snapToGrid=False; the fake's Initialize refuses it otherwise."""
    with pytest.raises(ValueError, match="snapToGrid"):
        FakeController(rotateStepDegrees=30)  # AI2-THOR's default snapToGrid=True
    env = _env()
    env.reset()
    assert thor[0]["snapToGrid"] is False and thor[0]["rotateStepDegrees"] == 30
    o = env.step("RotateRight")
    assert o.success and o.pose[2] == pytest.approx((env.reset().pose[2] - 30) % 360)
    with pytest.raises(ConfigError, match="snapToGrid"):
        _env(snapToGrid=True)  # said at once, not by a failed start


def test_check_env_on_the_fake(thor):
    check_env(_env())


def test_filling_needs_a_liquid_and_the_binding_sends_one(thor):
    """Point 2."""
    env = _env()
    env.reset()
    bowl = next(g["objectId"] for g in env.ground_truth() if g["objectType"] == "bowl")
    env.set_properties(bowl, {"filled": False})
    o = env.step({"action": "FillObjectWithLiquid", "objectId": bowl, "forceAction": True})
    assert not o.success and "Missing Liquid" in o.error
    assert env.step({**env.binding["fill"], "objectId": bowl, "forceAction": True}).success
    assert env.object_properties(env.event.metadata["objects"].index(
        next(m for m in env.event.metadata["objects"] if m["objectId"] == bowl)))[1]["filled"] is True


def test_ground_truth_lists_only_the_properties_an_object_has(thor):
    """Point 3: all four keys on every object; the flags decide."""
    env = _env()
    env.reset()
    md = env.event.metadata["objects"]
    assert all({"isOpen", "isToggled", "isDirty", "isFilledWithLiquid"} <= set(m) for m in md)
    gt = {g["objectType"]: g["properties"] for g in env.ground_truth()}
    assert gt["fridge"] == {"is_open": False}
    assert gt["mug"] == {"dirty": True, "filled": False}
    assert gt["desklamp"] == {"toggled": False}
    assert gt["countertop"] == {} and gt["sidetable"] == {}


def test_a_malformed_action_is_a_failed_observation(thor):
    """Point 4: the Controller raises ValueError (InvalidArgument here); the adapter does not let it escape."""
    c = FakeController(width=W, height=W, snapToGrid=False)
    with pytest.raises(ValueError):
        c.step(action="Fly")
    with pytest.raises(ValueError):
        c.step(action="OpenObject")  # MissingArguments
    env = _env()
    env.reset()
    fridge = env.ground_truth()[0]["objectId"]
    o = env.step({"action": "OpenObject", "objectId": fridge, "speed": 3})
    assert o.success is False and "unexpected argument" in o.error
    o = env.step({"action": "Teleport", "horizon": 90})  # beyond the camera's limit: an ordinary failure
    assert o.success is False
    with pytest.raises(ConfigError):
        env.step("Fly")  # a name the adapter does not know is the caller's error


def test_opening_an_open_object_succeeds_and_the_state_tells_the_value(thor):
    """Point 5: no "already" answer for OpenObject; toggling on what is on still answers "already"."""
    env = _env()
    env.reset()
    fridge, lamp = (next(g["objectId"] for g in env.ground_truth() if g["objectType"] == t) for t in ("fridge", "desklamp"))
    assert env.step({"action": "OpenObject", "objectId": fridge, "forceAction": True}).success
    o = env.step({"action": "OpenObject", "objectId": fridge, "forceAction": True})
    assert o.success and not o.error
    env.set_properties(lamp, {"toggled": True})
    o = env.step({"action": "ToggleObjectOn", "objectId": lamp, "forceAction": True})
    assert not o.success and "already" in o.error


def test_teleport_converts_a_yaw_with_or_without_a_position(thor):
    """Point 6: palop's yaw (counter-clockwise from +x) becomes Unity's rotation.y = 90 - yaw."""
    env = _env()
    env.reset()
    o = env.step({"action": "Teleport", "position": {"x": 0.0, "y": 0.0}, "rotation": 90.0, "horizon": 0})
    assert o.success and o.pose[2] == pytest.approx(90.0) and env.event.metadata["agent"]["rotation"]["y"] == 0
    o = env.step({"action": "Teleport", "rotation": 180.0})
    assert o.success and o.pose[2] == pytest.approx(180.0)
    assert env.event.metadata["agent"]["rotation"]["y"] == pytest.approx(270.0)
    assert (o.pose[0], o.pose[1]) == (0.0, 0.0)


def test_platform_by_name(thor):
    """Point 7: 'CloudRendering' reaches the Controller as ai2thor's class."""
    env = _env(platform="CloudRendering")
    env.reset()
    assert thor[0]["platform"] is sys.modules["ai2thor.platform"].STR_PLATFORM_MAP["CloudRendering"]
    assert env.controller.platform == "CloudRendering"
    with pytest.raises(UnknownNameError, match="CloudRendering"):
        _env(platform="Cloud")


def test_frames_are_read_only_in_ai2thor_and_copied_by_the_adapter(thor):
    env = _env()
    o = env.reset()
    assert not env.event.frame.flags.writeable and not env.event.depth_frame.flags.writeable
    assert o.rgb.flags.writeable and o.depth.flags.writeable
    o.rgb[0, 0] = 0  # the agent may draw on its copy


def test_views_geometry_lands_on_the_object(thor):
    """Segmentation, depth and the pose back-project onto the object's Unity position (x, z) = palop (x, y)."""
    from palop.perception import GroundTruthDetector, backproject

    env = _env()
    env.reset()
    o = env.step({"action": "Teleport", "position": {"x": 0.5, "y": 0.0}, "rotation": 0.0, "horizon": 0})
    d = next(d for d in GroundTruthDetector(min_pixels=5).detect(o) if d.type == "fridge")
    c = np.median(backproject(o.depth, o.K, o.cam_to_world, d.mask), axis=0)
    assert abs(c[0] - 1.75) < 0.2 and abs(c[1]) < 0.2  # the fridge's near face is at x = 1.75


def test_ai2thor_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ai2thor", None)
    monkeypatch.setitem(sys.modules, "ai2thor.controller", None)
    env = make("ai2thor", scene="FloorPlan1")
    with pytest.raises(MissingDependencyError, match="ai2thor"):
        env.reset()


def test_a_controller_that_cannot_start_names_display_and_cloudrendering(thor, monkeypatch):
    def broken(**kw):
        raise RuntimeError("no display")

    monkeypatch.setattr(sys.modules["ai2thor.controller"], "Controller", broken)
    with pytest.raises(MissingDependencyError, match="CloudRendering"):
        _env().reset()


@pytest.mark.parametrize("opened", [False, True], ids=["closed", "open-at-start"])
def test_the_agent_learns_every_pair_on_the_fake(tmp_path, opened):
    """A few hundred iterations: every pair of the room learned, every label right, also when the fridge
    starts open (so its first OpenObject succeeds without telling anything it did not do)."""
    from palop.agent import run_agent
    from palop.config import AgentConfig, EnvConfig, RunConfig

    c = FakeController(width=W, height=W, snapToGrid=False, rotateStepDegrees=30, renderDepthImage=True,
                       renderInstanceSegmentation=True, states={"Fridge": {"isOpen": True}} if opened else None)
    env = AI2ThorEnv("FloorPlan26", controller=c, width=W, height=W)
    cfg = RunConfig(env=EnvConfig("ai2thor", "FloorPlan26"), agent=AgentConfig.short(iterations=800, sufficient=5),
                    classifier="none")
    s = run_agent(cfg, tmp_path / "run", env=env)
    present = {"(fridge, is_open)", "(mug, dirty)", "(mug, filled)", "(desklamp, toggled)", "(bowl, dirty)",
               "(bowl, filled)"}
    assert s["stop"] == "goal" and s["iterations"] < 800
    assert set(s["learned"]) == present, s["pairs"]
    assert s["label_accuracy"] == 1.0 and s["labels_audited"] >= 100


# --- the installed ai2thor package (no Unity needed) ------------------------------------------------
@needs_ai2thor
def test_the_controller_signature_takes_what_the_adapter_passes():
    sig = inspect.signature(real_controller.Controller.__init__)
    assert {"width", "height", "scene", "platform"} <= set(sig.parameters)
    assert any(p.kind is p.VAR_KEYWORD for p in sig.parameters.values())  # the Unity initialization settings
    fake = inspect.signature(FakeController.__init__)
    for name in ("width", "height", "scene", "platform"):
        assert sig.parameters[name].default == fake.parameters[name].default or name in ("width", "height")


@needs_ai2thor
def test_the_platform_map_has_cloudrendering():
    assert resolve_platform("CloudRendering") is real_platform.CloudRendering
    assert set(real_platform.STR_PLATFORM_MAP) == {"CloudRendering", "Linux64", "OSXIntel64", "WebGL"}


@needs_ai2thor
def test_step_raises_for_the_error_codes_and_converts_a_float_rotation():
    src = inspect.getsource(real_controller.Controller.step)
    for code in ("InvalidAction", "MissingArguments", "AmbiguousAction", "InvalidArgument"):
        assert f'"{code}"' in src
    assert "raise ValueError" in src and 'dict(y=rotation)' in src


@needs_ai2thor
def test_the_fakes_events_decode_as_ai2thors_do():
    """The fake's metadata and image bytes, read by ai2thor's own Event, give the same frames and colours."""
    c = FakeController(width=W, height=W, snapToGrid=False, renderDepthImage=True, renderInstanceSegmentation=True)
    ev = c.step(action="Teleport", position={"x": 0.5, "y": 0.9, "z": 0.0}, rotation={"y": 90.0}, horizon=0)
    rgb, depth, seg, _, _ = c._render()
    real = real_server.Event(dict(ev.metadata))
    real.add_image(np.flip(rgb, 0).tobytes())
    real.add_image_ids(np.flip(seg, 0).tobytes())
    assert not real.frame.flags.writeable and not ev.frame.flags.writeable
    assert np.array_equal(real.frame, ev.frame) and np.array_equal(real.instance_segmentation_frame, ev.instance_segmentation_frame)
    assert real.color_to_object_id == ev.color_to_object_id and len(real.color_to_object_id) == len(c.objects)
    assert bool(real) is True
