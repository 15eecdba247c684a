"""Sensing: after each low-level operation, what the agent's state takes from the frame.

The map, the detections joined into anchors, the objects of the planning problem, the latest crop
of each, and the labels of T from the agent's own knowledge (passive labels: every frame in which an
object of known value is seen); after each high-level action, the real counts decide
sufficient_obs, and trained classifiers set beliefs about objects of unknown value. Each function
takes the agent's state (:class:`~palop.agent.state.AgentState`) and changes it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .state import AgentState

__all__ = ["sense", "label", "sense_symbolic", "believe", "expand"]


def sense(a: AgentState, obs) -> None:
    """After each operation: map, detections, anchors, objects, crops, passive labels."""
    k = a.k
    a.nav.sense(obs)
    dets = [d for d in a.detector.detect(obs) if d.type in a.types]
    a.sightings, new = a.anchorer.update(dets, obs, a.n.iteration)
    for keep, drop in a.anchorer.merged:
        t = a.anchorer.by_name(keep.name).type
        if k.merge(keep.name, drop.name, a.n.iteration, keep_type=t):
            a.count("merge reset")
        a.last_crop.pop(drop.name, None)
    for anc in a.anchorer.dropped:  # confirmed once, but not there when looked at again
        if anc.name in k.objects:
            a.count("anchor dropped")
            k.ignore(anc.name)
            k.ignored.discard(anc.name)
    for anc in new:
        k.add_object(anc.name, anc.type)
    for s in a.sightings:
        if s.anchor.name in k.objects:
            x0, y0, x1, y1 = expand(s.detection.box, obs.rgb.shape, 0.1)
            a.last_crop[s.anchor.name] = (a.n.iteration, obs.rgb[y0:y1, x0:x1].copy())
    if a.cfg.label.passive:
        for s in a.sightings:
            label(a, s, "passive")
    if a.frames is not None:
        a.frames.record(a.n.iteration, obs, a.sightings, dets)


def label(a: AgentState, s, source: str, props: list[str] | None = None) -> int:
    """Save crops of a sighted object for each property whose value the agent knows."""
    anc, k = s.anchor, a.k
    if anc.name not in k.objects or anc.name in k.ignored or anc.name == a.x.tentative:
        return 0
    pose = tuple(round(float(v), 3) for v in a.obs.pose)
    added = 0
    for prop in props or a.props_of.get(anc.type, []):
        val = k.known_value(anc.name, prop)
        if val is None:
            continue
        key = (anc.name, prop)
        if source == "passive" and a.last_label_pose.get(key) == (pose, val):
            continue  # the same view of the same state: not a new sample
        a.last_label_pose[key] = (pose, val)
        if a.cfg.label.distinct_views:
            view = (anc.name, prop, val, pose)
            if view in a.labelled_views:
                a.count("view repeated")
                continue  # seen from here before, in this state: the same picture
            a.labelled_views.add(view)
        d = s.detection
        x0, y0, x1, y1 = expand(d.box, a.obs.rgb.shape, 0.1)
        crop = a.obs.rgb[y0:y1, x0:x1]
        truth = a.audit(a.obs, d, prop) if a.audit else None
        sid = a.ds.add(
            run=a.run,
            scene=a.scene or "",
            segment=a.segment,
            step=a.n.iteration,
            const=anc.name,
            type=anc.type,
            prop=prop,
            positive=val,
            crop=crop,
            box=(x0, y0, x1, y1),
            pose=pose,
            detector=a.detector.name,
            source=source,
            truth=truth,
        )
        added += sid is not None
    return added


def sense_symbolic(a: AgentState) -> None:
    """After a high-level action: the real counts decide sufficient_obs.

    explored_for(t, v) records that exploring could not make T[t,v] sufficient; when later
    sightings make it sufficient after all (labels come from every frame), the atom is withdrawn
    and the pair is open again, so the agent goes on to collect the other value and train.
    """
    for p in a.pairs:
        for pos in (True, False):
            a.k.set_sufficient(p.type, p.prop, pos, a.ds.count(p.type, p.prop, pos) >= a.sufficient)
    believe(a)


def believe(a: AgentState) -> None:
    """Learned classifiers in sensing: for an object whose value the agent does not know, a trained
    rho[t,p] sets its belief p(o) from the latest crop (not known(o, .), so it never labels data)."""
    models = getattr(a.trainer, "models", {})
    for p in a.pairs:
        clf = models.get(f"{p.type}:{p.prop}")
        if clf is None:
            continue
        for o, t in a.k.objects.items():
            if t != p.type or a.k.known_value(o, p.prop) is not None or o not in a.last_crop:
                continue
            if (o, p.prop) in a.k.acted:
                continue  # the agent set this value itself: what it did outranks what it sees
            it, crop = a.last_crop[o]
            if it < a.n.iteration - 50:
                continue  # not seen lately
            q = float(clf.predict_proba([crop], keys=[f"live:{o}:{it}"])[0])
            a.beliefs[f"{o}:{p.prop}"] = q
            a.k.believe(o, p.prop, q > clf.cfg.threshold)


def expand(box, shape, margin: float) -> tuple[int, int, int, int]:
    """A box (x0, y0, x1, y1) grown by ``margin`` of its size on each side, clipped to the image."""
    x0, y0, x1, y1 = box
    mw, mh = (x1 - x0) * margin, (y1 - y0) * margin
    h, w = shape[:2]
    return (
        max(int(x0 - mw), 0),
        max(int(y0 - mh), 0),
        min(int(math.ceil(x1 + mw)), w),
        min(int(math.ceil(y1 + mh)), h),
    )
