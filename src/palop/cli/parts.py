"""Commands that list the parts a user can swap (environments, detectors, classifiers) and show the simulator."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import app, fail, handled

sim_app = typer.Typer(no_args_is_help=True, help="The embedded simulator: scenes, renders, the gallery.")
app.add_typer(sim_app, name="sim")


def _listing(kind: str) -> None:
    """A registry's names and what each is, one a line (from palop.registry, so a part a user
    registers is listed too)."""
    from .. import registry

    reg = getattr(registry, kind)
    docs = reg.docs()
    width = max(map(len, docs), default=0) + 2
    for n, doc in docs.items():
        typer.echo(f"{n:{width}s}{doc}")


def _lister(kind: str):
    def listing() -> None:
        _listing(kind)

    return listing


for _name, _kind, _what in (
    ("envs", "ENVIRONMENTS", "the registered environments (--env NAME)"),
    ("detectors", "DETECTORS", "the registered detectors (--detector NAME[:ARG])"),
    ("classifiers", "CLASSIFIERS", "the property classifiers (--classifier KIND[:key=value,...])"),
    ("planners", "PLANNERS", "the planner backends (--planner NAME)"),
):
    app.command(_name, help=f"List {_what}.")(_lister(_kind))


@sim_app.command("scenes")
@handled
def sim_scenes(
    split: str | None = typer.Option(
        None, "--split", help="train, val, test (the 120 of the paper's split) or heldout (indices 30 up)"
    ),
    heldout: int = typer.Option(5, "--heldout", min=0, help="held-out scenes a room kind listed with --split heldout"),
) -> None:
    """List the scenes with their split, size and object count (any KIND_30 and up is a held-out layout)."""
    from ..sim import generate_scene, heldout_names, scene_names, scene_split

    if split not in (None, "train", "val", "test", "heldout"):
        raise fail(f"--split must be train, val, test or heldout, not {split!r}")
    for n in heldout_names(heldout) if split == "heldout" else scene_names():
        sp = scene_split(n)
        if split and sp != split:
            continue
        s = generate_scene(n)
        typer.echo(f"{n:16s} {sp:7s} {s.size[0]:.2f} x {s.size[1]:.2f} m  {len(s.objects):3d} objects")


@sim_app.command("render")
@handled
def sim_render(
    scene: str = typer.Argument(..., help="scene name, e.g. kitchen_25 (see `palop sim scenes`)"),
    out: Path = typer.Option(Path("scene.png"), "-o", "--out", help="PNG file to write"),
    width: int = typer.Option(640, "--width", min=16, max=4096, help="image width, pixels"),
    height: int = typer.Option(480, "--height", min=16, max=4096, help="image height, pixels"),
    fov: float = typer.Option(90.0, "--fov", min=10, max=170, help="vertical field of view, degrees"),
    seed: int = typer.Option(0, "--seed", min=0, max=2**31 - 1, help="seed of the camera pose and the property values"),
) -> None:
    """Render one view of a scene to a PNG."""
    from ..sim.gallery import render_scene

    if out.suffix.lower() != ".png":
        raise fail(f"-o {out}: the render is a PNG; give a file name ending in .png")
    render_scene(scene, out, width, height, seed, fov)
    typer.echo(f"wrote {out}")


@sim_app.command("gallery")
@handled
def sim_gallery(
    out: Path = typer.Option(Path("docs/images/sim-gallery.png"), "-o", "--out", help="PNG file to write"),
    tile: int = typer.Option(112, "--tile", min=32, help="side of each tile, pixels"),
) -> None:
    """One image: a test scene of each room kind and every (type, property) pair, false | true."""
    from ..sim.gallery import gallery

    out.parent.mkdir(parents=True, exist_ok=True)
    gallery(out, tile, progress=lambda t, p: typer.echo(f"  {t} {p}", err=True))
    typer.echo(f"wrote {out}")
