"""The real world: a camera, any Detector, and a person who carries out the actions.

As in the paper's Pepper runs, the agent asks a person to manipulate an object ("Please open the
book, then press Enter"), waits, records the confirmation, and collects positives and negatives
around each manipulation. Frames come from an OpenCV camera (a device index), a video file, or a
folder of images (for tests and for replaying a session); answers come from the keyboard or from a
script. Speech uses ``espeak`` / ``say`` when present.

``CameraEnv`` satisfies the Environment interface: every action is a request to the person (move
the camera, open the book, ...), and the person's answer is the action's success.
``collect_with_person`` is the paper's real-world protocol: for each pair and object, N positives
after the person sets the property, N negatives after they unset it.
"""

from __future__ import annotations

import shutil
import subprocess
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import ConfigError, MissingDependencyError
from .base import NAVIGATION, Action, Environment, Observation
from .bindings import HOUSEHOLD_BINDING

__all__ = [
    "CameraEnv",
    "FrameSource",
    "ScriptedPerson",
    "KeyboardPerson",
    "AnnotationDetector",
    "collect_with_person",
    "REQUESTS",
]

REQUESTS = {
    "OpenObject": "open",
    "CloseObject": "close",
    "ToggleObjectOn": "turn on",
    "ToggleObjectOff": "turn off",
    "DirtyObject": "make dirty",
    "CleanObject": "clean",
    "FillObjectWithLiquid": "fill",
    "EmptyLiquidFromObject": "empty",
    "MoveAhead": "move the camera a step ahead",
    "MoveBack": "move the camera a step back",
    "MoveLeft": "move the camera a step left",
    "MoveRight": "move the camera a step right",
    "RotateLeft": "turn the camera left",
    "RotateRight": "turn the camera right",
    "LookUp": "tilt the camera up",
    "LookDown": "tilt the camera down",
}


class FrameSource:
    """Frames from a folder of images (sorted), a video file, or a camera device index."""

    def __init__(self, source: str | int | Path, loop: bool = True) -> None:
        self.source, self.loop = source, loop
        self.files: list[Path] = []
        self.cap = None
        self.i = 0
        p = Path(str(source))
        if isinstance(source, int) or str(source).isdigit() or (p.exists() and p.is_file()):
            try:
                import cv2
            except ImportError as e:
                raise MissingDependencyError(
                    "a camera or a video file needs OpenCV: pip install opencv-python-headless"
                ) from e
            self.cap = cv2.VideoCapture(int(str(source)) if str(source).isdigit() else str(p))
            if not self.cap.isOpened():
                raise ConfigError(f"cannot open camera or video {source!r}")
        elif p.is_dir():
            self.files = sorted(f for f in p.iterdir() if f.suffix.lower() in (".png", ".jpg", ".jpeg"))
            if not self.files:
                raise ConfigError(f"no images (.png, .jpg) in {p}")
        else:
            raise ConfigError(f"{source!r} is not a folder of images, a video file or a camera index")

    def name(self) -> str:
        """A name for the current frame (the image file's name, or its index)."""
        return self.files[(self.i - 1) % len(self.files)].name if self.files else f"frame{self.i}"

    def read(self) -> np.ndarray:
        """The next frame as RGB (a folder loops when ``loop``)."""
        if self.files:
            if self.i >= len(self.files) and not self.loop:
                raise ConfigError("the image folder has no more frames")
            from PIL import Image

            f = self.files[self.i % len(self.files)]
            self.i += 1
            return np.asarray(Image.open(f).convert("RGB"))
        import cv2

        assert self.cap is not None
        ok, frame = self.cap.read()
        if not ok:
            raise ConfigError(f"no frame from {self.source!r}")
        self.i += 1
        return cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)

    def close(self) -> None:
        if self.cap is not None:
            self.cap.release()
            self.cap = None


class KeyboardPerson:
    """Asks on the terminal (and aloud where a speech program exists); Enter or 'y' is yes."""

    def __init__(self, speak: bool = True, input_fn: Callable[[str], str] = input) -> None:
        self.input = input_fn
        self.say = (shutil.which("espeak") or shutil.which("say")) if speak else None

    def ask(self, text: str) -> tuple[bool, str]:
        """Ask the person at the keyboard to carry out a request; their answer is the outcome."""
        if self.say:
            subprocess.run([self.say, text], check=False, capture_output=True)
        ans = self.input(f"{text}, then press Enter (n if you cannot): ").strip().lower()
        return ans in ("", "y", "yes"), ans


class ScriptedPerson:
    """Answers from a list, or a function of the request (tests, replays): True/'y' done, False/'n'
    declined; yes once the list runs out. Records every request."""

    def __init__(self, answers: list | Callable[[str], object] | None = None) -> None:
        self.fn = answers if callable(answers) else None
        self.answers = [] if callable(answers) else list(answers or [])
        self.asked: list[str] = []

    def ask(self, text: str) -> tuple[bool, str]:
        """The next scripted answer (tests and replays)."""
        self.asked.append(text)
        a = self.fn(text) if self.fn else (self.answers.pop(0) if self.answers else True)
        ok = a is True or str(a).lower() in ("", "y", "yes", "true")
        return ok, str(a)


class AnnotationDetector:
    """A Detector from an annotation file: ``{"IMAGE_NAME": [[type, x0, y0, x1, y1], ...]}`` (tests, replays)."""

    name = "annotations"

    def __init__(self, path: Path, source: FrameSource) -> None:
        import json

        try:
            self.ann = json.loads(Path(path).read_text())
        except FileNotFoundError as e:
            raise ConfigError(f"no annotation file {path}") from e
        self.source = source

    def detect(self, obs):
        from ..perception.detector import Detection

        h, w = obs.rgb.shape[:2]
        out = []
        for t, x0, y0, x1, y1 in self.ann.get(self.source.name(), []):
            m = np.zeros((h, w), bool)
            m[int(y0) : int(y1), int(x0) : int(x1)] = True
            out.append(Detection(t, (int(x0), int(y0), int(x1), int(y1)), m, 1.0, None))
        return out


class CameraEnv(Environment):
    """Every action is a request to a person; the frame after it is the observation."""

    actions = tuple(REQUESTS) + ("Pass",)
    binding = {k: {"action": v["action"]} for k, v in HOUSEHOLD_BINDING.items()}  # a person needs no liquid named
    domain = "household"

    def __init__(
        self, source: str | int | Path = 0, person=None, fov: float = 60.0, names: dict[str, str] | None = None
    ) -> None:
        self.frames = FrameSource(source)
        self.person = person or KeyboardPerson()
        self.fov = fov
        self.names = names or {}  # objectId -> how to call it ("the red book")
        self._step = 0
        self.log: list[dict] = []

    def _obs(self, action: str, ok: bool, err: str) -> Observation:
        rgb = self.frames.read()
        h, w = rgb.shape[:2]
        f = (w / 2) / np.tan(np.radians(self.fov) / 2)
        K = np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])
        return Observation(rgb, None, None, K, np.eye(4), (0.0, 0.0, 0.0, 0.0), action, ok, err, self._step)

    def reset(self, seed: int = 0, scene: str | None = None) -> Observation:
        self._step = 0
        if self.frames.files:  # a recorded session starts again from its first frame
            self.frames.i = 0
        return self._obs("Reset", True, "")

    def step(self, action: Action | str) -> Observation:
        a = {"action": action} if isinstance(action, str) else dict(action)
        name = a.pop("action", None)
        if name not in self.actions:
            raise ConfigError(f"unknown action {name!r}; actions: {', '.join(self.actions)}")
        self._step += 1
        if name == "Pass":
            return self._obs(name, True, "")
        what = REQUESTS[name]
        if name in NAVIGATION:
            text = f"Please {what}"
        else:
            oid = a.get("objectId")
            if oid is None:
                raise ConfigError(f"{name} needs an objectId (the object to ask about)")
            text = f"Please {what} {self.names.get(oid, 'the ' + oid)}"
        ok, ans = self.person.ask(text)
        self.log.append({"step": self._step, "request": text, "done": ok, "answer": ans, "time": time.time()})
        return self._obs(name, ok, "" if ok else f"the person did not ({ans or 'declined'})")

    def ground_truth(self) -> list[dict]:
        return []  # the real world keeps its truth to itself

    def close(self) -> None:
        self.frames.close()


def collect_with_person(
    env: CameraEnv,
    detector,
    dataset,
    pairs: list[tuple[str, str, str]],
    per_value: int = 50,
    run: str = "person",
    progress: Callable[[str], None] | None = None,
) -> dict:
    """The paper's real-world protocol. ``pairs``: (objectId, type, property). For each: ask the person to
    set the property, take ``per_value`` frames, label the crops of that type positive; ask them to
    unset it, take as many, label them negative. Returns counts per (objectId, property)."""
    from ..sim.catalog import ACTIONS

    counts: dict[str, dict[str, int]] = {}
    step = 0
    for oid, t, prop in pairs:
        if prop not in ACTIONS:
            raise ConfigError(f"unknown property {prop!r} (known: {', '.join(ACTIONS)})")
        c = counts.setdefault(f"{oid}:{prop}", {"positive": 0, "negative": 0, "declined": 0})
        for value, act in ((True, ACTIONS[prop][0]), (False, ACTIONS[prop][1])):
            obs = env.step({"action": act, "objectId": oid})
            if not obs.success:
                c["declined"] += 1
                continue
            for _ in range(per_value):
                step += 1
                dets = [d for d in detector.detect(obs) if d.type == t]
                if dets:
                    d = max(dets, key=lambda d: d.score)
                    x0, y0, x1, y1 = d.box
                    dataset.add(
                        run=run,
                        scene="real",
                        segment=0,
                        step=step,
                        const=oid,
                        type=t,
                        prop=prop,
                        positive=value,
                        crop=obs.rgb[y0:y1, x0:x1],
                        box=d.box,
                        pose=(0, 0, 0, 0),
                        detector=getattr(detector, "name", "detector"),
                        source="person",
                    )
                    c["positive" if value else "negative"] += 1
                obs = env.step("Pass")
            if progress:
                progress(f"{oid} {prop}={value}: {c}")
    return counts
