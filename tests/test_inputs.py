"""Input checks the hostile corpus (tests/hostile/inputs/) cannot express: that the good inputs
next to the refused ones still pass and give the same numbers, the bounds at their edges, and
that a refusal comes before any work (fast)."""

from __future__ import annotations

import io
import time
import zipfile

import numpy as np
import pytest

from prm_sync import Model, ModelError, SimulationResult, config, simulate
from prm_sync import identification as idn
from prm_sync import results as results_module
from prm_sync.config.settings import BOUNDS, MAX_STEPS, finite_number, shown
from prm_sync.results import check_times, read_npz


@pytest.fixture(scope="module")
def model():
    return Model()


def _csv_log(path, n=40, bom=False):
    header = "t," + ",".join(f"X_{i}" for i in range(3)) + "," + \
        ",".join(f"tau_a_{i}" for i in range(4)) + "\n"
    rows = "".join(f"{k * 1e-3!r},0.75,{0.01 * float(np.sin(k / 7))!r},0,40,41,42,43\n"
                   for k in range(n))
    path.write_bytes((b"\xef\xbb\xbf" if bom else b"") + (header + rows).encode())
    return path


def test_a_csv_log_with_a_byte_order_mark_reads_as_without(model, tmp_path):
    plain = idn.load_log(model, _csv_log(tmp_path / "plain.csv"))
    marked = idn.load_log(model, _csv_log(tmp_path / "marked.csv", bom=True))
    assert sorted(marked.columns) == sorted(plain.columns) == ["X", "t", "tau_a"]
    for k in plain.columns:
        assert np.array_equal(marked.columns[k], plain.columns[k])
    assert marked.columns["t"][1] == 1e-3


def test_sample_times_must_increase_and_good_ones_pass():
    check_times(np.array([]), "x")          # nothing logged: nothing to compare
    check_times(np.array([3.0]), "x")
    check_times(np.array([0.0, 1e-9, 1.0]), "x")
    for t, row in (([0.0, 0.0], 1), ([0.0, 1.0, 0.5], 2), ([2.0, 1.0, 0.0], 1)):
        with pytest.raises(ModelError, match=f"row {row}") as err:
            check_times(np.array(t), "x.csv", line_offset=2)
        assert err.value.row == row and f"(line {row + 2})" in str(err.value)


def test_the_step_bound_is_the_table_and_is_checked_before_the_run(model):
    assert BOUNDS["steps"].upper == MAX_STEPS == 10**9
    assert BOUNDS["log_every"].upper == MAX_STEPS
    start = time.perf_counter()
    with pytest.raises(ModelError, match="periods"):
        simulate(model, duration=0.01, period=1e-12)   # 1e10 periods
    with pytest.raises(ModelError, match="periods"):
        simulate(model, duration=1e5 + 1e-4, period=1e-4)  # one period over the bound
    assert time.perf_counter() - start < 2.0
    # at the bound the configuration is accepted (1e9 periods), one more period is not
    raw = config.load_dict()
    raw["simulation"]["duration"] = 1e5
    assert config.from_dict(raw).simulation.duration == 1e5
    raw["simulation"]["duration"] = 1e5 + 1e-4
    with pytest.raises(config.ConfigError, match=r"\[simulation.period\].*1000000000"):
        config.from_dict(raw)


def test_base_parameters_of_good_theta_are_P_theta(model):
    P = np.asarray(model.base_map.P)
    rng = np.random.default_rng(3)
    batch = model.theta * rng.uniform(0.5, 1.5, (4, model.n_theta))
    expect = np.array([[sum(P[i, j] * row[j] for j in range(model.n_theta))
                        for i in range(P.shape[0])] for row in batch])
    assert np.allclose(model.base_parameters(batch), expect, rtol=1e-14, atol=0)
    assert np.allclose(model.base_parameters(list(batch[1])), expect[1], rtol=1e-14, atol=0)
    ints = np.arange(1, model.n_theta + 1)
    assert np.allclose(model.base_parameters(ints), P @ ints.astype(float))
    assert np.array_equal(model.base_parameters(), model.base_parameters(model.theta))
    assert np.array_equal(Model(theta=list(ints)).theta, ints.astype(float))


def test_a_trajectory_of_the_robots_size_still_runs(model, tmp_path):
    path = tmp_path / "traj.toml"
    path.write_text("[trajectory]\noffset = [0.75, 0, 0]\namplitude = [0.01, 0, 0]\n"
                    "omega = [1, 1, 1]\n")
    tr = config.load_trajectory(path, 3)
    assert tr.offset == (0.75, 0.0, 0.0)
    assert config.load_trajectory(path).offset == tr.offset      # n unknown: as given
    assert simulate(model, duration=0.01, trajectory=path).ok
    assert simulate(model, duration=0.01, trajectory=tr).ok
    with pytest.raises(config.ConfigError, match="3 coordinates, the robot has 2"):
        config.load_trajectory(path, 2)


def _npz(members, compression=zipfile.ZIP_STORED):
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w", compression) as z:
        for name, data in members.items():
            z.writestr(name, data)
    return buf.getvalue()


def _npy(a, version=None):
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.asarray(a), version=version)
    return buf.getvalue()


def test_read_npz_reads_what_numpy_writes(tmp_path):
    r = simulate(duration=0.05)
    r.save(tmp_path / "r.npz")
    with np.load(tmp_path / "r.npz") as d:
        expect = {k: d[k] for k in d.files}
    got = read_npz(tmp_path / "r.npz", "a result")
    assert sorted(got) == sorted(expect)
    assert all(np.array_equal(got[k], expect[k]) for k in expect)
    assert np.array_equal(SimulationResult.load(tmp_path / "r.npz").e, r.e)
    # format versions 1.0, 2.0 and 3.0 headers, compressed or not, and a subset of names
    a = np.arange(6.0).reshape(2, 3)
    path = tmp_path / "v.npz"
    path.write_bytes(_npz({"a.npy": _npy(a, (1, 0)), "b.npy": _npy(a, (2, 0)),
                           "c.npy": _npy(a, (3, 0))}, zipfile.ZIP_DEFLATED))
    got = read_npz(path, "x")
    assert all(np.array_equal(got[k], a) for k in "abc")
    assert list(read_npz(path, "x", ["b"])) == ["b"]


def test_read_npz_refuses_before_allocating(tmp_path, monkeypatch):
    header = io.BytesIO()
    np.lib.format.write_array_header_2_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (2**40,)})
    path = tmp_path / "bomb.npz"
    path.write_bytes(_npz({"t.npy": header.getvalue() + bytes(80)}))
    with pytest.raises(ModelError, match=r"bomb.npz: .*'t' declares shape \(1099511627776,\)"):
        read_npz(path, "x")
    # one byte short of what the header declares: a truncated array
    path.write_bytes(_npz({"t.npy": _npy(np.arange(10.0))[:-1]}))
    with pytest.raises(ModelError, match="80 bytes.*holds 79 bytes"):
        read_npz(path, "x")
    # the total bound
    path.write_bytes(_npz({"t.npy": _npy(np.zeros(1000))}))
    monkeypatch.setattr(results_module, "MAX_NPZ_BYTES", 1000)
    with pytest.raises(ModelError, match="more than the 1000 allowed"):
        read_npz(path, "x")
    path.write_bytes(_npz({"o.npy": _npy(np.array([{"a": 1}], dtype=object))}))
    monkeypatch.setattr(results_module, "MAX_NPZ_BYTES", 1 << 32)
    with pytest.raises(ModelError, match="not an .npz archive of plain arrays"):
        read_npz(path, "x")


def test_a_compressed_member_is_checked_before_it_is_decompressed(tmp_path, monkeypatch):
    # A zip bomb: a deflated member whose header declares more than the member holds. It must
    # be refused from the header and the archive's directory alone (a review found 2.3 MB of
    # such a file taking 17 s and 4.7 GB before the refusal).
    header = io.BytesIO()
    np.lib.format.write_array_header_2_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (2_000_000,)})
    path = tmp_path / "bomb.npz"
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        z.writestr("t.npy", header.getvalue() + bytes(8 * 1_000_000))
    assert path.stat().st_size < 100_000  # 8 MB of zeros deflate to a few kB

    def no_decompression(*args, **kwargs):
        raise AssertionError("the array was read before its size was checked")

    monkeypatch.setattr(np.lib.format, "read_array", no_decompression)
    monkeypatch.setattr(zipfile.ZipFile, "read", no_decompression)
    with pytest.raises(ModelError, match=r"'t' declares shape \(2000000,\).*holds 8000000"):
        read_npz(path, "x")


def test_a_filtered_identification_still_takes_a_cutoff(model, tmp_path):
    simulate(model, duration=1.0).save(tmp_path / "run.npz")
    result = idn.identify_log(model, tmp_path / "run.npz", filtered=True, cutoff=40.0,
                              noise_std=[1.0, 0.1, 0.1])
    assert result.method == "filtered"
    exact = idn.identify_log(model, tmp_path / "run.npz", noise_std=0.0)
    assert exact.method == "exact"


def test_number_helpers():
    assert [finite_number(v) for v in (0, -2.5, np.float32(1), np.int64(3))] == [True] * 4
    assert not any(finite_number(v) for v in (True, np.bool_(False), "1", None, 1j,
                                              float("inf"), 10**400, -(10**400)))
    assert shown("x" * 10) == repr("x" * 10)
    assert len(shown(list(range(1000)))) == 60 and shown(list(range(1000))).endswith(" ...")
    assert BOUNDS["mass"].problem(10**400) == "is too large (beyond the largest float, " \
        "about 1.8e308)"
    assert BOUNDS["seed"].problem(2**64 - 1) is None
    assert BOUNDS["seed"].problem(10**400) == "must be at most 18446744073709551615"
