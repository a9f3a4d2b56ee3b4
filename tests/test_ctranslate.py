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
DECLARATION = re.compile(r"    double w\d+ = (?:q\[r \* \d+ \+ \d+\]|0\.0);")


@pytest.mark.parametrize("name", [None, "erd:double_pendulum"])
def test_the_c_source_holds_only_rows_block_entries_and_numbers(name):
    robot = armdyn.load(name)
    module = armdyn.compile(robot).module
    source = translate(module.tree, robot.n, zero_rows(robot.n))
    for number, line in enumerate(source.split("\n"), 1):
        assert line in FRAME or DECLARATION.fullmatch(line) or LINE.fullmatch(line), (
            f"{robot.name}: C line {number} is of the translator's grammar: {line!r}"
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
        ("_np.add(w0, w1, out=w2, where=w3)", "add with other arguments"),
        ("_np.negative(-w1, out=w2)", "a negated operand"),
        ("w2 = w0 + w1", "an operand that is not a workspace row"),
        ("w01 = w0", "an operand that is not a workspace row"),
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
