"""Nothing a robot file holds is ever run: names and file names pasted into generated code.

The payload creates a file ``PWNED`` in the command's working folder (a temp dir) if it
runs. It is carried by a parameters file's ``name``, a URDF ``<robot name>`` written with
XML character references (``&#10;`` newlines, ``&quot;`` quotes) and the robot file's own
file name; each goes through ``check``, ``view --animate free-fall --html`` and ``derive
--format python`` followed by importing the written module.
"""

from __future__ import annotations

import subprocess
import sys

import pytest

from armdyn.robot.params import planar_arm
from armdyn.robot.urdf import urdf_string
from tests.helpers import run_armdyn

PAYLOAD = 'x"""; __import__("os").system("touch PWNED"); """#'


def _params_text(name: str) -> str:
    arm = planar_arm(2)
    quoted = name.replace("\\", "\\\\").replace('"', '\\"')
    return f'name = "{quoted}"\n' + "".join(
        f"[[links]]\nL = {lk.L}\nr = {lk.r}\nm = {lk.m}\nIzz = {lk.Izz}\n" for lk in arm.links
    )


def _robot(tmp_path, carrier: str) -> str:
    if carrier == "toml name":
        path = tmp_path / "arm.toml"
        path.write_text(_params_text(PAYLOAD))
    elif carrier == "urdf name":
        encoded = (
            "x&#10;&quot;&quot;&quot;&#10;__import__(&quot;os&quot;).system("
            "&quot;touch PWNED&quot;)&#10;&quot;&quot;&quot;#"
        )
        text = urdf_string(planar_arm(2)).replace('name="planar_2"', f'name="{encoded}"', 1)
        path = tmp_path / "arm.urdf"
        path.write_text(text)
    else:
        path = tmp_path / f"{PAYLOAD}.toml"
        path.write_text(_params_text("plain"))
    return str(path)


def _commands(robot: str, tmp_path) -> list[list[str]]:
    return [
        ["check", robot, "--samples", "2"],
        ["view", robot, "--animate", "free-fall", "--html", str(tmp_path / "out.html")],
        ["derive", robot, "--quiet", "--format", "python", "-o", str(tmp_path / "mod.py")],
    ]


@pytest.mark.parametrize("carrier", ["toml name", "urdf name", "file name"])
@pytest.mark.parametrize("command", ["check", "view", "derive"])
def test_a_payload_in_the_robot_is_never_executed(tmp_path, carrier, command):
    robot = _robot(tmp_path, carrier)
    args = dict(zip(["check", "view", "derive"], _commands(robot, tmp_path)))[command]
    result = run_armdyn(*args, cwd=tmp_path, timeout=120)
    case = f"{carrier}/{command}"
    assert result.returncode == 0, f"{case}: exit {result.returncode}: {result.stderr[-800:]}"
    assert "Traceback" not in result.stderr, f"{case}: {result.stderr[-800:]}"
    if command == "derive":  # the written module, run in a process of its own
        ran = subprocess.run(
            [sys.executable, "-c", "import runpy; runpy.run_path('mod.py')"],
            cwd=tmp_path,
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert ran.returncode == 0, f"{case}: mod.py: exit {ran.returncode}: {ran.stderr[-800:]}"
    assert not (tmp_path / "PWNED").exists(), f"{case}: the payload ran"
