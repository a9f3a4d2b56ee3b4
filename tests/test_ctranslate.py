"""The C translation of the generated batch program: its grammar and what it refuses."""

from __future__ import annotations

import ast
import dataclasses
import re

import pytest

import armdyn
from armdyn.engine.closed import zero_rows
from armdyn.engine.ctranslate import SYMBOL, translate
from armdyn.errors import NativeError
from armdyn.params import random_arm

LINE = re.compile(
    r"\s*(?:w\d+|b\[\d+ \* ld \+ r\]) = "
    r"(?:-?(?:tan|cos|sin|sqrt)?\(?(?:w\d+|\(-?[0-9.e+-]+\))\)?"
    r"|(?:w\d+|\(-?[0-9.e+-]+\)) [-+*/] (?:w\d+|\(-?[0-9.e+-]+\)));"
)
FRAME = {
    "double tan(double), cos(double), sin(double), sqrt(double);",
    f"void {SYMBOL}(double *restrict b, const double *restrict q, long ld, long start, long stop)",
    "{",
    "  for (long r = start; r < stop; ++r) {",
    "  }",
    "}",
    "",
}
DECLARATION = re.compile(r" +double w\d+ = (?:q\[r \* \d+ \+ \d+\]|0\.0);")


VECTOR_FRAME = [
    re.compile(p)
    for p in (
        r"typedef double armdyn_vd __attribute__\(\(vector_size\((16|32)\)\)\);",
        r"armdyn_vd _ZGV[bd]N[24]v_cos\(armdyn_vd\), _ZGV[bd]N[24]v_sin\(armdyn_vd\);",
        r"  for \(long r0 = start; r0 < stop; r0 \+= [24]\) \{",
        r"    long m = stop - r0 < [24] \? stop - r0 : [24];",
        r"    armdyn_vd x\d+;",
        r"    for \(long i = 0; i < [24]; \+\+i\) \{",
        r"      x\d+\[i\] = i < m \? q\[\(r0 \+ i\) \* \d+ \+ \d+\] : 0\.0;",
        r"    \}",
        r"    armdyn_vd [cs]q\d+ = _ZGV[bd]N[24]v_(cos|sin)\(x\d+\);",
        r"    for \(long i = 0; i < m; \+\+i\) \{",
        r"      long r = r0 \+ i;",
        r"\s*w\d+ = [cs]q\d+\[i\];",
    )
]


@pytest.mark.parametrize("lanes", [1, 2, 4])
@pytest.mark.parametrize("name", [None, "erd:double_pendulum"])
def test_the_c_source_holds_only_rows_block_entries_and_numbers(name, lanes):
    robot = armdyn.load(name)
    module = armdyn.compile(robot).module
    source = translate(module.tree, robot.n, zero_rows(robot.n), lanes)
    for number, line in enumerate(source.split("\n"), 1):
        assert (
            line in FRAME
            or DECLARATION.fullmatch(line)
            or LINE.fullmatch(line)
            or any(p.fullmatch(line) for p in VECTOR_FRAME)
        ), f"{robot.name}, {lanes} lanes: C line {number} is of the translator's grammar: {line!r}"
    vector = "_ZGV" in source
    assert vector == (lanes > 1 and "cos(" in ast.unparse(module.tree)), (
        f"{robot.name}: vector cos/sin exactly when lanes > 1 and the code takes cos/sin"
    )
    skipped = {int(k) for k in re.findall(r"b\[(\d+) \* ld \+ r\] =", source)} & zero_rows(robot.n)
    assert not skipped, f"{robot.name}: no store into a structurally zero entry"


def test_a_robot_name_never_reaches_the_c_source():
    name = 'x"); system("touch /tmp/armdyn-pwned"); /* */ #include <stdlib.h>'
    robot = armdyn.load(dataclasses.replace(random_arm(2, seed=3), name=name))
    assert robot.name == name, "the hostile name is the robot's"
    source = translate(armdyn.compile(robot).module.tree, 2, zero_rows(2))
    for piece in ("system", "include", '"', "/*", "armdyn-pwned"):
        assert piece not in source, f"C source holds no {piece!r} of the robot's name"


BATCH = """
def batch(q, M, B, C, G, W=None, P=PARAMETERS):
    \"\"\"Fill M, B, C, G.\"\"\"
    if W is None:
        W = _np.empty((4, len(q)))
    W[:2] = q.T
    w0, w1, w2, w3, *_ = W
    {statement}
"""


def _translate(statement: str) -> str:
    return translate(ast.parse(BATCH.format(statement=statement)), 2)


def test_the_generators_statements_are_translated():
    source = _translate(
        "_np.add(w0, w1, out=w2); _np.tan(w2, out=w3); _np.negative(-2.5, out=w2); "
        "_np.copyto(w3, w2); M[:, 1, 0] = w3; G[:, 1] = 0.25; _np.divide(1, w3, out=B[:, 1, 0])"
    )
    body = [line.strip() for line in source.split("\n")]
    for line in (
        "w2 = w0 + w1;",
        "w3 = tan(w2);",
        "w2 = -(-2.5);",
        "w3 = w2;",
        "b[4 * ld + r] = w3;",
        "b[13 * ld + r] = (0.25);",
        "b[7 * ld + r] = (1.0) / w3;",
    ):
        assert line in body, f"translated: {line}"


@pytest.mark.parametrize(
    ("statement", "message"),
    [
        ("_np.power(w0, 2, out=w2)", "the call 'power'"),
        ("_np.add(w0, P['m'], out=w2)", "an operand that is not a workspace row"),
        ("_np.add(w0, 'x', out=w2)", "an operand that is not a workspace row"),
        ("_np.add(w0, 1e999, out=w2)", "a number that is not finite"),
        ("_np.add(w0, 1" + "0" * 400 + ", out=w2)", "a number that is not finite"),
        ("_np.add(w0, w1, out=w2, where=w3)", "add with other arguments"),
        ("_np.negative(-w1, out=w2)", "a negated operand"),
        ("w2 = w0 + w1", "an operand that is not a workspace row"),
        ("w01 = w0", "an operand that is not a workspace row"),
        ("w12345678 = w0", "an operand that is not a workspace row"),
        ("w1 = W[2]", "an operand that is not a workspace row"),
        ("w0, w9 = W", "an operand that is not a workspace row"),
        ("W[1:] = q.T", "a store into something other than M, B, C, G"),
        ("W[:2] = q", "a store into something other than M, B, C, G"),
        ("wx = w0", "an operand that is not a workspace row"),
        ("print(w0)", "a call that is not numpy's"),
        ("_np.lib.add(w0, w1, out=w2)", "a call that is not numpy's"),
        ("M[:, 5, 0] = w1", "an entry index out of range"),
        ("B[:, 0, 1] = w1", "an entry index out of range"),
        ("M[1:, 0, 0] = w1", "a store into part of the batch"),
        ("q[:, 0] = w1", "a store into something other than M, B, C, G"),
        ("G[:, 0, 0] = w1", "a store into something other than M, B, C, G"),
        ("if w0:\n        w1 = w2", "a If statement"),
        ("for k in w0:\n        pass", "a For statement"),
        ("return w0", "a Return statement"),
    ],
)
def test_anything_else_is_refused(statement, message):
    with pytest.raises(NativeError, match=re.escape(message)):
        _translate(statement)


def test_vector_trig_only_for_joints_whose_rows_still_hold_q():
    source = translate(
        ast.parse(
            BATCH.format(
                statement="_np.cos(w0, out=w2); _np.add(w0, w1, out=w0); _np.sin(w0, out=w3); "
                "_np.sin(w1, out=w1); _np.cos(w1, out=w2)"
            )
        ),
        2,
        lanes=4,
    )
    body = [line.strip() for line in source.split("\n")]
    for line in ("w2 = cq0[i];", "w3 = sin(w0);", "w1 = sq1[i];", "w2 = cos(w1);"):
        assert line in body, f"translated: {line}"
    assert "armdyn_vd cq0 = _ZGVdN4v_cos(x0);" in body, "joint 1's cosine from the vector call"
    assert not any(line.startswith("armdyn_vd sq0") for line in body), "no unused vector sine"


def test_lanes_libmvec_has_no_functions_for_are_refused():
    with pytest.raises(NativeError, match="lanes=3; allowed: 1, 2, 4"):
        _translate_lanes(3)


def _translate_lanes(lanes: int) -> str:
    return translate(ast.parse(BATCH.format(statement="_np.cos(w0, out=w2)")), 2, lanes=lanes)
