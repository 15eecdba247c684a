import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest
from PIL import Image

from palop.errors import ConfigError
from palop.learn import Dataset


# one crop's sample but its step and pixels
_CROP = dict(run="r", scene="kitchen_25", segment=0, const="cup_0", type="cup", prop="dirty", positive=True,
             box=(1, 2, 11, 14), pose=(0, 0, 0, 30), detector="gt", source="observe", truth=True)


def _add(ds, step, const="cup_0", prop="dirty", positive=True, run="r"):
    crop = np.full((12, 10, 3), step % 255, np.uint8)
    return ds.add(run=run, scene="kitchen_25", segment=0, step=step, const=const, type="cup", prop=prop,
                  positive=positive, crop=crop, box=(1, 2, 11, 14), pose=(0, 0, 0, 30), detector="gt",
                  source="observe", truth=positive)


def test_add_count_unique_export(tmp_path):
    ds = Dataset.open(tmp_path / "run")
    assert _add(ds, 1) is not None
    assert _add(ds, 1) is None  # the same key is not stored twice
    _add(ds, 1, prop="filled", positive=False)  # the same crop, another property
    _add(ds, 2, positive=False)
    assert ds.count("cup", "dirty", True) == 1 and ds.count("cup", "dirty", False) == 1
    assert ds.count("cup", "filled", False) == 1 and len(ds) == 3
    assert ds.label_accuracy() == (3, 3)
    s = ds.samples("cup", "dirty")
    assert [x.step for x in s] == [1, 2] and s[0].box == (1, 2, 11, 14)
    assert Image.open(ds.root / s[0].file).size == (10, 12)
    n = ds.export_imagefolder(tmp_path / "export")
    assert n == 3
    assert len(list((tmp_path / "export" / "cup-dirty" / "dirty").glob("*.png"))) == 1
    assert len(list((tmp_path / "export" / "cup-dirty" / "not_dirty").glob("*.png"))) == 1
    with pytest.raises(ConfigError):
        ds.export_imagefolder(tmp_path / "export")
    ds.close()
    again = Dataset.open(tmp_path / "run")
    assert len(again) == 3 and again.count("cup", "dirty", False) == 1
    assert _add(again, 2) is None and len(again) == 3  # a key saved by an earlier process is known
    again.close()


def test_repair_removes_only_its_own_temporary_files(tmp_path):
    ds = Dataset.open(tmp_path)
    _add(ds, 1)
    (ds.images / "cup").mkdir(exist_ok=True)
    (ds.images / "cup" / "x.png.tmp").write_bytes(b"partial")
    (ds.images / "cup" / "orphan.png").write_bytes(b"no row")  # not provably this run's: kept
    (ds.images / "notes.txt").write_text("someone else's")
    assert ds.repair() == 1
    assert len(list(ds.images.rglob("*.png"))) == 2 and (ds.images / "notes.txt").exists()
    ds.close()


def test_resume_refuses_what_is_not_a_run_and_deletes_nothing(tmp_path):
    from helpers import run_config
    from palop.agent import run_agent
    from palop.errors import ConfigError

    folder = tmp_path / "collected"
    (folder / "images").mkdir(parents=True)
    for i in range(5):
        (folder / "images" / f"{i}.png").write_bytes(b"png")
    with pytest.raises(ConfigError, match="not a run directory"):
        run_agent(run_config("grid_0", 20, env="grid"), folder, resume=True)
    assert len(list((folder / "images").glob("*.png"))) == 5
    run = tmp_path / "run"
    run_agent(run_config("grid_0", 40, "lamp:lit", env="grid"), run)
    n = len(list((run / "images").rglob("*.png")))
    assert n > 0
    (run / "dataset.sqlite").unlink()  # the index lost: images remain
    for extra in ("dataset.sqlite-wal", "dataset.sqlite-shm"):
        (run / extra).unlink(missing_ok=True)
    with pytest.raises(ConfigError, match="index"):
        run_agent(run_config("grid_0", 80, env="grid"), run, resume=True)
    assert len(list((run / "images").rglob("*.png"))) == n
    import sqlite3

    from palop.learn.datasets import SCHEMA

    con = sqlite3.connect(run / "dataset.sqlite")  # an empty index is no better
    con.executescript(SCHEMA)
    con.close()
    with pytest.raises(ConfigError, match="missing or empty"):
        run_agent(run_config("grid_0", 80, env="grid"), run, resume=True)
    assert len(list((run / "images").rglob("*.png"))) == n


WRITER = textwrap.dedent("""
    import sys, numpy as np
    from palop.learn import Dataset
    ds = Dataset.open(sys.argv[1])
    for step in range(100000):
        crop = np.random.default_rng(step).integers(0, 255, (40, 40, 3), dtype=np.uint8)
        sid = ds.add(run="r", scene="s", segment=0, step=step, const="cup_0", type="cup", prop="dirty",
                     positive=bool(step % 2), crop=crop, box=(0, 0, 40, 40), pose=(0, 0, 0, 0),
                     detector="gt", source="observe")
        print(step, flush=True)   # reported saved
""")


def test_kill_minus_nine_loses_no_reported_sample(tmp_path):
    script = tmp_path / "writer.py"
    script.write_text(WRITER)
    root = tmp_path / "ds"
    p = subprocess.Popen([sys.executable, str(script), str(root)], stdout=subprocess.PIPE, text=True)
    reported = []
    t0 = time.time()
    while len(reported) < 60 and time.time() - t0 < 60:
        line = p.stdout.readline()
        if line:
            reported.append(int(line))
    os.kill(p.pid, signal.SIGKILL)
    p.wait()
    rest = p.stdout.read().split()
    reported += [int(x) for x in rest]
    ds = Dataset.open(root)
    steps = [s.step for s in ds.samples()]
    assert len(steps) == len(set(steps))
    assert set(reported) <= set(steps)            # nothing reported saved is lost
    assert len(steps) <= len(reported) + 1       # at most the one in flight got in unreported
    for s in ds.samples():                        # and every row's crop is a whole PNG
        assert Image.open(ds.root / s.file).size == (40, 40)
    assert not list(ds.images.rglob("*.tmp"))
    ds.close()


def test_an_altered_index_cannot_reach_outside_the_run(tmp_path):
    import sqlite3

    from palop.errors import ConfigError

    ds = Dataset.open(tmp_path / "run")
    _add(ds, 2)
    ds.close()
    con = sqlite3.connect(tmp_path / "run" / "dataset.sqlite")
    con.execute("UPDATE samples SET file='../../../etc/hostname', type='<script>x</script>' WHERE id=1")
    con.commit()
    con.close()
    ds = Dataset(tmp_path / "run")
    with pytest.raises(ConfigError, match="not a plain name"):
        ds.export_imagefolder(tmp_path / "export")
    con = sqlite3.connect(tmp_path / "run" / "dataset.sqlite")
    con.execute("UPDATE samples SET type='cup' WHERE id=1")
    con.commit()
    con.close()
    with pytest.raises(ConfigError, match="outside"):
        ds.export_imagefolder(tmp_path / "export")
    ds.close()
    assert not any((tmp_path / "export").rglob("*.png"))


def test_an_images_folder_that_links_out_of_the_run_is_not_read(tmp_path):
    """A run folder is data: an images/ that is a symlink elsewhere is refused, not followed."""
    import shutil

    from palop.errors import ConfigError

    ds = Dataset.open(tmp_path / "run")
    _add(ds, 2)
    ds.close()
    elsewhere = tmp_path / "elsewhere"
    shutil.move(tmp_path / "run" / "images", elsewhere)
    (tmp_path / "run" / "images").symlink_to(elsewhere)
    with pytest.raises(ConfigError, match="symbolic link"):
        Dataset(tmp_path / "run")
    assert not any((tmp_path / "export").rglob("*.png"))


def test_a_type_name_from_the_index_cannot_name_a_file_outside(tmp_path):
    import sqlite3

    from palop.learn.train import train_run

    ds = Dataset.open(tmp_path / "run")
    _add(ds, 4)
    _add(ds, 5, positive=False)
    ds.close()
    con = sqlite3.connect(tmp_path / "run" / "dataset.sqlite")
    con.execute("UPDATE samples SET type='../../x'")
    con.commit()
    con.close()
    res = train_run(tmp_path / "run", workers=1)
    assert len(res) == 1 and not res[0]["trained"] and "not a PDDL name" in res[0]["reason"]
    assert not list(tmp_path.rglob("*.pt"))


def test_a_truncated_crop_is_skipped_and_counted_not_fatal(tmp_path):
    pytest.importorskip("torch")
    from palop.learn.train import TorchTrainer
    from palop.pddl import Pair

    ds = Dataset.open(tmp_path / "run")
    for i in range(6):
        _add(ds, i, positive=bool(i % 2))
    first = ds.samples()[0]
    (tmp_path / "run" / first.file).write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    rec = TorchTrainer().train(Pair("cup", "dirty"), ds, tmp_path / "run")
    ds.close()
    assert rec["trained"] and rec["skipped_unreadable"] == 1 and rec["skipped_example"] == first.file


def test_rollback_removes_what_a_stopped_segment_saved_after_its_checkpoint(tmp_path):
    """A resume from the checkpoint at step 5 drops segment 0's steps 6-9 (rows, counts, crops), which
    the resumed segment takes again: nothing is stored twice; steps up to 5 and later segments stay."""
    ds = Dataset.open(tmp_path / "run")
    for step in range(10):
        _add(ds, step, positive=step % 2 == 0)
    files = {s.step: ds.file_path(s.file) for s in ds.samples()}
    assert ds.rollback(after_step=5, before_segment=1) == 4
    assert sorted(s.step for s in ds.samples()) == [0, 1, 2, 3, 4, 5] and len(ds) == 6
    assert ds.count("cup", "dirty", True) == 3 and ds.count("cup", "dirty", False) == 3
    assert all(files[s].exists() for s in range(6)) and not any(files[s].exists() for s in range(6, 10))
    assert ds.rollback(after_step=5, before_segment=1) == 0
    assert _add(ds, 7) is not None and _add(ds, 7) is None and len(ds) == 7  # a rolled-back key is free again
    assert _add(ds, 3) is None  # a kept one is not
    ds.rollback(after_step=5, before_segment=1)
    ds.close()
    assert len(Dataset(tmp_path / "run")) == 6  # the index says the same after a reopen


def test_a_crop_with_the_pixels_of_an_earlier_one_is_stored_once(tmp_path):
    """A repeated view's crop is a hard link of the first file: its own name and row, the same bytes
    stored once; a rollback of one leaves the other whole; other pixels get a file of their own."""
    ds = Dataset.open(tmp_path / "run")
    crop = np.random.default_rng(0).integers(0, 255, (12, 10, 3), dtype=np.uint8)
    kw = dict(_CROP)
    for step in (1, 2):
        ds.add(step=step, crop=crop.copy(), **kw)
    other = crop.copy()
    other[0, 0, 0] ^= 1
    ds.add(step=3, crop=other, **kw)
    a, b, c = (ds.file_path(s.file) for s in sorted(ds.samples(), key=lambda s: s.step))
    assert a != b and os.path.samefile(a, b) and os.stat(a).st_nlink == 2
    assert not os.path.samefile(a, c)
    assert np.array_equal(np.asarray(Image.open(b)), crop) and np.array_equal(np.asarray(Image.open(c)), other)
    assert not list((tmp_path / "run" / "images").rglob("*.tmp"))
    assert ds.rollback(after_step=1, before_segment=1) == 2
    assert a.exists() and not b.exists() and np.array_equal(np.asarray(Image.open(a)), crop)
    ds.close()


def test_a_crop_read_soon_after_it_was_written_comes_from_memory_with_the_pixels_of_its_file(tmp_path, monkeypatch):
    """Dataset.read_crop gives the pixels this process kept when it wrote the crop (a copy each time,
    the same as the PNG); a file changed since, a rollback, a dataset made anew and the byte budget
    each drop what was kept, and the file is read instead."""
    from palop.learn import datasets as D

    monkeypatch.setattr(D, "KEPT_BYTES", 2 * 12 * 10 * 3)  # two crops' worth
    ds = Dataset.open(tmp_path / "run")
    crops = [np.random.default_rng(i).integers(0, 255, (12, 10, 3), dtype=np.uint8) for i in range(3)]
    kw = dict(_CROP)
    for step, crop in enumerate(crops[:2], 1):
        ds.add(step=step, crop=crop, **kw)
    one, two = (s.file for s in sorted(ds.samples(), key=lambda s: s.step))
    assert str(ds.root / one) in D._KEPT and str(ds.root / two) in D._KEPT
    got = ds.read_crop(one)
    assert np.array_equal(got, crops[0]) and np.array_equal(got, np.asarray(Image.open(ds.file_path(one))))
    got[0, 0, 0] ^= 1
    assert np.array_equal(ds.read_crop(one), crops[0])  # a copy: what a reader does to it stays its own
    ds.add(step=3, crop=crops[2], **kw)  # over the budget: the oldest goes, its file still reads
    assert str(ds.root / one) not in D._KEPT and np.array_equal(ds.read_crop(one), crops[0])
    Image.fromarray(np.full((12, 10, 3), 7, np.uint8)).save(ds.file_path(two))  # changed by another writer
    assert (ds.read_crop(two) == 7).all() and str(ds.root / two) not in D._KEPT
    three = next(s.file for s in ds.samples() if s.step == 3)
    assert ds.rollback(after_step=2, before_segment=1) == 1 and str(ds.root / three) not in D._KEPT
    with pytest.raises(OSError):
        ds.read_crop(three)
    ds.add(step=4, crop=crops[1], **kw)
    ds.close()
    shutil.rmtree(tmp_path / "run")
    assert any(k.startswith(str(tmp_path / "run")) for k in D._KEPT)  # step 4's, kept
    ds = Dataset.open(tmp_path / "run")  # a dataset made anew in the folder: nothing of the old one serves
    assert not any(k.startswith(str(tmp_path / "run")) for k in D._KEPT)
    ds.close()
