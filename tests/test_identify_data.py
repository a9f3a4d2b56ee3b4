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
