import json

import numpy as np
import pytest

from palop.envs import check_env, make
from palop.envs.ai2thor import floorplan_split, floorplans
from palop.envs.camera import AnnotationDetector, CameraEnv, ScriptedPerson, collect_with_person
from palop.errors import ConfigError, MissingDependencyError, UnknownNameError


def test_floorplan_split_is_the_papers():
    names = floorplans()
    assert len(names) == 120 and names[0] == "FloorPlan1" and names[-1] == "FloorPlan430"
    split = [floorplan_split(n) for n in names]
    assert split.count("train") == 80 and split.count("val") == 20 and split.count("test") == 20
    assert floorplan_split("FloorPlan426") == "test" and floorplan_split("FloorPlan221") == "val"
    with pytest.raises(UnknownNameError):
        floorplan_split("FloorPlan31")


@pytest.fixture()
def session(tmp_path):
    from PIL import Image

    frames = tmp_path / "frames"
    frames.mkdir()
    ann = {}
    for i in range(6):
        im = np.full((48, 64, 3), 30 * i, np.uint8)
        im[10:30, 20:40] = (200, 50, 50) if i % 2 else (50, 50, 200)
        Image.fromarray(im).save(frames / f"f{i:02d}.png")
        ann[f"f{i:02d}.png"] = [["book", 20, 10, 40, 30]]
    (tmp_path / "ann.json").write_text(json.dumps(ann))
    return frames, tmp_path / "ann.json"


def test_camera_env_asks_a_person(session, tmp_path):
    frames, ann = session
    person = ScriptedPerson(lambda text: "no_such_object" not in text)  # a person cannot open what is not there
    env = CameraEnv(frames, person=person, names={"book_0": "the red book"})
    check_env(env, walls=False)
    env = CameraEnv(frames, person=ScriptedPerson(["y", "n"]), names={"book_0": "the red book"})
    env.reset()
    o = env.step({"action": "OpenObject", "objectId": "book_0"})
    assert o.success and env.person.asked[-1] == "Please open the red book"
    o = env.step({"action": "CloseObject", "objectId": "book_0"})
    assert not o.success and "did not" in o.error
    with pytest.raises(ConfigError):
        env.step("OpenObject")
    with pytest.raises(ConfigError):
        CameraEnv(tmp_path / "nowhere")


def test_collect_with_person_labels_around_each_manipulation(session, tmp_path):
    from palop.learn import Dataset

    frames, ann = session
    env = CameraEnv(frames, person=ScriptedPerson())
    env.reset()
    det = AnnotationDetector(ann, env.frames)
    ds = Dataset.open(tmp_path / "ds")
    counts = collect_with_person(env, det, ds, [("book_0", "book", "is_open")], per_value=5)
    assert counts["book_0:is_open"] == {"positive": 5, "negative": 5, "declined": 0}
    assert ds.count("book", "is_open", True) == 5 and ds.count("book", "is_open", False) == 5
    assert env.person.asked == ["Please open the book_0", "Please close the book_0"]
    ds.close()
