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
    with pytest.raises(RuntimeError, match="snapToGrid"):
        FakeController(rotateStepDegrees=30)  # AI2-THOR's default snapToGrid=True: Initialize refuses it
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
    assert len(env.event.metadata["colors"]) > len(md)  # object classes and structures have colours too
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


@pytest.mark.parametrize("raised, kind", [
    # controller.py find_build: no build of that commit for this machine (a ValueError)
    (ValueError("Invalid commit_id: 5ca1ab1e - no build exists for arch=Linux platforms=Linux64"), MissingDependencyError),
    # controller.py: every platform failed validation (a plain Exception)
    (Exception("Platform Linux64 failed validation with the following errors: No valid X display found"),
     MissingDependencyError),
    (RuntimeError("`nvidia-smi` failed to run. To use CloudRendering, please ensure you have nvidia GPUs installed."),
     MissingDependencyError),
    (TimeoutError("Error encountered when running action Initialize in scene FloorPlan26."), MissingDependencyError),
    # Controller.reset steps Initialize with raise_for_failure: Unity's refusal of a setting
    (RuntimeError("fov must be set to (0, 180) noninclusive, got 200"), ConfigError),
    (ValueError("Scene 'FloorPlan999' not contained in build (scene names are case sensitive)."), ConfigError),
])
def test_a_failed_start_is_classified_as_ai2thor_raises_it(thor, monkeypatch, raised, kind):
    """Point 3: a refused Initialize (RuntimeError) is the settings; a missing build (ValueError from
    find_build) or a machine that cannot run Unity is a missing dependency."""
    def broken(**kw):
        raise raised

    monkeypatch.setattr(sys.modules["ai2thor.controller"], "Controller", broken)
    with pytest.raises(kind) as e:
        _env().reset()
    assert type(e.value) is kind or issubclass(type(e.value), kind)
    if kind is MissingDependencyError:
        assert "CloudRendering" in str(e.value)
    else:
        assert "--env-option" in str(e.value) or "refused to start" in str(e.value)


def test_the_fakes_initialize_refuses_as_unity_does(thor):
    """Initialize's own rules (BaseFPSAgentController.Initialize): fieldOfView in (0, 180), gridSize in
    (0, 5], rotations on the grid in steps of 90; the refusal reaches the adapter as a settings error."""
    for kw in ({"fieldOfView": 180}, {"gridSize": 6.0}, {"fieldOfView": 0}):
        with pytest.raises(RuntimeError):
            FakeController(snapToGrid=False, **kw)
        with pytest.raises(ConfigError, match="refused its settings at Initialize"):
            _env(**kw).reset()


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


def test_a_microwave_must_be_closed_to_turn_on_and_off_to_open(thor):
    """Point 1: the coupled rules, with Unity's messages; set_properties orders its actions so every
    state the microwave can hold is reached, and refuses the one it cannot hold."""
    env = _env(room="kitchen")
    env.reset()
    mw = next(g["objectId"] for g in env.ground_truth() if g["objectType"] == "microwave")
    assert env.step({"action": "OpenObject", "objectId": mw, "forceAction": True}).success
    o = env.step({"action": "ToggleObjectOn", "objectId": mw, "forceAction": True})
    assert not o.success and o.error == "Target must be closed to Toggle On!"
    env.set_properties(mw, {"is_open": False, "toggled": True})  # closes, then turns on
    o = env.step({"action": "OpenObject", "objectId": mw, "forceAction": True})
    assert not o.success and o.error == "Target must be OFF to open!"
    env.set_properties(mw, {"is_open": True, "toggled": False})  # turns off, then opens
    idx = [m["objectId"] for m in env.event.metadata["objects"]].index(mw)
    assert env.object_properties(idx) == ("microwave", {"is_open": True, "toggled": False})
    assert not env.can_hold("microwave", {"is_open": True, "toggled": True}) and env.can_hold("fridge", {"is_open": True})
    with pytest.raises(ConfigError, match="cannot hold"):
        env.set_properties(mw, {"is_open": True, "toggled": True})


def test_ground_truth_on_the_kitchen_draws_only_states_objects_can_hold(thor, tmp_path):
    """G collection on the fake's room with a microwave completes, and no drawn state is one the
    microwave cannot hold (before, the draw {open, on} stopped it)."""
    from palop.evaluate.groundtruth import collect_gt, replay_gt

    counts = collect_gt("FloorPlan26", tmp_path / "G", poses=40, seed=3, env="ai2thor",
                        settings={"room": "kitchen"}, width=W, height=W)
    assert any(k.startswith("microwave:") for k in counts), counts
    r = replay_gt("FloorPlan26", 40, 3, env="ai2thor", settings={"room": "kitchen", "width": W, "height": W})
    mw = next(o["objectId"] for o in r["objects"] if o["objectType"] == "microwave")
    states = {(v[mw]["is_open"], v[mw]["toggled"]) for v in r["values"]}
    assert (True, True) not in states and len(states) == 3  # every other state is drawn


def test_positions_are_pivots_and_the_adapter_uses_the_box_centre(thor):
    """Point 4: the fridge's metadata position is at the floor; ground truth (what G aims at) is its centre."""
    env = _env()
    env.reset()
    md = next(m for m in env.event.metadata["objects"] if m["objectType"] == "Fridge")
    assert md["position"]["y"] == pytest.approx(0.0) and md["axisAlignedBoundingBox"]["center"]["y"] == pytest.approx(0.9)
    g = next(g for g in env.ground_truth() if g["objectType"] == "fridge")
    assert g["position"] == pytest.approx([2.1, 0.0, 0.9])  # palop's (x, y, z): Unity's (x, z, y) of the centre


def test_already_answers_and_thrown_errors_read_as_unity_gives_them(thor):
    """Point 5: filling a filled bowl is "already Filled!", emptying an empty mug "object already empty"
    (both tell the value); an error thrown inside Unity loses its " trace: ..." in the adapter."""
    env = _env()
    env.reset()
    bowl, mug = (next(g["objectId"] for g in env.ground_truth() if g["objectType"] == t) for t in ("bowl", "mug"))
    o = env.step({**env.binding["fill"], "objectId": bowl, "forceAction": True})
    assert not o.success and "already Filled!" in o.error
    o = env.step({**env.binding["empty"], "objectId": mug, "forceAction": True})
    assert not o.success and "already empty" in o.error
    ev = env.controller.step(action="OpenObject", objectId="Nope|1")
    assert " trace: " in ev.metadata["errorMessage"]
    o = env.step({"action": "OpenObject", "objectId": "Nope|1"})
    assert not o.success and o.error == "objectId: Nope|1 is not the objectId on any object in the scene!"
    # a ServerAction's unknown keys are ignored, a typed action's refused (ActionDispatcher)
    assert env.step({"action": "LookDown", "speed": 2}).success
    assert env.step({"action": "DirtyObject", "objectId": bowl, "forceAction": True, "speed": 2}).success


def test_the_agent_goes_nearer_on_ai2thors_words(thor):
    """Point 2: "beyond your visibilityDistance" (and the other out-of-reach answers) send the executor
    nearer once, as palop's own "too far" does; an answer that is not about reach does not."""
    import numpy as np

    from palop.agent.executor import Executor
    from palop.pddl.compiler import BaseEffects

    env = _env()
    env.reset()
    assert env.step({"action": "Teleport", "position": {"x": -0.5, "y": 0.0}, "rotation": 0.0, "horizon": 0}).success
    far = env.step({"action": "OpenObject", "x": 0.5, "y": 0.5})  # the fridge, 2.25 m ahead
    words = [far.error,
             "target hit (Mug|1) at (0.5, 0.5) is not currently Visible to Agent",
             "Target object not found within the specified visibility.",
             "Target object is visible but not interactable. It is likely obstructed by some clear object like glass."]
    assert "beyond your visibilityDistance" in words[0] and " trace:" not in words[0]
    mask = np.zeros((8, 8), bool)
    mask[2:5, 3:6] = True
    for error, nearer in [(w, True) for w in words] + [("Target must be OFF to open!", False)]:
        calls: list = []
        answers = [types.SimpleNamespace(success=False, error=error), types.SimpleNamespace(success=True, error="")]
        sighting = types.SimpleNamespace(detection=types.SimpleNamespace(mask=mask))

        def approach(c, rmin=0.5, rmax=1.1, calls=calls):
            calls.append((rmin, rmax))
            return True

        from palop.config import AgentConfig

        agent = types.SimpleNamespace(
            env=env, cfg=AgentConfig(), c=types.SimpleNamespace(close_to="close_to"),
            k=types.SimpleNamespace(set_by_action=lambda *a: None, revert=lambda *a: None, state=set()),
            nav=types.SimpleNamespace(face=lambda c: True, approach=approach), sensed=lambda c: sighting,
            op=lambda action, answers=answers: answers.pop(0), count=lambda what: None)
        ex = Executor.__new__(Executor)
        ex.a, ex.fail_count, ex.tentative = agent, {}, None
        ex.reach_errors = tuple(w.lower() for w in env.reach_errors)
        ex.effects = {"open": BaseEffects(name="open", sets=(("is_open", True),), proximity=False)}
        ex.binding = {"open": {"action": "OpenObject"}}
        out = ex.object_action("open", "fridge_0")
        assert (out == "done, after going nearer") is nearer and ((0.3, 0.8) in calls) is nearer, (error, out)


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
    assert real.color_to_object_id == ev.color_to_object_id
    assert {o["objectId"] for o in c.objects} < set(real.color_to_object_id.values())  # classes, structures too
    assert bool(real) is True
