"""Export of the reduced model and the reduce/lqr command line."""

from __future__ import annotations

import json
import os
import stat
import zipfile

import numpy as np
import pytest

import acld
from acld.cli.main import main
from acld.errors import ModelFileError
from acld.io.files import write_text_atomic
from acld.io.model import load_model, save_model


def test_round_trip(tmp_path):
    red = acld.reduce_model(acld.paper_config("structure1")).reduced
    path = save_model(red, tmp_path / "s1.npz")
    back = load_model(path)
    for name in ("a", "b", "c", "d", "eigenvalues", "state_scale"):
        np.testing.assert_array_equal(getattr(back, name), getattr(red, name))
    assert back.metadata["config"]["beam"]["length"] == 0.2616
    assert back.state_names[:2] == ("mode 1 displacement", "mode 1 velocity")
    ss = back.to_statespace()
    assert ss.A.shape == (8, 8) and ss.B.shape == (8, 2) and ss.C.shape == (2, 8)


def test_write_into_missing_folder_leaves_nothing(tmp_path):
    red = acld.reduce_model(acld.paper_config("structure3")).reduced
    with pytest.raises(acld.AcldError, match="does not exist"):
        save_model(red, tmp_path / "nope" / "m.npz")
    assert list(tmp_path.iterdir()) == []


def test_failed_write_leaves_no_partial_file(tmp_path, monkeypatch):
    red = acld.reduce_model(acld.paper_config("structure3")).reduced

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(acld.OutputError, match="disk full"):
        save_model(red, tmp_path / "m.npz")
    assert list(tmp_path.iterdir()) == []


def test_load_rejects_other_files(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, x=np.zeros(3))
    with pytest.raises(acld.AcldError, match="not an acld model"):
        load_model(path)
    with pytest.raises(acld.AcldError, match="file not found"):
        load_model(tmp_path / "missing.npz")


def test_cli_reduce_writes_a_loadable_model(tmp_path, capsys):
    out = tmp_path / "s2.npz"
    assert main(["reduce", "--paper", "structure2", "--modes", "4", "--output", str(out),
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    model = load_model(out)
    np.testing.assert_allclose(model.frequencies_hz, summary["frequencies_hz"])
    assert summary["controllable"] and summary["method"] == "modal"


def test_a_bare_beams_model_written_by_reduce_is_read_back(tmp_path, capsys):
    # The reviewer's case: `acld reduce bare.toml --output bare.npz` wrote a file (B 8 x 1,
    # the disturbance only) that load_model refused with "m >= 2". A beam without a piezo
    # patch has a legitimate model with the tip force as its only input (README).
    out = tmp_path / "bare.npz"
    assert main(["reduce", "--paper", "bare", "--output", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    model = load_model(out)
    assert model.b.shape == (8, 1) and model.n_voltages == 0
    assert model.input_names == ("tip force (N)",)
    np.testing.assert_allclose(model.frequencies_hz, summary["frequencies_hz"])
    # Reference: Euler-Bernoulli cantilever, f1 = (1.875104^2 / 2 pi) sqrt(EI / rho A L^4)
    # (Table 1's bare beam); 8 cubic elements are within 1e-4 of it in the first mode.
    e, rho, length, t = 7.1e10, 2700.0, 0.2616, 0.002286
    f1 = 1.8751040687 ** 2 / (2 * np.pi) * np.sqrt(e * t ** 2 / 12 / (rho * length ** 4))
    assert abs(model.frequencies_hz[0] / f1 - 1) < 1e-4
    mat = tmp_path / "bare.mat"
    assert main(["reduce", "--paper", "bare", "--output", str(mat)]) == 0
    assert "no piezo patch" in capsys.readouterr().err
    import scipy.io
    m = scipy.io.loadmat(mat)
    assert m["B"].shape == (8, 1) and m["voltage_columns"].size == 0


def test_cli_reduce_bad_output_folder(tmp_path, capsys):
    code = main(["reduce", "--paper", "structure1", "--output", str(tmp_path / "x" / "m.npz")])
    assert code == 2
    assert "does not exist" in capsys.readouterr().err


def test_cli_modes_condensed(capsys):
    assert main(["modes", "--paper", "structure1", "--model", "condensed", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["model"] == "condensed" and len(out["frequencies_hz"]) == 4
    # Table 2, structure 1, "after" column: 27.24, 150.54, 444.05, 874.34 Hz
    np.testing.assert_allclose(out["frequencies_hz"], [27.24, 150.54, 444.05, 874.34],
                               rtol=5e-4)


def test_cli_lqr_json(capsys):
    assert main(["lqr", "--paper", "structure1", "--json", "--duration", "1.0"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["closed_loop_damping_ratios"][0] > out["open_loop_damping_ratios"][0]
    settling = out["settling_time_s"]  # strict JSON: null = not settled within the duration
    assert settling["closed"] is not None
    assert settling["open"] is None or settling["closed"] < settling["open"]
    assert out["peak_voltage_v"] > 0


def test_cli_lqr_bad_weights(capsys):
    assert main(["lqr", "--paper", "structure1", "--q", "1,2,3"]) == 2
    assert "--q: needs 1 or 8 values" in capsys.readouterr().err
    assert main(["lqr", "--paper", "structure1", "--r", "-1"]) == 2
    assert "--r: must be positive (got -1)" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------
# A beam the paper never printed: two patches (one at the root), two GHM terms.

TWO_PATCHES = """
[beam]
length = 0.3
width = 0.0127
thickness = 0.002
youngs_modulus = 7.1e10
density = 2700.0

[mesh]
elements = 10

[[patches]]
start = 0.0
length = 0.06

[patches.viscoelastic]
thickness = 0.00025
density = 1250.0
g_inf = 5.0e5
ghm = [ { alpha = 6.0, zeta = 4.0, omega = 1.0e4 }, { alpha = 2.0, zeta = 1.0, omega = 3.0e3 } ]

[patches.piezo]
thickness = 0.000762
youngs_modulus = 7.4e10
density = 7600.0
d31 = -1.75e-10

[[patches]]
start = 0.15
length = 0.09

[patches.viscoelastic]
thickness = 0.0003
density = 1250.0
g_inf = 4.0e5
ghm = [ { alpha = 5.0, zeta = 3.0, omega = 2.0e4 }, { alpha = 1.0, zeta = 0.5, omega = 800.0 } ]

[patches.piezo]
thickness = 0.0005
youngs_modulus = 7.4e10
density = 7600.0
d31 = -1.75e-10
"""


@pytest.fixture(scope="module")
def two_patch_model():
    # The export is under test, not the condensation: its default tolerance (5e-5) is not
    # reached on this beam in 300 iterations (NumericalError), 1e-3 is.
    return acld.reduce_model(acld.loads_config(TWO_PATCHES), n_modes=3, tol=1e-3).reduced


@pytest.fixture(scope="module")
def saved(two_patch_model, tmp_path_factory):
    """A valid model file and its arrays, to be broken one rule at a time."""
    path = save_model(two_patch_model, tmp_path_factory.mktemp("valid") / "m.npz")
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    return path, arrays


def _variant(tmp_path, arrays, name="bad.npz", **changes):
    """A model file like ``arrays`` with some arrays replaced (None: removed)."""
    out = {**arrays, **changes}
    out = {k: v for k, v in out.items() if v is not None}
    path = tmp_path / name
    np.savez(path, **out)
    return path


def _meta(arrays, **changes):
    meta = {**json.loads(str(arrays["metadata"])), **changes}
    return np.array(json.dumps({k: v for k, v in meta.items() if v is not None}))


def _refused(path, rule):
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    message = str(info.value)
    assert str(path) in message and rule in message, message
    assert "\n" not in message


def test_round_trip_of_a_two_patch_model(two_patch_model, saved):
    back = load_model(saved[0])
    for name in ("a", "b", "c", "d", "eigenvalues", "frequencies_hz", "damping_ratios",
                 "state_scale"):
        np.testing.assert_array_equal(getattr(back, name), getattr(two_patch_model, name))
    assert back.input_names == two_patch_model.input_names
    assert back.voltage_ratings_v == two_patch_model.voltage_ratings_v
    meta = json.loads(str(saved[1]["metadata"]))
    # The file says which column is the disturbance and what R weighs.
    assert meta["disturbance_column"] == 2 and meta["voltage_columns"] == [0, 1]
    assert meta["input_units"] == ["V", "V", "N"]
    assert "V_ref = 100 V" in meta["units_note"] and "disturbance" in meta["units_note"]


def test_load_refuses_files_that_are_not_npz_archives(tmp_path, saved):
    npy = tmp_path / "a.npz"
    np.save(npy.with_suffix(".npy"), saved[1]["A"])
    npy.with_suffix(".npy").rename(npy)
    _refused(npy, "single .npy array")
    text = tmp_path / "text.npz"
    text.write_text("A = [1, 2]\n")
    _refused(text, "not a readable .npz")
    empty = tmp_path / "empty.npz"
    empty.write_bytes(b"")
    _refused(empty, "empty file")
    _refused(tmp_path, "is a folder")
    fifo = tmp_path / "fifo.npz"
    os.mkfifo(fifo)
    _refused(fifo, "not a regular file")  # and does not hang on open()
    huge = tmp_path / "huge.npz"
    with open(huge, "wb") as f:
        f.truncate(300 * 2**20)  # sparse: costs no disk
    _refused(huge, "exceeds the 268435456 byte limit")


def _patch_central_entry(path, member, offset, value):
    """Overwrite 2 bytes at ``offset`` of ``member``'s central-directory record."""
    data = bytearray(path.read_bytes())
    name = member.encode()
    at = data.index(b"PK\x01\x02")
    while data[at + 46:at + 46 + len(name)] != name:
        at = data.index(b"PK\x01\x02", at + 4)
    data[at + offset:at + offset + 2] = value.to_bytes(2, "little")
    path.write_bytes(bytes(data))


def test_load_refuses_encrypted_or_unknown_compression_members(tmp_path, saved):
    for offset, value, rule in ((8, 0x1, "encrypted archive member"),
                                 (10, 99, "compression method")):
        path = tmp_path / f"patched{offset}.npz"
        path.write_bytes(saved[0].read_bytes())
        _patch_central_entry(path, "A.npy", offset, value)
        _refused(path, rule)


def test_load_refuses_truncated_and_corrupt_archives(tmp_path, saved, two_patch_model):
    whole = saved[0].read_bytes()
    for cut in (len(whole) // 2, len(whole) - 10):
        path = tmp_path / f"cut{cut}.npz"
        path.write_bytes(whole[:cut])
        _refused(path, "not a readable .npz")
    # A compressed archive with bytes of a member's deflate stream overwritten: the
    # directory is intact, the data is not (zlib error or CRC mismatch when read).
    packed = tmp_path / "packed.npz"
    np.savez_compressed(packed, **saved[1])
    data = bytearray(packed.read_bytes())
    with zipfile.ZipFile(packed) as archive:
        info = archive.getinfo("A.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 20
    data[start:start + 40] = bytes(40)
    packed.write_bytes(bytes(data))
    _refused(packed, "truncated or corrupt")


def test_load_refuses_a_member_whose_header_declares_more_than_it_holds(tmp_path, saved):
    path = tmp_path / "short.npz"
    with zipfile.ZipFile(path, "w") as archive:
        for key, value in saved[1].items():
            with archive.open(f"{key}.npy", "w") as f:
                if key == "A":
                    big = {"descr": "<f8", "fortran_order": False, "shape": (10**5, 10**5)}
                    np.lib.format.write_array_header_1_0(f, big)
                    f.write(bytes(64))
                else:
                    np.lib.format.write_array(f, value, allow_pickle=False)
    _refused(path, "A: header declares 80000000000 bytes")


def test_load_refuses_an_archive_that_inflates_beyond_the_cap(tmp_path, saved):
    # A zip bomb: 300 MiB of zeros compress to a few hundred kB; refused from the
    # declared sizes, before any member is read.
    path = tmp_path / "bomb.npz"
    chunk = bytes(16 * 2**20)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED,
                         compresslevel=1) as archive:
        for key, value in saved[1].items():
            with archive.open(f"{key}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, value, allow_pickle=False)
                if key == "state_scale":
                    for _ in range(300 // 16 + 1):
                        f.write(chunk)
    assert path.stat().st_size < 2 * 2**20
    _refused(path, "over the 268435456 byte limit")


def test_load_refuses_bad_metadata(tmp_path, saved):
    arrays = saved[1]
    _refused(_variant(tmp_path, arrays, metadata=np.array("{not json")), "not valid JSON")
    _refused(_variant(tmp_path, arrays, metadata=np.array("[1, 2]")), "must be a JSON object")
    deep = "[" * 100000 + "]" * 100000
    _refused(_variant(tmp_path, arrays, metadata=np.array(deep)), "metadata")
    _refused(_variant(tmp_path, arrays, metadata=np.arange(3.0)), "one JSON string")
    _refused(_variant(tmp_path, arrays, metadata=_meta(arrays, format_version=7)),
             "unsupported format version 7")
    _refused(_variant(tmp_path, arrays, metadata=_meta(arrays, state_names=None)),
             "metadata: missing state_names")
    _refused(_variant(tmp_path, arrays, metadata=_meta(arrays, voltage_scale=-100)),
             "voltage_scale must be a positive finite number")
    _refused(_variant(tmp_path, arrays, metadata=_meta(arrays, input_names=["u"])),
             "input_names must have 3 names")
    _refused(_variant(tmp_path, arrays, metadata=_meta(arrays, static_correction="yes")),
             "static_correction must be true or false")


def test_load_refuses_missing_arrays(tmp_path, saved):
    _refused(_variant(tmp_path, saved[1], B=None, eigenvalues=None),
             "not an acld model (missing B, eigenvalues)")


def test_load_refuses_wrong_shapes(tmp_path, saved):
    arrays = saved[1]
    a, b, c, d = (arrays[k] for k in "ABCD")
    n, m = b.shape
    cases = {
        "A: must be a square": dict(A=a[:, :-1]),
        "B: must be n x m": dict(B=b[:-1]),
        "B: must be n x m with n = 6 and m >= 1": dict(B=b[:, :0], D=d[:, :0]),
        "C: must be p x n": dict(C=c[:, :-1]),
        f"D: must have shape (2, {m})": dict(D=d[:, :-1]),
        "eigenvalues: must be a vector of 1 to n/2": dict(
            eigenvalues=np.concatenate([arrays["eigenvalues"]] * 2)),
        "frequencies_hz: must have shape (3,)": dict(frequencies_hz=arrays["frequencies_hz"][:2]),
        "state_scale: must have shape (6,)": dict(state_scale=arrays["state_scale"][:4]),
    }
    assert n == 6
    for rule, change in cases.items():
        _refused(_variant(tmp_path, arrays, **change), rule)


def test_load_refuses_non_finite_and_non_real_values(tmp_path, saved):
    arrays = saved[1]
    a = arrays["A"].copy()
    a[1, 2] = np.nan
    _refused(_variant(tmp_path, arrays, A=a), "A: must be finite")
    b = arrays["B"].copy()
    b[0, -1] = np.inf
    _refused(_variant(tmp_path, arrays, B=b), "B: must be finite")
    lam = arrays["eigenvalues"].copy()
    lam[0] = complex(np.nan, 1.0)
    _refused(_variant(tmp_path, arrays, eigenvalues=lam), "eigenvalues: must be finite")
    _refused(_variant(tmp_path, arrays, A=arrays["A"] + 1j), "A: must be real numbers")
    _refused(_variant(tmp_path, arrays, A=arrays["A"].astype(str)), "A: must be real numbers")
    _refused(_variant(tmp_path, arrays, eigenvalues=np.array(["x"] * 3)),
             "eigenvalues: must be numbers")
    objects = np.empty(arrays["C"].shape, dtype=object)
    objects[...] = 1.0
    _refused(_variant(tmp_path, arrays, C=objects), "C: object arrays are not allowed")


def test_write_honours_the_umask(tmp_path):
    # An ordinary open() gives 0666 less the umask; so must an atomic write.
    old = os.umask(0o022)
    try:
        write_text_atomic(tmp_path / "a.txt", "x")
        os.umask(0o077)
        write_text_atomic(tmp_path / "b.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644
    assert stat.S_IMODE((tmp_path / "b.txt").stat().st_mode) == 0o600


# ---------------------------------------------------------------------------------------
# Interop: MATLAB, scipy.signal, python-control.
