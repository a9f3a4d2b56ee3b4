"""A ROBOT string is loaded once per process and reused while its file is unchanged."""

from __future__ import annotations

import os
import time
from pathlib import Path

import numpy as np
import pytest

import armdyn
from armdyn.robot import kept, model

ARM = (
    "[[links]]\nL = 1.0\nr = 0.5\nm = {m}\nIzz = 0.25\n\n"
    "[[links]]\nL = 0.8\nr = 0.4\nm = 2.0\nIzz = 0.11\n"
)
OLD = time.time() - 3600  # [s] an mtime older than armdyn.robot.kept.RACY_NS


def write(path: Path, m: float, mtime: float | None = None) -> Path:
    path.write_text(ARM.format(m=f"{m:.1f}"))
    if mtime is not None:
        os.utime(path, (mtime, mtime))
    return path


def gravity_torque(robot, q=(0.3, -0.2)):
    return armdyn.explicit_form(robot, np.array(q), "pinocchio").G


@pytest.mark.parametrize("name", ["erd:ur5", None], ids=str)
def test_an_installed_robot_is_loaded_once(name):
    assert armdyn.load(name) is armdyn.load(name), f"{name}: the same Robot"


def test_a_path_and_its_string_are_one_robot(tmp_path):
    path = write(tmp_path / "arm.toml", 1.0, OLD)
    robot = armdyn.load(path)
    assert armdyn.load(str(path)) is robot, "Path and str: one key"
    assert armdyn.load(str(path)) is robot, "reused while unchanged"


def test_gravity_and_lock_are_part_of_the_key():
    plain = armdyn.load("erd:ur5")
    down = armdyn.load("erd:ur5", gravity=[0, 0, -1])
    assert down is not plain and np.allclose(down.gravity, [0, 0, -1]), "other gravity"
    assert armdyn.load("erd:ur5", gravity=(0.0, 0.0, -1.0)) is down, "a list equals a tuple"
    assert armdyn.load("erd:ur5", gravity=np.array([0, 0, -1.0])) is down, "an array too"
    locked = armdyn.load("erd:panda", lock={"panda_finger_joint1": None})
    assert locked.n == armdyn.load("erd:panda").n - 1, "one joint locked"
    assert armdyn.load("erd:panda", lock={"panda_finger_joint1": None}) is locked, "reused"


def test_an_edited_file_is_reloaded_with_its_new_numbers(tmp_path):
    path = write(tmp_path / "arm.toml", 1.0, OLD)
    first = gravity_torque(str(path))
    write(path, 5.0, OLD + 60)  # same size, another mtime
    second = gravity_torque(str(path))
    assert not np.allclose(first, second), "the new mass is used"
    assert np.allclose(second, gravity_torque(armdyn.read_params(path))), "the file's numbers"


def test_an_edit_within_the_same_mtime_is_seen(tmp_path):
    """Two writes of the same size in one timestamp tick: the bytes are compared too."""
    path = write(tmp_path / "arm.toml", 1.0)
    stamp = os.stat(path).st_mtime_ns
    first = armdyn.load(str(path))
    write(path, 4.0)
    os.utime(path, ns=(stamp, stamp))  # the mtime a coarse clock would keep
    second = armdyn.load(str(path))
    assert second is not first and second.arm.links[0].m == 4.0, "reloaded"
    assert armdyn.load(str(path)) is second, "then reused"


def test_a_failed_load_is_not_kept(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text("[[links]]\nL = 1.0\nr = 0.5\nm = -1.0\nIzz = 0.25\n")
    with pytest.raises(armdyn.ArmdynError, match="field 'm'"):
        armdyn.load(str(path))
    write(path, 1.0)
    assert armdyn.load(str(path)).arm.links[0].m == 1.0, "the fixed file loads"
    path.write_text("[[links]]\nL = 1.0\nr = 0.5\nm = -2.0\nIzz = 0.25\n")
    with pytest.raises(armdyn.ArmdynError, match="field 'm'"):
        armdyn.load(str(path))
    path.unlink()
    with pytest.raises(armdyn.ArmdynError, match="no such file"):
        armdyn.load(str(path))


def test_a_relative_path_follows_the_current_folder(tmp_path, monkeypatch):
    for name, m in (("a", 1.0), ("b", 3.0)):
        (tmp_path / name).mkdir()
        write(tmp_path / name / "arm.toml", m, OLD)
    monkeypatch.chdir(tmp_path / "a")
    in_a = armdyn.load("arm.toml")
    monkeypatch.chdir(tmp_path / "b")
    in_b = armdyn.load("arm.toml")
    assert (in_a.arm.links[0].m, in_b.arm.links[0].m) == (1.0, 3.0), "each folder's file"


def test_the_cache_is_bounded(tmp_path):
    paths = [write(tmp_path / f"arm{i}.toml", 1.0 + i, OLD) for i in range(kept.CACHE_SIZE + 8)]
    robots = [armdyn.load(str(p)) for p in paths]
    assert len(kept._KEPT) <= kept.CACHE_SIZE, "at most CACHE_SIZE robots kept"
    assert armdyn.load(str(paths[-1])) is robots[-1], "the most recent is kept"
    assert armdyn.load(str(paths[0])) is not robots[0], "the least recent was dropped"


def test_a_string_robot_gives_the_numbers_of_the_loaded_robot():
    robot = armdyn.load("erd:ur5")
    q = np.linspace(-1, 1, robot.n)
    by_name, by_object = armdyn.explicit_form("erd:ur5", q), armdyn.explicit_form(robot, q)
    for term in ("M", "B", "C", "G"):
        assert np.array_equal(getattr(by_name, term), getattr(by_object, term)), term


def test_objects_are_not_kept():
    arm = armdyn.read_params(model.DEFAULT_PARAMS)
    assert armdyn.load(arm) is not armdyn.load(arm), "an Arm is built each time"
    robot = armdyn.load("erd:ur5")
    assert armdyn.load(robot) is robot, "a Robot is itself"
