"""DATA of ``armdyn identify`` (armdyn.identify.data): CSV and .npz read, bad files refused.

Each bad file is written in tmp_path and read: the error is a DataError (or, for size, an
InputFileError) with one line naming the file and the row or column.
"""

from __future__ import annotations

import numpy as np
import pytest

from armdyn.errors import ArmdynError, InputFileError
from armdyn.identify import data as data_module
from armdyn.identify.data import DataError, read_data

JOINTS = ("j1", "j2", "j3")


def _csv(tmp_path, header, rows, name="d.csv"):
    path = tmp_path / name
    lines = [",".join(header)] + [",".join(str(x) for x in row) for row in rows]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _good_rows(count=5, joints=3, rates=False):
    rows = []
    for k in range(count):
        q = [0.1 * k * (j + 1) for j in range(joints)]
        rows.append([0.01 * k, *q, *([0.5] * (2 * joints) if rates else []), *[1.0] * joints])
    return rows


def _header(joints=3, rates=False, names=None):
    labels = names or [str(j + 1) for j in range(joints)]
    kinds = ("q", "qd", "qdd", "tau") if rates else ("q", "tau")
    sep = "_" if names else ""
    return ["t"] + [f"{k}{sep}{x}" for k in kinds for x in labels]


def _error(tmp_path, header, rows, exc=DataError):
    path = _csv(tmp_path, header, rows)
    with pytest.raises(exc) as info:
        read_data(path, JOINTS)
    message = str(info.value)
    assert "\n" not in message and str(path) in message
    return message


def test_a_csv_with_numbered_columns_is_read_in_the_robots_order(tmp_path):
    data = read_data(_csv(tmp_path, _header(rates=True), _good_rows(rates=True)), JOINTS)
    assert data.joints == JOINTS and data.locked == () and data.count == 5
    assert data.q.shape == data.qd.shape == data.qdd.shape == data.tau.shape == (5, 3)
    np.testing.assert_allclose(data.q[2], [0.2, 0.4, 0.6])


def test_joint_names_replace_numbers_and_joints_left_out_are_locked(tmp_path):
    header = ["t", "q_j3", "q_j1", "tau_j3", "tau_j1"]
    rows = [[0.0, 3, 1, 30, 10], [0.1, 4, 2, 40, 20]]
    data = read_data(_csv(tmp_path, header, rows), JOINTS)
    assert data.joints == ("j1", "j3") and data.locked == ("j2",)
    np.testing.assert_array_equal(data.q, [[1, 3], [2, 4]])
    np.testing.assert_array_equal(data.tau, [[10, 30], [20, 40]])
    assert data.qd is None and data.qdd is None


def test_repeated_timestamps_are_allowed(tmp_path):
    rows = _good_rows()
    rows[2][0] = rows[1][0]
    assert read_data(_csv(tmp_path, _header(), rows), JOINTS).count == 5


def test_a_nan_or_inf_is_refused_naming_row_and_column(tmp_path):
    rows = _good_rows()
    rows[3][2] = "nan"
    assert "row 5, column 'q2'" in _error(tmp_path, _header(), rows)
    rows[3][2], rows[1][4] = 0.0, "inf"
    assert "row 3, column 'tau1'" in _error(tmp_path, _header(), rows)


def test_a_cell_that_is_not_a_number_is_refused_naming_the_row(tmp_path):
    rows = _good_rows()
    rows[0][1] = "x" * 20
    assert "row 2" in _error(tmp_path, _header(), rows)


def test_a_missing_tau_column_is_refused(tmp_path):
    header = ["t", "q1", "q2", "tau1"]
    assert "no tau column of joint j2" in _error(tmp_path, header, [[0, 1, 2, 3], [1, 1, 2, 3]])


def test_an_unknown_joint_name_is_refused_with_the_near_name(tmp_path):
    header = ["t", "q_j1", "q_jj2", "tau_j1", "tau_jj2"]
    message = _error(tmp_path, header, [[0, 1, 2, 3, 4], [1, 1, 2, 3, 4]])
    assert "no joint 'jj2'" in message and "did you mean" in message


def test_a_joint_number_out_of_range_and_an_unknown_column_are_refused(tmp_path):
    assert "no joint 4" in _error(tmp_path, ["t", "q4", "tau4"], [[0, 1, 2], [1, 1, 2]])
    assert "unknown column 'x1'" in _error(tmp_path, ["t", "x1"], [[0, 1], [1, 1]])


def test_time_running_backwards_is_refused_naming_the_sample(tmp_path):
    rows = _good_rows()
    rows[3][0] = 0.0
    assert "sample 4: time runs backwards" in _error(tmp_path, _header(), rows)


def test_a_row_of_the_wrong_width_is_refused(tmp_path):
    rows = _good_rows()
    rows[1] = rows[1][:-1]
    assert "row 3: 6 cells; the header has 7" in _error(tmp_path, _header(), rows)


def test_a_file_too_large_is_refused_while_reading(tmp_path, monkeypatch):
    monkeypatch.setattr(data_module, "MAX_DATA_FILE_BYTES", 100)
    rows = _good_rows(count=50)
    message = _error(tmp_path, _header(), rows, exc=InputFileError)
    assert "100" in message


def test_too_many_rows_are_refused(tmp_path, monkeypatch):
    monkeypatch.setattr(data_module, "MAX_DATA_ROWS", 3)
    assert "more than 3 rows" in _error(tmp_path, _header(), _good_rows())


def test_an_npz_is_read_without_pickles(tmp_path):
    path = tmp_path / "d.npz"
    t = np.linspace(0, 1, 4)
    np.savez(path, t=t, q=np.ones((4, 3)), tau=np.zeros((4, 3)), qd=np.ones((4, 3)))
    data = read_data(path, JOINTS)
    assert data.count == 4 and data.qd is not None and data.qdd is None


def test_an_npz_with_mismatched_lengths_is_refused(tmp_path):
    path = tmp_path / "d.npz"
    np.savez(path, t=np.linspace(0, 1, 4), q=np.ones((4, 3)), tau=np.zeros((5, 3)))
    with pytest.raises(DataError, match=r"d\.npz: array 'tau' has shape \(5, 3\)"):
        read_data(path, JOINTS)


def test_an_npz_with_objects_or_a_nan_is_refused(tmp_path):
    path = tmp_path / "o.npz"
    q = np.empty((2, 3), dtype=object)
    np.savez(path, t=np.array([0.0, 1.0]), q=q, tau=np.zeros((2, 3)))
    with pytest.raises(DataError, match="o.npz"):
        read_data(path, JOINTS)
    path = tmp_path / "n.npz"
    tau = np.zeros((2, 3))
    tau[1, 2] = np.nan
    np.savez(path, t=np.array([0.0, 1.0]), q=np.zeros((2, 3)), tau=tau)
    with pytest.raises(DataError, match="n.npz: array 'tau', sample 1: not finite"):
        read_data(path, JOINTS)


def test_a_file_that_is_not_an_npz_is_refused(tmp_path):
    path = tmp_path / "bad.npz"
    path.write_bytes(b"PK\x03\x04 not a zip")
    with pytest.raises(DataError, match="bad.npz: not a readable .npz"):
        read_data(path, JOINTS)


def test_errors_are_armdyn_errors(tmp_path):
    assert issubclass(DataError, ArmdynError)


def test_a_file_without_rows_is_refused(tmp_path):
    assert "0 samples over 0 s" in _error(tmp_path, _header(), [])


# ``armdyn identify`` on bad DATA: every attack through the command line, refused with one
# line naming the file and the row, column or array, and nothing written.

ROBOT = "urdf/three_link.urdf"  # joints joint1, joint2, joint3
NAMES = ("joint1", "joint2", "joint3")


def _motion(count=120, rate=50.0):
    """Return t, q, qd, qdd, tau of a smooth motion of ROBOT, torques by pinocchio.rnea."""
    import pinocchio as pin

    import armdyn

    model = armdyn.load(ROBOT).model
    t = np.arange(count) / rate
    w = np.array([1.1, 1.7, 2.3])  # [rad/s]
    q, qd, qdd = np.sin(np.outer(t, w)), np.cos(np.outer(t, w)) * w, -np.sin(np.outer(t, w)) * w**2
    data = model.createData()
    tau = np.array([pin.rnea(model, data, q[k], qd[k], qdd[k]) for k in range(count)])
    return t, q, qd, qdd, tau


def _table(count=120):
    header = ["t"] + [f"{k}{j}" for k in ("q", "qd", "qdd", "tau") for j in (1, 2, 3)]
    return header, np.column_stack(_motion(count)).tolist()


def _write_csv(path, header, rows, newline="\n", bom=False):
    text = newline.join(
        [",".join(header)]
        + [",".join(x if isinstance(x, str) else repr(x) for x in r) for r in rows]
    )
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + (text + newline).encode("utf-8"))
    return path


def _npz(path, **arrays):
    t, q, qd, qdd, tau = _motion(20)
    base = {"t": t, "q": q, "tau": tau}
    np.savez(path, **{**base, **arrays})
    return path


def _header_only_npy(shape) -> bytes:
    """Return a .npy of float64 whose header declares ``shape`` but holds 1 MB of zeros."""
    import io as _io

    buffer = _io.BytesIO()
    header = {"descr": "<f8", "fortran_order": False, "shape": shape}
    np.lib.format.write_array_header_1_0(buffer, header)
    return buffer.getvalue() + bytes(1_000_000)


def _zip(path, members: dict):
    import zipfile

    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, raw in members.items():
            archive.writestr(name, raw)
    return path


def _case_nan(d):
    header, rows = _table()
    rows[1][2] = "nan"
    return _write_csv(d / "nan.csv", header, rows), ["row 3", "column 'q2'"]


def _case_inf(d):
    header, rows = _table()
    rows[2][10] = "-inf"
    return _write_csv(d / "inf.csv", header, rows), ["row 4", "column 'tau1'"]


def _case_missing_tau(d):
    header, rows = _table()
    keep = [k for k, h in enumerate(header) if h != "tau3"]
    rows = [[r[k] for k in keep] for r in rows]
    return _write_csv(d / "notau.csv", [header[k] for k in keep], rows), ["tau column", "joint3"]


def _case_unknown_joint(d):
    header, rows = _table()
    header = ["t"] + [f"{k}_{j}" for k in ("q", "qd", "qdd", "tau") for j in NAMES]
    header[2] = "q_joint9"
    return _write_csv(d / "name.csv", header, rows), ["column 'q_joint9'", "no joint 'joint9'"]


def _case_backwards(d):
    header, rows = _table()
    rows[3][0] = rows[1][0]
    return _write_csv(d / "back.csv", header, rows), ["sample 4", "time runs backwards"]


def _case_too_few_samples(d):
    header, rows = _table(3)
    return _write_csv(d / "few.csv", header, rows), ["3 samples give 9 equations", "16 base"]


def _case_npz_lengths(d):
    return _npz(d / "len.npz", tau=np.zeros((19, 3))), ["array 'tau' has shape (19, 3)"]


def _case_npz_pickle(d):
    q = np.empty((20, 3), dtype=object)
    return _npz(d / "pickle.npz", q=q), ["array 'q' holds Python objects"]


def _case_npz_bomb_shape(d):
    t, q, _, _, tau = _motion(20)
    members = {"t.npy": _header_only_npy((10**9, 3)), "q.npy": b"", "tau.npy": b""}
    return _zip(d / "bomb.npz", members), ["array 't' declares shape (1000000000, 3)"]


def _case_npz_extra(d):
    return _npz(d / "extra.npz", torque=np.zeros((20, 3))), ["array 'torque' is not one of"]


def _case_npz_complex(d):
    return _npz(d / "complex.npz", q=np.zeros((20, 3), complex)), ["'q' has dtype complex128"]


def _case_npz_strings(d):
    return _npz(d / "text.npz", tau=np.full((20, 3), "1.0")), ["'tau' has dtype <U3"]


def _case_empty_csv(d):
    (d / "empty.csv").write_bytes(b"")
    return d / "empty.csv", ["no header line"]


def _case_empty_npz(d):
    (d / "empty.npz").write_bytes(b"")
    return d / "empty.npz", ["not a readable .npz"]


def _case_binary(d):
    (d / "binary.csv").write_bytes(bytes(range(256)) * 4)
    return d / "binary.csv", ["a binary file (a NUL at byte 0)"]


def _case_not_utf8(d):
    (d / "latin.csv").write_bytes(b"t,q1,tau1\n0,\xe9,1\n")
    return d / "latin.csv", ["not UTF-8 text (byte 12)"]


CASES = {
    "NaN": _case_nan,
    "inf": _case_inf,
    "missing tau column": _case_missing_tau,
    "unknown joint name": _case_unknown_joint,
    "time running backwards": _case_backwards,
    "fewer samples than base parameters": _case_too_few_samples,
    "npz mismatched lengths": _case_npz_lengths,
    "npz pickled object array": _case_npz_pickle,
    "npz header declaring a huge shape": _case_npz_bomb_shape,
    "npz extra array": _case_npz_extra,
    "npz complex": _case_npz_complex,
    "npz strings": _case_npz_strings,
    "empty csv": _case_empty_csv,
    "empty npz": _case_empty_npz,
    "binary file": _case_binary,
    "not UTF-8": _case_not_utf8,
}


def _refused_and_nothing_written(tmp_path, path, needles, case):
    from tests.helpers import assert_refused, run_armdyn

    before = sorted(p.name for p in tmp_path.iterdir())
    out = tmp_path / "out.json"
    result = run_armdyn("identify", ROBOT, str(path), "-o", str(out), "--quiet")
    assert_refused(result, str(path), *needles, case=case)
    assert sorted(p.name for p in tmp_path.iterdir()) == before, f"{case}: a file was written"


@pytest.mark.parametrize("case", list(CASES))
def test_the_command_refuses_bad_data_in_one_line_writing_nothing(tmp_path, case):
    path, needles = CASES[case](tmp_path)
    _refused_and_nothing_written(tmp_path, path, needles, case)


def test_the_command_refuses_a_file_too_large(tmp_path, monkeypatch):
    header, rows = _table()
    path = _write_csv(tmp_path / "large.csv", header, rows)
    monkeypatch.setattr(data_module, "MAX_DATA_FILE_BYTES", path.stat().st_size - 1)
    _refused_and_nothing_written(
        tmp_path, path, [f"larger than {path.stat().st_size - 1:,} bytes"], "too large"
    )


def test_a_zip_bomb_is_refused_from_the_zip_directory_before_decompressing(tmp_path, monkeypatch):
    # The member is 24 MB of zeros behind a true .npy header (24 kB compressed); the limit
    # is lowered so that it counts as a bomb, and decompressing anything is made to fail.
    import zipfile

    zeros = np.zeros((1_000_000, 3))
    buffer = __import__("io").BytesIO()
    np.save(buffer, zeros)
    path = _zip(tmp_path / "bomb.npz", {"t.npy": buffer.getvalue()})
    assert path.stat().st_size < 100_000, "the bomb is small"
    monkeypatch.setattr(data_module, "MAX_DATA_FILE_BYTES", 10_000_000)

    def never(*args, **kwargs):
        raise AssertionError("a member was decompressed")

    monkeypatch.setattr(zipfile.ZipFile, "open", never)
    needles = ["its arrays would decompress to 24000128 bytes; at most 10000000"]
    _refused_and_nothing_written(tmp_path, path, needles, "zip bomb")


@pytest.mark.parametrize("newline, bom", [("\r\n", False), ("\n", True), ("\r\n", True)])
def test_a_csv_with_a_bom_or_crlf_is_accepted(tmp_path, newline, bom):
    from tests.helpers import run_armdyn

    header, rows = _table()
    path = _write_csv(tmp_path / "ok.csv", header, rows, newline=newline, bom=bom)
    result = run_armdyn("identify", ROBOT, str(path), "--json", "--quiet")
    case = f"newline {newline!r}, BOM {bom}"
    assert result.returncode == 0, f"{case}: {result.stderr}"
    out = __import__("json").loads(result.stdout)
    assert out["samples"] == 120 and max(out["nrmse_fit"]) <= 1e-6, f"{case}: {out['nrmse_fit']}"


def test_an_npz_whose_zip_directory_understates_a_member_is_refused(tmp_path):
    # A member of 8 MB of zeros whose zip headers claim 1,000 bytes: zipfile stops at the
    # claimed size, so reading its .npy header already fails the CRC (nothing expands).
    import io as _io
    import struct

    buffer = _io.BytesIO()
    np.save(buffer, np.zeros(1_000_000))
    raw = bytearray(_zip(tmp_path / "x.npz", {"t.npy": buffer.getvalue()}).read_bytes())
    for signature, offset in ((b"PK\x03\x04", 22), (b"PK\x01\x02", 24)):
        at = raw.index(signature) + offset
        raw[at : at + 4] = struct.pack("<I", 1000)
    path = tmp_path / "lying.npz"
    path.write_bytes(bytes(raw))
    (tmp_path / "x.npz").unlink()
    needles = ["not a readable .npz (Bad CRC-32 for file 't.npy')"]
    _refused_and_nothing_written(tmp_path, path, needles, "understated member")
