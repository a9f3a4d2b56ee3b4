"""The printer's walk (codegen.printer) and the C kernel source (codegen.c): the kernel's
grammar only, every written row stored once, no name of any input in any text."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest

import armdyn
from armdyn.codegen import c
from armdyn.codegen.closed import closed_form_graph
from armdyn.codegen.graph import Graph, GraphBuilder, GraphError
from armdyn.codegen.printer import TextPrinter, walk
from armdyn.robot.params import random_arm


class Recorder(TextPrinter):
    """Statements ``tK = expression``, inputs read as ``inK``."""

    FUNCTIONS = {"sin": "sin"}

    def input(self, k: int) -> str:
        return f"in{k}"

    def statement(self, name: str, expression: str) -> str:
        return f"{name} = {expression}"


def test_the_walk_binds_each_operation_once_arguments_first():
    g = GraphBuilder(["x", "y"])
    x, y = g.input(0), g.input(1)
    s = g.unary("sin", g.add(x, y))
    printer = Recorder()
    values = walk(g.graph([s, g.mul(s, s), g.num(0.0), x, g.num(-2.5)]), printer)
    want = ["t2 = in0 + in1", "t3 = sin(t2)", "t4 = t3 * t3"]
    assert printer.lines == want, f"one statement per operation: {printer.lines}"
    assert values == ["t3", "t4", None, "in0", "(-2.5)"], f"the outputs' values: {values}"


NUMBER = r"(?:\(-[0-9.e+-]+\)|[0-9.e+-]+)"
VALUE = rf"(?:[tx]\d+|{NUMBER})"
CALL = r"(?:cos|sin|sqrt|fabs|cosh|sinh|_ZGV[bd]N[24]v_(?:cos|sin))"
ARGS = r"\(double \*restrict b, const double \*restrict q, long ld, long"
GRAMMAR = [
    re.compile(line)
    for line in (
        r"double cos\(double\), sin\(double\), sqrt\(double\), fabs\(double\);",
        r"typedef double vdu? __attribute__\(\(vector_size\((16|32)\)(, aligned\(8\))?\)\);",
        r"vd _ZGV[bd]N[24]v_cos\(vd\), _ZGV[bd]N[24]v_sin\(vd\);",
        rf"(static )?void armdyn_part[01]{ARGS} r, (vd|double) \*restrict s\);?",
        rf"void armdyn_kernel{ARGS} start, long stop\)",
        r"[{}]?",
        r"  (vd|double) s\[\d+\];",
        r"  for \(long r = start; r < stop; r \+= [124]\) \{",
        r"    armdyn_part[01]\(b, q, ld, r, s\);",
        r"  \}",
        r"const long armdyn_shape\[3\] = \{\d+, \d+, [124]\};",
        r'const char armdyn_key\[65\] = "[0-9a-f]*";',
        r"  const double x\d+ = q\[r \* \d+ \+ \d+\];",
        r"  const vd x\d+ = \{q\[\(r \+ 0\) \* \d+ \+ \d+\]"
        r"(, q\[\(r \+ [123]\) \* \d+ \+ \d+\])+\};",
        rf"  (\*\(vdu \*\)&)?b\[\d+ \* ld \+ r\] = (?:{VALUE}|\(vd\)\{{0\}} \+ {NUMBER});",
        rf"  const (vd|double) t\d+ = (?:-{VALUE}|{CALL}\({VALUE}\)|{VALUE} [-+*/] {VALUE});",
        r"  s\[\d+\] = t\d+;",
        r"  const (vd|double) t\d+ = s\[\d+\];",
    )
]
HOSTILE = 'x"); system("touch /tmp/armdyn-pwned"); /* */ #include <stdlib.h>'


@pytest.mark.parametrize("lanes", [1, 2, 4])
@pytest.mark.parametrize("units", [1, 2])
def test_the_kernel_source_holds_only_the_kernels_grammar(lanes, units, monkeypatch):
    robot = armdyn.load(dataclasses.replace(random_arm(3, seed=3), name=HOSTILE))
    assert robot.name == HOSTILE, "the hostile name is the robot's"
    graph, case = closed_form_graph(robot), f"{lanes} lanes, {units} units"
    monkeypatch.setattr(c, "SPLIT_OPS", 10 if units == 2 else c.SPLIT_OPS)
    sources = c.kernel_sources(graph, lanes)
    assert len(sources) == units, f"{case}: {len(sources)} translation units"
    text = "\n".join(sources)
    for number, line in enumerate(text.split("\n"), 1):
        assert any(p.fullmatch(line) for p in GRAMMAR), f"{case}: line {number}: {line!r}"
    for piece in ("system", "include", "/*", "pwned"):
        assert piece not in text, f"{case}: {piece!r} of the robot's name in the C source"
    assert text.count('"') == 2, f"{case}: one string, the (empty) key"
    stores = Counter(int(row) for row in re.findall(r"b\[(\d+) \* ld \+ r\] =", text))
    written = list(range(3 + len(graph.outputs)))
    assert sorted(stores) == written, f"{case}: q and every output stored, exact zeros too"
    assert set(stores.values()) == {1}, f"{case}: each row stored once"


def test_what_the_kernel_cannot_print_is_refused():
    graph = closed_form_graph(armdyn.load(None))
    with pytest.raises(ValueError, match="lanes=3; allowed: 1, 2, 4"):
        c.kernel_source(graph, 3)
    g = GraphBuilder(["x"])
    with pytest.raises(ValueError, match="the kernel takes no powers"):
        c.kernel_source(g.graph([g.pow(g.input(0), g.num(3.0))]))
    infinite = Graph(("x",), (("in", 0), ("num", float("inf")), ("mul", 0, 1)), (2,))
    with pytest.raises(GraphError, match=r"the number inf cannot be printed; finite numbers can"):
        c.kernel_source(infinite)


def test_a_hostile_urdf_robot_name_runs_nowhere(tmp_path, monkeypatch):
    """A robot name holding Python, through ``derive --format python`` and ``check``."""
    from armdyn.cli import main

    urdf, toml = tmp_path / "arm.urdf", Path("urdf/three_link.toml").resolve()
    monkeypatch.chdir(tmp_path)
    assert main(["urdf", str(toml), "-o", str(urdf)]) == 0, "urdf written"
    name = "x&#10;&quot;&quot;&quot;; __import__(&quot;os&quot;).system(&quot;touch PWNED&quot;)#"
    urdf.write_text(urdf.read_text().replace('<robot name="three_link"', f'<robot name="{name}"'))
    out = tmp_path / "mod.py"
    assert main(["derive", str(urdf), "--format", "python", "-o", str(out), "--quiet"]) == 0, (
        "hostile name: derive --format python written"
    )
    assert main(["check", str(urdf), "--samples", "3"]) == 0, "hostile name: check passes"
    subprocess.run(
        [sys.executable, "-c", "import mod; mod.explicit_form([0.1, 0.2, 0.3])"],
        cwd=tmp_path,
        check=True,
        capture_output=True,
    )
    assert not (tmp_path / "PWNED").exists(), "nothing executed"
    text = out.read_text()
    assert '"""; __import__("os")' not in text, "the name only comment-safe in the module"
