"""The derivation cache holds data only: planted or hostile entries never run and are rebuilt."""

from __future__ import annotations

import json
import os
import time

import numpy as np
import pytest

import armdyn
from armdyn.symbolic import cache, exprdata
from armdyn.symbolic.derivation import derive
from armdyn.symbolic.derived import Derivation


def entry_path(folder, robot):
    return folder / f"{cache.key(robot, True)}.json"


def loaded(key, robot=None):
    """Return the cached derivation of ``key`` for ``robot`` (default arm), or None."""
    robot = robot or armdyn.load(None)
    expect = {"n": robot.n, "gravity": tuple(robot.gravity.tolist()), "symbolic": True}
    return cache.load(key, Derivation, expect, robot_name="x", source="x")


def planted(folder, robot, change):
    """Derive once (the entry is written), then rewrite the entry with ``change(data)``."""
    honest = derive(robot)
    path = entry_path(folder, robot)
    data = json.loads(path.read_text())
    change(data)
    path.write_text(json.dumps(data))
    return honest, path


def _point_g_at(data, *nodes):
    """Append ``nodes`` to the entry's table (indices relative to the first one appended)
    and make the last entry (G's) the last of them."""
    table = data["table"]
    base = len(table["nodes"])
    for node in nodes:
        table["nodes"].append([node[0], *[base + a if isinstance(a, int) else a for a in node[1:]]])
    table["roots"][-1] = len(table["nodes"]) - 1


HOSTILE = {
    "python in a symbol name": lambda d: _point_g_at(
        d, ["S", "__import__('os').system('touch PWNED')"]
    ),
    "huge power": lambda d: _point_g_at(d, ["I", "10"], ["I", "100000000000"], ["Pow", 0, 1]),
    "power tower": lambda d: _point_g_at(
        d, ["I", "9" * 40], ["I", "64"], *[["Pow", k, 1] for k in [0, 2, 3, 4, 5, 6, 7]]
    ),
    "huge integer": lambda d: _point_g_at(d, ["I", "9" * 5000]),
    "unknown node": lambda d: _point_g_at(d, ["S", "q1"], ["exec", 0]),
    "a later node": lambda d: _point_g_at(d, ["Add", 5, 6]),
    "itself": lambda d: (
        _point_g_at(d, ["Mul", 0, 0])
        or d["table"]["nodes"][-1].__setitem__(1, len(d["table"]["nodes"]) - 1)
    ),
    "a product of numbers": lambda d: _point_g_at(d, ["I", "7"], ["I", "3"], ["Mul", 0, 1]),
    "a bool index": lambda d: _point_g_at(d, ["S", "q1"], ["cos", True]),
    "deep nesting": lambda d: _point_g_at(
        d, ["S", "q1"], *[["Add" if k % 2 else "Mul", 0, k - 1] for k in range(1, 2001)]
    ),
    "too many joints": lambda d: d.__setitem__("n", 100000),
    "roots of the wrong count": lambda d: d["table"]["roots"].pop(),
}


@pytest.mark.parametrize("case", list(HOSTILE))
def test_hostile_entries_are_refused_and_rebuilt(case, private_cache, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    robot = armdyn.load(None)
    honest, path = planted(private_cache, robot, HOSTILE[case])
    start = time.perf_counter()
    assert loaded(cache.key(robot, True)) is None, f"{case}: refused"
    assert time.perf_counter() - start < 30, f"{case}: refused without long work"
    again = derive(robot)
    assert again.G == honest.G, f"{case}: derived again, the same G"
    assert "__import__" not in path.read_text(), f"{case}: the entry is rewritten"
    assert not (tmp_path / "PWNED").exists(), f"{case}: nothing ran"


def test_a_table_of_too_many_nodes_is_refused(private_cache):
    robot = armdyn.load(None)
    honest = derive(robot)
    path = entry_path(private_cache, robot)
    text, head = path.read_text(), '"nodes": ['
    assert head in text, "the entry's node table"
    path.write_text(text.replace(head, head + '["pi"], ' * (exprdata.MAX_NODES + 1), 1))
    assert loaded(cache.key(robot, True)) is None, "more than MAX_NODES nodes: refused"
    assert derive(robot).G == honest.G, "derived again, the same G"


def test_a_symlink_or_a_file_others_can_write_is_not_read(private_cache, tmp_path):
    robot = armdyn.load(None)
    derive(robot)
    path = entry_path(private_cache, robot)
    key = cache.key(robot, True)
    assert loaded(key) is not None, "an honest entry is read"
    path.chmod(0o666)
    assert loaded(key) is None, "group/world-writable entry refused"
    path.chmod(0o600)
    target = tmp_path / "elsewhere.json"
    target.write_text(path.read_text())
    path.unlink()
    path.symlink_to(target)
    assert loaded(key) is None, "a symlink is not followed"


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


def test_a_cache_entry_that_fails_the_build_check_is_made_again(private_cache, tmp_path):
    """Numbers changed in a valid entry pass the reader; the closed form made from them
    disagrees with Pinocchio, so it is made again without the cache, which is rewritten."""
    from armdyn.apps.engines import compile_closed_form

    robot = armdyn.load(None)
    honest = derive(robot)
    path = entry_path(private_cache, robot)
    data = json.loads(path.read_text())
    data["parameters"] = [[name, 2.0 * value] for name, value in data["parameters"]]
    path.write_text(json.dumps(data))
    q = np.array([0.3, -0.2, 0.5])
    engine = compile_closed_form(armdyn.load(None))
    ref = armdyn.explicit_form(robot, q, engine="pinocchio")
    assert np.allclose(engine.single(q).M, ref.M, rtol=1e-12, atol=0), "the honest numbers"
    assert loaded(cache.key(robot, True)).parameters == honest.parameters, "entry rewritten"


SHARED = {
    # (q1 + q2) doubled 40 times by sharing: 2^40 terms written out, 43 nodes in the file
    "a doubling shared subtree": lambda d: _point_g_at(
        d,
        ["S", "q1"],
        ["S", "q2"],
        ["Add", 0, 1],
        *[["Add", 2 + k, 2 + k] for k in range(40)],
    ),
    # a product of distinct factors that doubles: canonical, caught by the tree size
    "an alternating doubling": lambda d: _point_g_at(
        d,
        ["S", "q1"],
        ["S", "q2"],
        ["S", "q3"],
        ["Add", 0, 1],
        *[
            node
            for k in range(30)
            for node in (
                ["Mul", 1, 3 + 3 * k],
                ["Mul", 2, 3 + 3 * k],
                ["Add", 4 + 3 * k, 5 + 3 * k],
            )
        ],
    ),
    "a float that is not finite": lambda d: _point_g_at(d, ["F", "nan"]),
    "a rational of denominator 0": lambda d: _point_g_at(d, ["R", "1", "0"]),
    "i from a power": lambda d: _point_g_at(d, ["I", "-1"], ["R", "1", "2"], ["Pow", 0, 1]),
    "a power of a power": lambda d: _point_g_at(
        d, ["S", "q1"], ["I", "16"], ["Pow", 0, 1], ["Pow", 2, 1]
    ),
    "a symbolic exponent": lambda d: _point_g_at(d, ["S", "q1"], ["Pow", 0, 0]),
    "gravity of another robot": lambda d: d.__setitem__("gravity", [0.0, -1.0, 0.0]),
    "n as a float": lambda d: d.__setitem__("n", 3.0),
    "a huge gravity": lambda d: d.__setitem__("gravity", [0.0, 10**400, 0.0]),
    "a symbol that is no joint or parameter": lambda d: _point_g_at(d, ["S", "q7"]),
}


@pytest.mark.parametrize("case", list(SHARED))
def test_entries_costly_or_not_this_robots_are_refused(case, private_cache):
    robot = armdyn.load(None)
    honest, path = planted(private_cache, robot, SHARED[case])
    start = time.perf_counter()
    assert loaded(cache.key(robot, True)) is None, f"{case}: refused"
    assert time.perf_counter() - start < 30, f"{case}: refused without long work"
    assert derive(robot).G == honest.G, f"{case}: derived again, the same G"
