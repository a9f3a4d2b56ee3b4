"""Code export (armdyn export, armdyn.export): every format against Pinocchio, bad input.

The reference is Pinocchio called here directly: M from crba, G from
computeGeneralizedGravity, and B, C from rnea with unit velocities
(rnea(q, e_j + e_k, 0) − rnea(q, e_j, 0) − rnea(q, e_k, 0) + G = B[:, pair(j, k)],
rnea(q, e_j, 0) − G = C[:, j]); torques are rnea(q, qd, qdd). Agreement is to 1e-9
relative to each term's largest entry. Each robot is exported once per module (Panda's
graph takes seconds), its tests in one xdist group.
"""

from __future__ import annotations

import ast
import ctypes
import dataclasses
import importlib.util
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from numpy.ctypeslib import ndpointer

import armdyn
from armdyn.cli import main
from tests.helpers import REPO

RTOL = 1e-9
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC", "-shared"]
FORMATS = ["c", "numpy"] + [f for f in ("jax", "casadi") if importlib.util.find_spec(f)]
ROBOTS = [  # (ROBOT, its name: the default NAME)
    (None, "three_link"),
    ("erd:ur5", "ur5"),
    (str(REPO / "urdf" / "stanford.toml"), "stanford"),  # DH, joint 3 prismatic
    ("erd:panda", "panda"),
]
ROBOT_PARAMS = [
    pytest.param((r, name), id=name, marks=pytest.mark.xdist_group(f"export-{name}"))
    for r, name in ROBOTS
]


def pairs(n):
    return [(j, k) for j in range(n) for k in range(j + 1, n)]


def reference(robot, q):
    """Return (M, B, C, G) of Pinocchio at q, B and C from rnea with unit velocities."""
    model, data = robot.model, robot.model.createData()
    n = model.nv
    q = np.asarray(q, dtype=float)
    M = np.array(pin.crba(model, data, q))
    M = np.triu(M) + np.triu(M, 1).T
    G = np.array(pin.computeGeneralizedGravity(model, data, q))
    eye, zero = np.eye(n), np.zeros(n)
    single = [np.array(pin.rnea(model, data, q, eye[j], zero)) for j in range(n)]
    C = np.column_stack([single[j] - G for j in range(n)])
    B = np.zeros((n, 0))
    if n > 1:
        B = np.column_stack(
            [
                np.array(pin.rnea(model, data, q, eye[j] + eye[k], zero))
                - single[j]
                - single[k]
                + G
                for j, k in pairs(n)
            ]
        )
    return M, B, C, G


def rnea(robot, q, qd, qdd):
    model, data = robot.model, robot.model.createData()
    return np.array(pin.rnea(model, data, *(np.asarray(x, dtype=float) for x in (q, qd, qdd))))


def assert_close(got, want, label):
    got, want = np.asarray(got, dtype=float), np.asarray(want, dtype=float)
    assert got.shape == want.shape, f"{label}: shape {got.shape}, expected {want.shape}"
    if want.size == 0:
        return
    scale = np.abs(want).max()
    err = np.abs(got - want).max()
    assert err <= (RTOL * scale if scale > 0 else 1e-12), f"{label}: error {err:.3g} of {scale:.3g}"


def assert_terms(got, want, label):
    for term, x, y in zip("MBCG", got, want):
        assert_close(x, y, f"{label}: {term}")


@dataclasses.dataclass
class Case:
    label: str
    robot: armdyn.Robot
    name: str
    folder: Path
    files: dict
    samples: np.ndarray  # (count, n) configurations
    rates: np.ndarray  # (count, 2, n): qd, qdd


@pytest.fixture(scope="module", params=ROBOT_PARAMS)
def case(request, tmp_path_factory):
    source, label = request.param
    robot = armdyn.load(source)
    folder = tmp_path_factory.mktemp(f"export-{label}")
    files = {fmt: armdyn.export(robot, fmt, folder) for fmt in FORMATS}
    rng = np.random.default_rng(7)
    samples = rng.uniform(-1.5, 1.5, (4, robot.n))
    rates = rng.uniform(-2.0, 2.0, (4, 2, robot.n))
    return Case(label, robot, label, folder, files, samples, rates)


def test_every_format_writes_its_files_named_by_the_robot(case):
    name = case.name
    want = {
        "c": [f"{name}.h", f"{name}.c"],
        "numpy": [f"{name}.py"],
        "jax": [f"{name}_jax.py"],
        "casadi": [f"{name}_explicit.casadi", f"{name}_torques.casadi"],
    }
    for fmt, paths in case.files.items():
        assert [p.name for p in paths] == want[fmt], f"{case.label}: {fmt} files {paths}"
        assert all(p.parent == case.folder and p.is_file() for p in paths), f"{case.label}: {fmt}"
    left = sorted(p.name for p in case.folder.iterdir() if p.name.startswith("."))
    assert not left, f"{case.label}: temporary files left: {left}"


def test_headers_state_version_robot_gravity_and_parameters(case):
    robot = case.robot
    for fmt in ("c", "numpy", "jax"):
        for path in case.files.get(fmt, []):
            text = path.read_text()
            head = text[: text.index("*/")] if path.suffix in (".c", ".h") else text.split('"""')[1]
            assert f"armdyn {armdyn.__version__}" in head, f"{case.label}: {path.name}: version"
            assert robot.name in head, f"{case.label}: {path.name}: robot name"
            gravity = "(" + ", ".join(repr(float(g)) for g in robot.gravity) + ")"
            assert gravity in head, f"{case.label}: {path.name}: gravity {gravity}"
            if robot.arm is not None:
                for i, link in enumerate(robot.arm.links, start=1):
                    line = f"link {i}: L={link.L!r} r={link.r!r} m={link.m!r} Izz={link.Izz!r}"
                    assert line in head, f"{case.label}: {path.name}: {line}"
            if robot.dh is not None:
                for i, link in enumerate(robot.dh.links, start=1):
                    assert f"link {i}: {link.joint} a={float(link.a)!r}" in head, (
                        f"{case.label}: {path.name}: DH link {i}"
                    )


@pytest.fixture(scope="module")
def libraries(case, tmp_path_factory):
    """Return {flags label: ctypes library} of the exported C, with and without -O2."""
    libs = {}
    for label, extra in (("-O2", ["-O2"]), ("no -O2", [])):
        out = tmp_path_factory.mktemp(f"lib-{case.label}") / f"lib{case.name}.so"
        cmd = ["gcc", *CFLAGS, *extra, f"{case.name}.c", "-o", str(out), "-lm"]
        done = subprocess.run(cmd, cwd=case.folder, capture_output=True, text=True)
        assert done.returncode == 0 and not done.stderr, f"{case.label} {label}: {done.stderr}"
        libs[label] = ctypes.CDLL(str(out))
    return libs


def c_functions(lib, name):
    arr = ndpointer(np.float64, flags="C_CONTIGUOUS")
    explicit, batch, torques = (
        getattr(lib, f"{name}_{f}") for f in ("explicit", "explicit_batch", "torques")
    )
    explicit.argtypes, explicit.restype = [arr] * 5, None
    batch.argtypes, batch.restype = [ctypes.c_long] + [arr] * 5, None
    torques.argtypes, torques.restype = [arr] * 4, None
    return explicit, batch, torques


def test_c_header_defines_sizes_and_prototypes(case):
    header = (case.folder / f"{case.name}.h").read_text()
    n, big = case.robot.n, case.name.upper()
    assert re.search(rf"^#define {big}_N {n}$", header, re.M), f"{case.label}: {big}_N"
    assert re.search(rf"^#define {big}_NPAIRS {n * (n - 1) // 2}$", header, re.M), (
        f"{case.label}: {big}_NPAIRS"
    )
    for f in ("explicit", "explicit_batch", "torques"):
        assert f"void {case.name}_{f}(" in header, f"{case.label}: prototype of {f}"
    source = (case.folder / f"{case.name}.c").read_text()
    includes = re.findall(r"^#include\s*(\S+)", source, re.M)
    assert includes == ["<math.h>", f'"{case.name}.h"'], f"{case.label}: includes {includes}"


def test_c_explicit_batch_and_torques_equal_pinocchio(case, libraries):
    n, p = case.robot.n, case.robot.n * (case.robot.n - 1) // 2
    count = len(case.samples)
    for flags, lib in libraries.items():
        explicit, batch, torques = c_functions(lib, case.name)
        label = f"{case.label} C {flags}"
        shapes = ((count, n, n), (count, n, p), (count, n, n), (count, n))
        BM, BB, BC, BG = (np.full(shape, np.nan) for shape in shapes)
        batch(count, np.ascontiguousarray(case.samples), BM, BB, BC, BG)
        for s, q in enumerate(case.samples):
            want = reference(case.robot, q)
            out = [np.full(shape, np.nan) for shape in ((n, n), (n, p), (n, n), n)]
            explicit(np.ascontiguousarray(q), *out)
            assert not any(np.isnan(x).any() for x in out), f"{label}: an output left unwritten"
            assert_terms(out, want, f"{label}, sample {s}")
            assert_terms((BM[s], BB[s], BC[s], BG[s]), want, f"{label} batch, sample {s}")
            qd, qdd = case.rates[s]
            tau = np.full(n, np.nan)
            torques(np.ascontiguousarray(q), qd.copy(), qdd.copy(), tau)
            assert_close(tau, rnea(case.robot, q, qd, qdd), f"{label} torques, sample {s}")
        for term, x in zip("MBCG", (BM, BB, BC, BG)):
            assert not np.isnan(x).any(), f"{label}: batch {term} left unwritten"


def load_module(path, name):
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def imported(path):
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            names.add("." * node.level + (node.module or ""))
    return names


def test_numpy_module_imports_only_numpy_and_equals_pinocchio(case):
    path = case.files["numpy"][0]
    names = imported(path)
    assert names <= {"numpy", "math"}, f"{case.label}: numpy module imports {names}"
    mod = load_module(path, f"export_np_{case.label}")
    n = case.robot.n
    assert mod.N_JOINTS == n, f"{case.label}: N_JOINTS"
    assert tuple(mod.GRAVITY) == tuple(case.robot.gravity), f"{case.label}: GRAVITY"
    assert [tuple(x) for x in mod.PAIRS] == [(j + 1, k + 1) for j, k in pairs(n)], case.label
    batch = mod.explicit(case.samples)
    for s, q in enumerate(case.samples):
        want = reference(case.robot, q)
        assert_terms(mod.explicit(q), want, f"{case.label} numpy (n,), sample {s}")
        assert_terms([x[s] for x in batch], want, f"{case.label} numpy (count, n), sample {s}")
    qd, qdd = case.rates[:, 0], case.rates[:, 1]
    tau = mod.torques(case.samples, qd, qdd)
    for s, q in enumerate(case.samples):
        want = rnea(case.robot, q, qd[s], qdd[s])
        assert_close(tau[s], want, f"{case.label} numpy torques, sample {s}")
        assert_close(mod.torques(q, qd[s], qdd[s]), want, f"{case.label} numpy torques (n,)")


@pytest.fixture(scope="module")
def jax_x64():
    """jax with float64; XLA's backend unoptimised (compiles in half the time, same numbers)."""
    os.environ.setdefault("XLA_FLAGS", "--xla_backend_optimization_level=0")
    jax = pytest.importorskip("jax")
    before = jax.config.jax_enable_x64
    jax.config.update("jax_enable_x64", True)
    yield jax
    jax.config.update("jax_enable_x64", before)


def test_jax_module_under_jit_vmap_and_grad_equals_pinocchio(case, jax_x64):
    jax = jax_x64
    path = case.files["jax"][0]
    names = imported(path)
    assert names <= {"jax", "jax.numpy"}, f"{case.label}: jax module imports {names}"
    assert 'jax.config.update("jax_enable_x64", True)' in path.read_text(), case.label
    if case.label == "panda":
        pytest.skip("Panda: XLA compiles its 9000 operations for ~20 s; same text as numpy's")
    mod = load_module(path, f"export_jax_{case.label}")
    w = np.linspace(1.0, 2.0, case.robot.n)

    def scalar(q, qd, qdd):
        return (w * mod.torques(q, qd, qdd)).sum()

    @jax.jit
    def everything(Q, QD, QDD):  # one compilation: jit of vmap, and of grad
        return (
            jax.vmap(mod.explicit)(Q),
            jax.vmap(mod.torques)(Q, QD, QDD),
            jax.vmap(jax.grad(scalar))(Q, QD, QDD),
        )

    QD, QDD = case.rates[:, 0], case.rates[:, 1]
    terms, tau, grad = (
        jax.tree_util.tree_map(np.asarray, x) for x in everything(case.samples, QD, QDD)
    )
    h, eye = 1e-6, np.eye(case.robot.n)
    for s, q in enumerate(case.samples):
        label = f"{case.label} jit(vmap), sample {s}"
        assert_terms([x[s] for x in terms], reference(case.robot, q), label)
        assert_close(tau[s], rnea(case.robot, q, QD[s], QDD[s]), f"{label}: torques")
        numeric = [
            w
            @ (
                rnea(case.robot, q + h * e, QD[s], QDD[s])
                - rnea(case.robot, q - h * e, QD[s], QDD[s])
            )
            / (2 * h)
            for e in eye
        ]
        err = np.abs(grad[s] - numeric).max()
        assert err <= 1e-6 * max(1.0, np.abs(numeric).max()), f"{label}: grad error {err:.3g}"


def test_casadi_files_load_and_equal_pinocchio(case):
    casadi = pytest.importorskip("casadi")
    explicit_path, torques_path = case.files["casadi"]
    explicit = casadi.Function.load(str(explicit_path))
    torques = casadi.Function.load(str(torques_path))
    n, p = case.robot.n, case.robot.n * (case.robot.n - 1) // 2
    assert explicit.name() == f"{case.name}_explicit", f"{case.label}: {explicit.name()}"
    assert torques.name() == f"{case.name}_torques", f"{case.label}: {torques.name()}"
    shapes = [explicit.size_out(i) for i in range(4)]
    assert shapes == [(n, n), (n, p), (n, n), (n, 1)], f"{case.label}: casadi shapes {shapes}"
    for i in range(4):
        assert explicit.sparsity_out(i).is_dense(), f"{case.label}: output {i} not dense"
    for s, q in enumerate(case.samples):
        got = [np.array(x) for x in explicit(q)]
        want = reference(case.robot, q)
        assert_terms(got[:3] + [got[3].ravel()], want, f"{case.label} casadi, sample {s}")
        qd, qdd = case.rates[s]
        tau = np.array(torques(q, qd, qdd)).ravel()
        assert_close(tau, rnea(case.robot, q, qd, qdd), f"{case.label} casadi torques {s}")


# ---- the command line, the API's other entries, bad input -------------------------------


def cli(argv, capsys):
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def snapshot(folder):
    files = sorted(folder.rglob("*"))
    return [(str(p.relative_to(folder)), p.read_bytes() if p.is_file() else None) for p in files]


def test_cli_writes_c_and_numpy_and_prints_the_files(tmp_path, capsys):
    out = tmp_path / "new" / "folder"
    code, text, err = cli(["export", "--format", "c", "-o", str(out)], capsys)
    assert code == 0 and not err, f"cli c: exit {code}, {err}"
    written = [
        line.removeprefix("wrote ") for line in text.splitlines() if line.startswith("wrote ")
    ]
    assert written == [str(out / "three_link.h"), str(out / "three_link.c")], f"cli c: {text}"
    assert "gravity" in text, f"cli c: the gravity is stated: {text}"
    argv = ["export", str(REPO / "urdf" / "rp_arm.toml"), "--format", "numpy", "-o", str(out)]
    code, text, err = cli([*argv, "--name", "My_arm2"], capsys)
    assert code == 0 and str(out / "My_arm2.py") in text, f"cli numpy --name: {text} {err}"
    mod = load_module(out / "My_arm2.py", "export_cli_rp")
    robot = armdyn.load(REPO / "urdf" / "rp_arm.toml")
    q = np.array([0.3, 0.6])
    assert_terms(mod.explicit(q), reference(robot, q), "cli numpy rp_arm")


def test_robot_export_equals_armdyn_export(tmp_path):
    robot = armdyn.load()
    a = robot.export("numpy", tmp_path / "a", name="arm")
    b = armdyn.export(robot, "numpy", tmp_path / "b", name="arm")
    assert [p.name for p in a] == [p.name for p in b] == ["arm.py"], "Robot.export: files"
    assert a[0].read_text() == b[0].read_text(), "Robot.export: same text as armdyn.export"
    assert "export" in armdyn.__all__, "armdyn.export is public"


def test_robot_text_never_reaches_the_code(tmp_path):
    evil = 'evil */ """ ??/ \\ #define x 1'
    arm = armdyn.Arm(links=(armdyn.Link(L=1.0, r=0.5, m=2.0, Izz=0.1),), name=evil)
    robot = armdyn.load(arm)
    files = [p for fmt in ("c", "numpy") for p in armdyn.export(robot, fmt, tmp_path)]
    names = [p.name for p in files]
    assert names == [f"evil_define_x_1{ext}" for ext in (".h", ".c", ".py")], f"evil: {names}"
    for path in files:
        text = path.read_text()
        for bad in ("*/ ", '"""  ', "??", "\\", "#define x"):
            assert bad not in text, f"evil name: {bad!r} in {path.name}"
    for path in files[:2]:
        assert path.read_text().count("*/") == 1, f"evil name: one comment in {path.name}"
    cmd = ["gcc", *CFLAGS, "-O2", "evil_define_x_1.c", "-o", "libevil.so", "-lm"]
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, f"evil name: gcc {done.stderr}"
    mod = load_module(files[2], "export_evil")
    assert_terms(mod.explicit([0.4]), reference(robot, [0.4]), "evil name numpy")


BAD = [
    pytest.param(["--format", "fortran"], "invalid choice: 'fortran'", id="unknown-format"),
    pytest.param(["--name", "1abc"], "NAME '1abc' is not allowed; a C identifier", id="1abc"),
    pytest.param(["--name", "a-b"], "NAME 'a-b' is not allowed", id="a-b"),
    pytest.param(["--name", "x*/y"], "NAME 'x*/y' is not allowed", id="comment-end"),
    pytest.param(["--name", "a" * 65], "at most 64 characters", id="too-long"),
    pytest.param(["--name", "ab\n"], "NAME 'ab", id="newline"),
    pytest.param(["--name", ""], "NAME '' is not allowed", id="empty"),
    pytest.param(["erd:baxter"], "baxter: has no closed form to export: 19 joints", id="baxter"),
]


@pytest.mark.parametrize(("extra", "message"), BAD)
def test_bad_input_exits_2_with_one_line_and_writes_nothing(extra, message, tmp_path, capsys):
    argv = ["export", "--format", "c", "-o", str(tmp_path / "out"), *extra]
    code, out, err = cli(argv, capsys)
    label = " ".join(extra)
    assert code == 2, f"{label}: exit {code}"
    assert err.startswith("armdyn: error: ") and err.count("\n") == 1, f"{label}: {err!r}"
    assert message in err, f"{label}: {message!r} not in {err!r}"
    assert "Traceback" not in err and not out, f"{label}: output {out!r}"
    assert list(tmp_path.iterdir()) == [], f"{label}: wrote {list(tmp_path.rglob('*'))}"


@pytest.mark.parametrize(
    ("output", "message"),
    [
        ("taken", "taken: exists and is not a folder"),
        ("taken/sub", "'{tmp}/taken' is not a folder"),
        ("", ": an empty path"),
    ],
    ids=["file", "under-a-file", "empty"],
)
def test_an_output_that_is_no_folder_is_refused(output, message, tmp_path, capsys):
    (tmp_path / "taken").write_text("mine")
    before = snapshot(tmp_path)
    target = str(tmp_path / output) if output else ""
    code, out, err = cli(["export", "--format", "c", "-o", target], capsys)
    assert code == 2 and err.count("\n") == 1, f"-o {output!r}: exit {code}, {err!r}"
    assert message.format(tmp=tmp_path) in err, f"-o {output!r}: {err!r}"
    assert snapshot(tmp_path) == before, f"-o {output!r}: something written"


def test_casadi_names_follow_casadis_rule(tmp_path, capsys):
    pytest.importorskip("casadi")
    for name in ("_x", "a__b", "ab_"):
        argv = ["export", "--format", "casadi", "-o", str(tmp_path / "out"), "--name", name]
        code, out, err = cli(argv, capsys)
        assert code == 2 and f"NAME {name!r} is not allowed for casadi" in err, f"{name}: {err!r}"
        assert list(tmp_path.iterdir()) == [], f"casadi {name}: wrote something"


def test_api_errors_are_armdyn_and_value_errors(tmp_path):
    from armdyn.codegen.export import ExportError

    with pytest.raises(ExportError, match=r"unknown export format 'fortran'; allowed: c, numpy"):
        armdyn.export(armdyn.load(), "fortran", tmp_path)
    assert issubclass(ExportError, armdyn.ArmdynError), "api: an ArmdynError"
    assert issubclass(ExportError, ValueError), "api: a ValueError"
    assert list(tmp_path.iterdir()) == [], "api: wrote something"


def test_a_missing_library_is_refused_with_the_install_line(tmp_path, capsys, monkeypatch):
    from armdyn.codegen import export as mod

    missing = dataclasses.replace(mod.FORMATS["jax"], requires="armdyn_no_such_module")
    monkeypatch.setitem(mod.FORMATS, "jax", missing)
    assert "jax" not in mod.available_formats(), "available_formats lists a missing library"
    assert {"c", "numpy"} <= set(mod.available_formats()), "c and numpy are always available"
    with pytest.raises(mod.FormatUnavailableError, match=re.escape('pip install "armdyn[export]"')):
        armdyn.export(armdyn.load(), "jax", tmp_path / "out")
    code, out, err = cli(["export", "--format", "jax", "-o", str(tmp_path / "out")], capsys)
    assert code == 2 and 'pip install "armdyn[export]"' in err, f"missing jax: {err!r}"
    assert list(tmp_path.iterdir()) == [], "missing jax: wrote something"


@pytest.mark.parametrize("broken_file", [0, 1], ids=["first-file", "second-file"])
def test_a_failed_write_leaves_nothing_new(broken_file, tmp_path, monkeypatch):
    from armdyn.codegen import export as mod

    keep = tmp_path / "keep"
    keep.mkdir()
    (keep / "three_link.h").write_text("old")  # replaced only when every file is written
    real = mod.FORMATS["c"].writers

    def broken(path):
        raise OSError(28, "No space left on device")

    def failing(*args):
        writers = real(*args)
        return {f: broken if k == broken_file else w for k, (f, w) in enumerate(writers.items())}

    monkeypatch.setitem(mod.FORMATS, "c", dataclasses.replace(mod.FORMATS["c"], writers=failing))
    before = snapshot(tmp_path)
    for folder in (keep, tmp_path / "new" / "deeper"):
        label = f"file {broken_file} failing in {folder.relative_to(tmp_path)}"
        with pytest.raises(mod.ExportError, match="No space left on device"):
            armdyn.export(armdyn.load(), "c", folder)
        assert snapshot(tmp_path) == before, f"{label}: left {snapshot(tmp_path)}"


def test_one_link_arm_has_no_pairs_in_any_format(tmp_path):
    robot = armdyn.load(armdyn.Arm(links=(armdyn.Link(L=0.7, r=0.3, m=1.5, Izz=0.05),)))
    q, qd, qdd = np.array([0.4]), np.array([0.9]), np.array([-0.3])
    want = reference(robot, q)
    files = {fmt: armdyn.export(robot, fmt, tmp_path, name="one") for fmt in FORMATS}
    cmd = ["gcc", *CFLAGS, "-O2", "one.c", "-o", "libone.so", "-lm"]
    done = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0 and not done.stderr, f"one link: gcc {done.stderr}"
    explicit, batch, torques = c_functions(ctypes.CDLL(str(tmp_path / "libone.so")), "one")
    out = [np.full(shape, np.nan) for shape in ((1, 1), (1, 0), (1, 1), 1)]
    explicit(q, *out)
    assert_terms(out, want, "one link C")
    tau = np.full(1, np.nan)
    torques(q, qd, qdd, tau)
    assert_close(tau, rnea(robot, q, qd, qdd), "one link C torques")
    mod = load_module(files["numpy"][0], "export_one")
    assert_terms(mod.explicit(q), want, "one link numpy")
    assert_close(mod.torques(q, qd, qdd), rnea(robot, q, qd, qdd), "one link numpy torques")
    if "casadi" in files:
        import casadi

        f = casadi.Function.load(str(files["casadi"][0]))
        assert f.size_out(1) == (1, 0), f"one link casadi B: {f.size_out(1)}"
        got = [np.array(x) for x in f(q)]
        assert_terms(got[:3] + [got[3].ravel()], want, "one link casadi")


@pytest.mark.parametrize("kind", ["fifo", "folder"])
def test_a_target_that_is_no_regular_file_is_refused(kind, tmp_path, capsys):
    target = tmp_path / "three_link.c"
    if kind == "fifo":
        os.mkfifo(target)
    else:
        target.mkdir()
    before = snapshot_names(tmp_path)
    code, out, err = cli(["export", "--format", "c", "-o", str(tmp_path)], capsys)
    assert code == 2 and "three_link.c: is not a regular file" in err, f"{kind}: {err!r}"
    assert snapshot_names(tmp_path) == before, f"{kind}: something written"


def snapshot_names(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))
