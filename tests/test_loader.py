"""The one loader of generated code: only the generator's node types are compiled."""

from __future__ import annotations

import pytest

from armdyn.engine.loader import GeneratedCodeError, check_source, load_closed_form

GOOD = """
from math import cos, sin, sqrt, tan

import numpy as _np

N_JOINTS = 1
N_ROWS = 1
GRAVITY = (0.0, 0.0, -9.81)
PARAMETERS = {}


def single(q1, P=PARAMETERS):
    return (1.0, 0.0, cos(q1))


def batch(q, M, B, C, G, W=None, P=PARAMETERS):
    if W is None:
        W = _np.empty((1, len(q)))
    W[:1] = q.T
    w0, *_ = W
    _np.cos(w0, out=G[:, 0])
"""

HOSTILE = {
    "os import": "import os\n",
    "import as numpy": "import os as _np\n",
    "from os": "from os import system\n",
    "math other": "from math import e\n",
    "dunder name": "x = __import__('os')\n",
    "dunder attribute": "x = (1).__class__\n",
    "getattr": "x = getattr(1, 'real')\n",
    "eval": "eval('1')\n",
    "numpy attribute": "import numpy as _np\nx = _np.load\n",
    "lambda": "f = lambda: 1\n",
    "class": "class A:\n    pass\n",
    "loop": "for i in (1, 2):\n    pass\n",
    "with": "with x:\n    pass\n",
    "decorator": "def f():\n    pass\n@f\ndef g():\n    pass\n",
    "bytes": "x = b'1'\n",
    "global": "def f():\n    global x\n",
    "comprehension": "x = [y for y in ()]\n",
    "system call": "x = __import__('os').system('touch PWNED')\n",
    "builtins open": "open('PWNED', 'w').close()\n",
}


def test_generated_shape_loads():
    mod = load_closed_form(GOOD)
    assert (mod.n, mod.rows, mod.gravity) == (1, 1, (0.0, 0.0, -9.81)), "constants read"
    assert mod.single(0.0) == (1.0, 0.0, 1.0), "single runs"


@pytest.mark.parametrize("case", list(HOSTILE))
def test_foreign_code_is_refused_before_it_runs(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    source = GOOD + "\n" + HOSTILE[case]
    with pytest.raises(GeneratedCodeError) as info:
        load_closed_form(source)
    assert str(info.value).startswith("generated code holds"), f"{case}: {info.value}"
    assert not (tmp_path / "PWNED").exists(), f"{case}: nothing ran"


def test_missing_contract_names_and_syntax_errors():
    with pytest.raises(GeneratedCodeError, match="lacks"):
        load_closed_form("N_JOINTS = 1\n")
    with pytest.raises(GeneratedCodeError, match="does not parse"):
        check_source("def (:\n")
