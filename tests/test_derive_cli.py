"""``armdyn derive``: the 3-link arm's JSON is the solution set's, entry by entry; files; errors."""

import json
import re

import pytest
import sympy as sp

from armdyn.cli import main


@pytest.fixture(autouse=True)
def cache_dir(tmp_path, monkeypatch):
    monkeypatch.setenv("ARMDYN_CACHE_DIR", str(tmp_path / "cache"))


def seed_transcription():
    """The seed's parts (c)–(f), typed from the seed text (independent of armdyn)."""
    q1, q2, q3, g = sp.symbols("q1 q2 q3 g", real=True)
    L1, L2, r1, r2, r3 = sp.symbols("L1 L2 r1 r2 r3", real=True)
    m1, m2, m3, I1, I2, I3 = sp.symbols("m1 m2 m3 Izz1 Izz2 Izz3", real=True)
    c1, c2, c3 = sp.cos(q1), sp.cos(q2), sp.cos(q3)
    c12, c23, c123 = sp.cos(q1 + q2), sp.cos(q2 + q3), sp.cos(q1 + q2 + q3)
    s2, s3, s23 = sp.sin(q2), sp.sin(q3), sp.sin(q2 + q3)
    m11 = (
        m1 * r1**2
        + I1
        + m2 * (r2**2 + L1**2 + 2 * L1 * r2 * c2)
        + I2
        + m3 * (r3**2 + L1**2 + L2**2 + 2 * (L1 * L2 * c2 + L1 * r3 * c23 + L2 * r3 * c3))
        + I3
    )
    m12 = (
        m2 * (r2**2 + L1 * r2 * c2)
        + I2
        + m3 * (r3**2 + L2**2 + L1 * L2 * c2 + L1 * r3 * c23 + 2 * L2 * r3 * c3)
        + I3
    )
    m13 = m3 * (r3**2 + L1 * r3 * c23 + L2 * r3 * c3) + I3
    m22 = m2 * r2**2 + I2 + m3 * (r3**2 + L2**2 + 2 * L2 * r3 * c3) + I3
    m23 = m3 * (r3**2 + L2 * r3 * c3) + I3
    m33 = m3 * r3**2 + I3
    M = [[m11, m12, m13], [m12, m22, m23], [m13, m23, m33]]
    b112 = -2 * (m2 * L1 * r2 * s2 + m3 * L1 * (L2 * s2 + r3 * s23))
    b113 = -2 * m3 * (L1 * r3 * s23 + L2 * r3 * s3)
    B = [
        [b112, b113, b113],
        [0, -2 * m3 * L2 * r3 * s3, -2 * m3 * L2 * r3 * s3],
        [2 * m3 * L2 * r3 * s3, 0, 0],
    ]
    C = [
        [
            0,
            -m2 * L1 * r2 * s2 - m3 * L1 * (L2 * s2 + r3 * s23),
            -m3 * (L1 * r3 * s23 + L2 * r3 * s3),
        ],
        [m2 * L1 * r2 * s2 + m3 * L1 * (L2 * s2 + r3 * s23), 0, -m3 * L2 * r3 * s3],
        [m3 * (L1 * r3 * s23 + L2 * r3 * s3), m3 * L2 * r3 * s3, 0],
    ]
    G = [
        -(m1 * r1 * c1 + m2 * (L1 * c1 + r2 * c12) + m3 * (L1 * c1 + L2 * c12 + r3 * c123)) * g,
        -(m2 * r2 * c12 + m3 * (L2 * c12 + r3 * c123)) * g,
        -m3 * r3 * c123 * g,
    ]
    return {"M": M, "B": B, "C": C, "G": G}


def parse_entry(text):
    """Parse one entry of our own JSON (tests only): names mapped to plain real symbols."""
    local = {"sin": sp.sin, "cos": sp.cos}
    for name in set(re.findall(r"(?<![0-9.])[A-Za-z_][A-Za-z_0-9]*", text)) - {"sin", "cos"}:
        short = re.fullmatch(r"([cs])([1-3]+)", name)
        if short:
            angle = sum(sp.Symbol(f"q{d}", real=True) for d in short.group(2))
            local[name] = (sp.cos if short.group(1) == "c" else sp.sin)(angle)
        else:
            assert re.fullmatch(r"(q|L|r|m|Izz)[1-3]|g", name), f"unexpected name {name}"
            local[name] = sp.Symbol(name, real=True)
    return sp.parse_expr(
        text, local_dict=local, global_dict={"Integer": sp.Integer, "Float": sp.Float}
    )


def test_json_of_three_link_is_the_seed(capsys):
    assert main(["derive", "urdf/three_link.toml", "--format", "json", "--quiet"]) == 0, (
        "json: exit 0"
    )
    data = json.loads(capsys.readouterr().out)
    seed = seed_transcription()
    assert data["robot"] == "three_link" and data["gravity"] == [0.0, -9.81, 0.0], "header"
    for term in ("M", "B", "C"):
        for i, row in enumerate(seed[term]):
            for j, expected in enumerate(row):
                got = parse_entry(data[term][i][j])
                assert sp.simplify(got - expected) == 0, (
                    f"{term}[{i + 1},{j + 1}]: {data[term][i][j]} is not the seed's {expected}"
                )
    for i, expected in enumerate(seed["G"]):
        assert sp.simplify(parse_entry(data["G"][i]) - expected) == 0, f"G{i + 1} differs"


def test_markdown_uses_shorthands_and_states_gravity(capsys):
    assert main(["derive", "urdf/three_link.toml", "--quiet"]) == 0, "markdown: exit 0"
    out = capsys.readouterr().out
    for piece in ("c2", "s23", "c123", "m12 = ", "gravity: (0, -9.81, 0) m/s²", "three_link"):
        assert piece in out, f"markdown: {piece!r} missing"
    headings = [line for line in out.splitlines() if line.startswith("## ")]
    assert headings == [
        "## M(q): kinetic energy matrix, entries m_ij [kg·m²]",
        "## B(q): Coriolis matrix, entries 2b_ijk (j < k) [kg·m²]",
        "## C(q): centrifugal matrix, entries b_ijj [kg·m²]",
        "## G(q): gravity vector, entries G_i [N·m]",
    ], f"markdown: plain headings M, B, C, G expected, not the solution set's (c)–(f): {headings}"


def test_output_file_and_progress(tmp_path, capsys):
    target = tmp_path / "solution.toml"
    assert main(["derive", "urdf/three_link.toml", "--format", "toml", "-o", str(target)]) == 0, (
        "toml -o: exit 0"
    )
    captured = capsys.readouterr()
    assert captured.out == f"wrote {target} (toml, three_link, n = 3)\n", (
        "with -o only the note of what was written goes to stdout"
    )
    assert "deriving" in captured.err, f"progress expected on stderr: {captured.err!r}"
    assert target.read_text().startswith("# robot: three_link"), "toml file: header"
    assert main(["derive", "urdf/three_link.toml", "--format", "toml", "-o", str(target)]) == 0, (
        "second derive: exit 0"
    )
    assert "kept in memory" in capsys.readouterr().err, "second derive: the kept derivation"


def test_gravity_option_is_stated(capsys):
    assert (
        main(
            [
                "derive",
                "urdf/three_link.toml",
                "--gravity",
                "1,-9.81,0",
                "--quiet",
                "--format",
                "json",
            ]
        )
        == 0
    ), "--gravity 1,-9.81,0: exit 0"
    data = json.loads(capsys.readouterr().out)
    assert data["gravity"] == [1.0, -9.81, 0.0], f"gravity stated: {data['gravity']}"
    assert "g" not in data["parameters"], "off-axis gravity: numeric, no g symbol"


@pytest.mark.parametrize(
    "argv,needle",
    [
        (["derive", "--format", "pdf"], "invalid choice: 'pdf'"),
        (["derive", "nothere.toml"], "nothere.toml: no such file"),
        (["derive", "erd:nosuchrobot"], "no such example-robot-data robot"),
    ],
)
def test_bad_input_is_one_line_exit_2(argv, needle, capsys):
    try:
        status = main(argv)
    except SystemExit as exc:  # argparse's own errors
        status = exc.code
    err = capsys.readouterr().err
    assert status == 2, f"{argv}: exit {status}"
    assert err.startswith("armdyn: error: ") and err.count("\n") == 1, f"{argv}: {err!r}"
    assert needle in err, f"{argv}: {err!r} lacks {needle!r}"


def test_bad_output_folder_leaves_nothing(tmp_path, capsys):
    target = tmp_path / "missing" / "out.md"
    assert main(["derive", "urdf/three_link.toml", "--quiet", "-o", str(target)]) == 2, (
        "missing folder: exit 2"
    )
    err = capsys.readouterr().err
    assert "does not exist" in err and err.count("\n") == 1, f"bad -o: {err!r}"
    assert not target.parent.exists(), "bad -o: nothing may be created"
