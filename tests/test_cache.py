"""The derivation cache holds data only: planted or hostile entries never run and are rebuilt."""

from __future__ import annotations

import json
import os
import time

import pytest

import armdyn
from armdyn.symbolic import cache
from armdyn.symbolic.derivation import derive


def entry_path(folder, robot):
    return folder / f"{cache.key(robot, True)}.json"


def planted(folder, robot, change):
    """Derive once (the entry is written), then rewrite the entry with ``change(data)``."""
    honest = derive(robot)
    path = entry_path(folder, robot)
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))
    return honest, path


HOSTILE = {
    "python in a symbol name": lambda d: d["G"][0].__setitem__(
        0, ["S", "__import__('os').system('touch PWNED')"]
    ),
    "huge power": lambda d: d["G"][0].__setitem__(0, ["Pow", ["I", "10"], ["I", "100000000000"]]),
    "huge integer": lambda d: d["G"][0].__setitem__(0, ["I", "9" * 5000]),
    "unknown node": lambda d: d["G"][0].__setitem__(0, ["exec", ["S", "q1"]]),
    "too many joints": lambda d: d.__setitem__("n", 100000),
}


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_entries_are_refused_and_rebuilt(case, private_cache, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    robot = armdyn.load(None)
    honest, path = planted(private_cache, robot, HOSTILE[case])
    start = time.perf_counter()
    assert cache.load(cache.key(robot, True), dict) is None, f"{case}: refused"
    assert time.perf_counter() - start < 5, f"{case}: refused quickly"
    again = derive(robot)
    assert again.G == honest.G, f"{case}: derived again, the same G"
    assert "__import__" not in path.read_text(), f"{case}: the entry is rewritten"
    assert not (tmp_path / "PWNED").exists(), f"{case}: nothing ran"


def test_a_symlink_or_a_file_others_can_write_is_not_read(private_cache, tmp_path):
    robot = armdyn.load(None)
    derive(robot)
    path = entry_path(private_cache, robot)
    key = cache.key(robot, True)
    assert cache.load(key, dict) is not None, "an honest entry is read"
    path.chmod(0o666)
    assert cache.load(key, dict) is None, "group/world-writable entry refused"
    path.chmod(0o600)
    target = tmp_path / "elsewhere.json"
    target.write_text(path.read_text())
    path.unlink()
    path.symlink_to(target)
    assert cache.load(key, dict) is None, "a symlink is not followed"


def test_a_cache_root_others_can_write_is_refused_with_one_line(tmp_path, monkeypatch, capsys):
    root = tmp_path / "shared"
    root.mkdir()
    root.chmod(0o777)
    monkeypatch.setenv("ARMDYN_CACHE_DIR", str(root))
    monkeypatch.setattr(cache, "_WARNED", set())
    d = derive(armdyn.load(None))
    assert d.n == 3, "derived without the cache"
    assert os.listdir(root) == [], "nothing written to a shared folder"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("armdyn: warning: cache folder"), err


def test_planted_python_files_in_the_cache_never_run(private_cache, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    robot = armdyn.load(None)
    derive(robot)
    pycache = private_cache / "__pycache__"
    pycache.mkdir()
    for name in ("fast.py", "__pycache__/fast.cpython-311.pyc"):
        (private_cache / name).write_text("open('PWNED', 'w').close()\n")
    form = armdyn.explicit_form(robot, [[0.1, 0.2, 0.3]] * 2, engine="closed-form")
    assert form.engine == "closed-form", "the closed form is built in memory"
    assert not (tmp_path / "PWNED").exists(), "no file from the cache folder ran"
