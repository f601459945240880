"""Every file format's reader against hostile files built here (the model file's cases in
test_export.py, for the weights, gain, controller, sweep-table, modulus-table and materials
formats): refused with one line naming the file and the rule, never a hang, a traceback or a
huge allocation."""

from __future__ import annotations

import json
import os
import tomllib
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

import acld
from acld.cli.main import main
from acld.control.lqg import design_lqg
from acld.control.lqr import design_lqr
from acld.errors import (ControllerFileError, GainFileError, InputFileError, TableFileError,
                         WeightsFileError)
from acld.io.controller import load_controller, save_controller
from acld.io.gain import load_gain, save_gain
from acld.io.table import read_table
from acld.io.toml import document_snippet, keys_snippet
from acld.io.weights import WEIGHTS_FORMAT, load_weights, read_weights, save_weights

from .beams import TWO_PATCH_TOML


@pytest.fixture(scope="module")
def s1():
    return acld.reduce_model(acld.paper_config("structure1")).reduced


@pytest.fixture(scope="module")
def gain_file(s1, tmp_path_factory):
    q, r = np.ones(s1.n_states), np.array([0.01])
    k, _, _ = design_lqr(s1, q, r, method="scipy")
    path = save_gain(tmp_path_factory.mktemp("gain") / "gain.npz", s1, k, q, r, "scipy")
    with np.load(path) as data:
        return path, {key: data[key] for key in data.files}


@pytest.fixture(scope="module")
def controller_file(s1, tmp_path_factory):
    ctrl = design_lqg(s1, np.ones(8), 0.01, sensor="tip_velocity", sensor_noise=1e-2)
    path = save_controller(ctrl, tmp_path_factory.mktemp("ctrl") / "ctrl.npz")
    with np.load(path) as data:
        return ctrl, {key: data[key] for key in data.files}


def _refused(read, path, error, rule):
    with pytest.raises(error) as info:
        read(path)
    message = str(info.value)
    assert str(path) in message and rule in message, message
    assert "\n" not in message
    assert isinstance(info.value, InputFileError)


def _cli_refused(args, capsys, rule):
    code = main([str(a) for a in args])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("acld: error: ") and err.count("\n") == 1 and rule in err, err
    assert "Traceback" not in err


def _special_files(tmp_path, suffix):
    """A FIFO, a link to /dev/zero, a folder and a sparse 700 MiB file (costs no disk)."""
    fifo = tmp_path / f"fifo{suffix}"
    os.mkfifo(fifo)
    zero = tmp_path / f"zero{suffix}"
    zero.symlink_to("/dev/zero")
    folder = tmp_path / f"folder{suffix}"
    folder.mkdir()
    huge = tmp_path / f"huge{suffix}"
    with open(huge, "wb") as f:
        f.truncate(700 * 2**20)
    return {"not a regular file": [fifo, zero], "is a folder": [folder],
            "byte limit": [huge]}


def _bomb(path, arrays, inflated_mib=200):
    """An archive of ``arrays`` whose last member inflates to ``inflated_mib`` MiB: a few
    hundred kB on disk, refused from the directory's declared sizes."""
    chunk = bytes(16 * 2**20)
    with zipfile.ZipFile(path, "w", compression=zipfile.ZIP_DEFLATED,
                         compresslevel=1) as archive:
        for i, (key, value) in enumerate(arrays.items()):
            with archive.open(f"{key}.npy", "w", force_zip64=True) as f:
                np.lib.format.write_array(f, value, allow_pickle=False)
                if i == len(arrays) - 1:
                    for _ in range(inflated_mib // 16 + 1):
                        f.write(chunk)
    assert path.stat().st_size < 2 * 2**20
    return path


def _with(tmp_path, arrays, name, **changes):
    out = {k: v for k, v in {**arrays, **changes}.items() if v is not None}
    path = tmp_path / name
    np.savez(path, **out)
    return path


def _pickled(tmp_path, arrays, key, name):
    """``arrays`` with ``key`` an object array (np.save pickles it)."""
    path = tmp_path / name
    with zipfile.ZipFile(path, "w") as archive:
        for k, value in arrays.items():
            with archive.open(f"{k}.npy", "w") as f:
                if k == key:
                    np.lib.format.write_array(f, np.array([{"x": 1}], dtype=object),
                                              allow_pickle=True)
                else:
                    np.lib.format.write_array(f, value, allow_pickle=False)
    return path


class _PeakMemory:
    """Peak Python and NumPy allocations (MiB) inside the block: NumPy reports its array
    buffers to tracemalloc, so an inflated member or a file read whole would show."""

    def __enter__(self):
        tracemalloc.start()
        return self

    def __exit__(self, *exc):
        self.mib = tracemalloc.get_traced_memory()[1] / 2**20
        tracemalloc.stop()


# ------------------------------------------------------------------------ weights (JSON)

@pytest.mark.parametrize("content, rule", [
    ("[" * 100_000 + "]" * 100_000, "nested too deeply"),
    ('{"q": ' + "9" * 5000 + ', "r": 1}', "an integer of more than 4300 digits"),
    ('{"q": 1e999, "r": 1}', "q[0]: must be finite"),  # JSON reads 1e999 as inf
    ('{"q": ' + "9" * 400 + ', "r": 1}', "q[0]: must be finite"),  # beyond a float
    ('{"q": NaN, "r": 1}', "not valid JSON"),
    ('{"q": [1, "2"], "r": 1}', "q[1]: must be a number"),
    ('{"q": [true], "r": 1}', "q[0]: must be a number"),
    ('{"q": 1, "r": 0}', "r[0]: must be positive"),
    ('{"q": -1, "r": 1}', "q[0]: must be >= 0"),
    ('{"q": 1, "r": 1, "extra": 2}', "exactly the keys q and r"),
    (json.dumps({"format": WEIGHTS_FORMAT, "q": 1.0, "r": [1.0]}), "non-empty list"),
    (json.dumps({"format": WEIGHTS_FORMAT, "r": [1.0]}), "missing q"),
    ("[1, 2]", "must be a JSON object"),
    ("\xff\xfe", "not UTF-8"),
    ("", "empty file"),
])
def test_hostile_weights_files_are_one_line(tmp_path, capsys, content, rule):
    path = tmp_path / "w.json"
    path.write_bytes(content.encode("latin-1") if content.startswith("\xff")
                     else content.encode())
    _refused(read_weights, path, WeightsFileError, rule)
    # The same file through every command that takes --weights: one line, exit 2.
    _cli_refused(["sweep", "--paper", "structure1", "--vary", "mesh.elements=8",
                  "--weights", path, "--output", tmp_path / "t.csv"], capsys, rule)
    assert not (tmp_path / "t.csv").exists()


def test_weights_from_special_and_huge_files(tmp_path, capsys):
    for rule, paths in _special_files(tmp_path, ".json").items():
        for path in paths:
            with _PeakMemory() as memory:
                _refused(read_weights, path, WeightsFileError, rule)
            assert memory.mib < 1  # nothing was read (the huge file is 700 MiB)
            _cli_refused(["lqr", "--paper", "structure1", "--weights", path], capsys, rule)


def test_one_weights_schema_for_every_command(tmp_path, capsys, s1):
    # acld tune --output's file and the hand-written form give the same weights to lqr.
    q, r = np.linspace(1, 2, s1.n_states), [0.02]
    tuned = save_weights(tmp_path / "t.json", {"format": WEIGHTS_FORMAT, "q": q.tolist(),
                                               "r": r, "objective": "closed_loop"})
    plain = tmp_path / "p.json"
    plain.write_text(json.dumps({"q": q.tolist(), "r": 0.02}))
    for path in (tuned, plain):
        back_q, back_r, _ = load_weights(path, s1.n_states, 1)
        np.testing.assert_array_equal(back_q, q)
        np.testing.assert_array_equal(back_r, r)
    # A tuned file's sizes are the model's: one q is not repeated there (it would hide a
    # file tuned for another model).
    short = save_weights(tmp_path / "s.json", {"format": WEIGHTS_FORMAT, "q": [1.0],
                                               "r": [0.01]})
    with pytest.raises(WeightsFileError, match="q has 1 entries, the model needs 8"):
        load_weights(short, s1.n_states, 1)
    with pytest.raises(acld.ModelError, match="needs format"):
        save_weights(tmp_path / "bad.json", {"q": [1.0], "r": [1.0]})


# ------------------------------------------------------------------------ gain (.npz)

def test_gain_round_trip(gain_file, s1):
    path, arrays = gain_file
    back = load_gain(path)
    np.testing.assert_array_equal(back.gain_v, arrays["K"])
    assert back.state_names == s1.state_names
    assert back.voltage_scale_v == s1.voltage_scale and back.method == "scipy"


def test_hostile_gain_files(tmp_path, gain_file):
    path, arrays = gain_file
    for rule, paths in _special_files(tmp_path, ".npz").items():
        for p in paths:
            _refused(load_gain, p, GainFileError, rule)
    bomb = _bomb(tmp_path / "bomb.npz", arrays)
    with _PeakMemory() as memory:
        _refused(load_gain, bomb, GainFileError, "declares")
    assert memory.mib < 1  # refused from the directory, nothing inflated
    k = arrays["K"].copy()
    k[0, 0] = np.inf
    for name, changes, rule in (
            ("missing.npz", {"K": None}, "missing K"),
            ("shape.npz", {"q": arrays["q"][:-1]}, "q: must have shape (8,)"),
            ("inf.npz", {"K": k}, "K: must be finite"),
            ("complex.npz", {"K": arrays["K"] * 1j}, "K: must be real numbers"),
            ("format.npz", {"format": np.array("acld-lqr-gain-0")}, "format:"),
            ("names.npz", {"state_names": np.arange(8.0)}, "state_names: must be 8 strings"),
            ("scale.npz", {"voltage_scale_v": np.array(-1.0)}, "must be positive"),
            ("weights.npz", {"r": -arrays["r"]}, "r > 0")):
        _refused(load_gain, _with(tmp_path, arrays, name, **changes), GainFileError, rule)
    _refused(load_gain, _pickled(tmp_path, arrays, "K", "pickle.npz"), GainFileError,
             "object arrays are not allowed")
    text = tmp_path / "text.npz"
    text.write_text("K = 1\n")
    _refused(load_gain, text, GainFileError, "not a readable .npz")


# ------------------------------------------------------------------------ controller (.npz)

def test_hostile_controller_files(tmp_path, controller_file):
    ctrl, arrays = controller_file
    for rule, paths in _special_files(tmp_path, ".npz").items():
        for p in paths:
            _refused(load_controller, p, ControllerFileError, rule)
    # The case (a 3 MB archive inflated to 3.2 GB under a bare np.load), smaller:
    # 200 MiB is over the 64 MiB cap and quick to compress.
    bomb = _bomb(tmp_path / "bomb.npz", arrays)
    with _PeakMemory() as memory:
        _refused(load_controller, bomb, ControllerFileError, "declares")
    assert memory.mib < 1
    meta = json.loads(str(arrays["metadata"]))

    def with_meta(**changes):
        return np.array(json.dumps({**meta, **changes}))

    for name, changes, rule in (
            ("list.npz", {"metadata": np.array([1, 2])}, "metadata: must be one string"),
            ("json.npz", {"metadata": np.array("{")}, "not valid JSON"),
            ("deep.npz", {"metadata": np.array("[" * 100_000 + "]" * 100_000)},
             "nested too deeply"),
            ("object.npz", {"metadata": np.array("[1]")}, "must be a JSON object"),
            ("names.npz", {"metadata": with_meta(state_names=["x"])}, "state_names"),
            ("q.npz", {"metadata": with_meta(q=[[1.0]])}, "q: must be a 8 x 8"),
            ("noise.npz", {"metadata": with_meta(sensor_noise=-1)}, "sensor_noise"),
            ("model.npz", {"metadata": with_meta(model=[1])}, "model: must be a JSON object"),
            ("eig.npz", {"regulator_eigenvalues": np.zeros((2, 2))}, "must be a vector"),
            ("eigtype.npz", {"estimator_eigenvalues": np.array(["a"])}, "must be numbers"),
            ("nf.npz", {"metadata": with_meta(filter_states=-1)},
             "filter_states must be an integer"),
            # The robust default's states: 8 plant estimates and the roll-off filter's
            # states twice (the filter and its estimate).
            ("b.npz", {"B": arrays["B"][:-1]},
             f"B must have shape ({8 + 2 * ctrl.filter_states}, 1)")):
        _refused(load_controller, _with(tmp_path, arrays, name, **changes),
                 ControllerFileError, rule)
    _refused(load_controller, _pickled(tmp_path, arrays, "L", "pickle.npz"),
             ControllerFileError, "object arrays are not allowed")
    back = load_controller(_with(tmp_path, arrays, "same.npz"))
    np.testing.assert_array_equal(back.a, ctrl.a)


# ------------------------------------------------------------------------ sweep table (CSV)

def test_hostile_sweep_tables(tmp_path, capsys):
    header = ["mesh.elements", "status", "point_key"]
    for rule, paths in _special_files(tmp_path, ".csv").items():
        if rule == "is a folder":
            continue  # an output folder is refused before (acld.io.files.check_output_path)
        for p in paths:
            _refused(lambda p: read_table(p, header), p, TableFileError, rule)
            _cli_refused(["sweep", "--paper", "structure1", "--vary", "mesh.elements=8",
                          "--output", p], capsys, rule)
    latin = tmp_path / "latin.csv"
    latin.write_bytes(b"mesh.elements,status,point_key\n\xff,ok,x\n")
    _refused(lambda p: read_table(p, header), latin, TableFileError, "not UTF-8")
    _cli_refused(["sweep", "--paper", "structure1", "--vary", "mesh.elements=8",
                  "--output", latin], capsys, "not UTF-8")
    assert latin.read_bytes().endswith(b"\xff,ok,x\n")  # left as it was
    assert read_table(tmp_path / "absent.csv", header) == {}


# ---------------------------------------------- modulus tables (CSV), materials files (TOML)

def _config_refused(read, path, rule):
    """``read(path)`` raises a one-line ConfigError whose key is the file."""
    with pytest.raises(acld.ConfigError) as info:
        read(path)
    assert info.value.key == str(path) and rule in info.value.rule, str(info.value)
    assert "\n" not in str(info.value)


def test_hostile_modulus_tables_and_materials_files(tmp_path, capsys):
    # The shared checks of acld.io.reading: one reader of modulus tables serves fit-ghm,
    # data files on load and the GHM fit's read_modulus_csv.
    from acld.io.materials import read_materials
    from acld.io.modulus_data import read_modulus_csv, read_modulus_table

    beam = tmp_path / "beam.toml"
    beam.write_text(TWO_PATCH_TOML)
    for rule, paths in _special_files(tmp_path, ".csv").items():
        for path in paths:
            with _PeakMemory() as memory:
                for read in (read_modulus_table, read_modulus_csv, read_materials):
                    _config_refused(read, path, rule)
            assert memory.mib < 1  # nothing was read (the huge file is 700 MiB)
            _cli_refused(["fit-ghm", path], capsys, rule)
            _cli_refused(["modes", beam, "--materials", path], capsys, rule)


def test_a_modulus_table_with_a_byte_order_mark_reads_as_without(tmp_path):
    from acld.io.modulus_data import read_modulus_csv

    text = "frequency_hz,storage_modulus_pa,loss_factor\n" + "".join(
        f"{f},{1e6 * (1 + 0.1 * i)},0.5\n" for i, f in enumerate([1, 2, 5, 10, 20]))
    plain, marked = tmp_path / "plain.csv", tmp_path / "marked.csv"
    plain.write_text(text, encoding="utf-8")
    marked.write_text(text, encoding="utf-8-sig")  # what spreadsheet programs write
    a, b = read_modulus_csv(plain), read_modulus_csv(marked)
    assert marked.read_bytes()[:3] == b"\xef\xbb\xbf"
    assert all(np.array_equal(getattr(a, k), getattr(b, k))
               for k in ("frequency_hz", "storage_pa", "loss_pa"))
    # loss modulus = loss factor x storage modulus (the column's definition)
    assert np.array_equal(a.loss_pa, 0.5 * a.storage_pa)


def test_read_modulus_csv_refuses_a_master_curve_table(tmp_path):
    from acld.io.modulus_data import read_modulus_csv, read_modulus_table

    rows = "".join(f"{t},{f},1e6,2e5\n" for t in (10, 30) for f in (1, 2, 5, 10))
    path = tmp_path / "two.csv"
    path.write_text("temperature_c,frequency_hz,storage_modulus_pa,loss_modulus_pa\n" + rows)
    assert read_modulus_table(path).temperatures == (10.0, 30.0)
    _config_refused(read_modulus_csv, path, "has 2 temperatures (a master curve")


def test_extension_data_is_converted_with_g_equal_e_over_2_1_plus_nu(tmp_path):
    from acld.io.modulus_data import read_modulus_table

    # reference: isotropic elasticity, G = E / (2 (1 + nu)); the loss factor is unchanged
    f, e1, eta, nu = [1.0, 2.0, 5.0, 10.0], [3.0e6, 3.2e6, 3.5e6, 4.0e6], 0.4, 0.45
    path = tmp_path / "youngs.csv"
    path.write_text("frequency_hz,youngs_storage_modulus_pa,loss_factor\n"
                    + "".join(f"{a},{b},{eta}\n" for a, b in zip(f, e1)))
    table = read_modulus_table(path, poisson_ratio=nu)
    assert np.allclose(table.storage_pa, np.array(e1) / (2 * (1 + nu)), rtol=4e-16)
    assert np.allclose(table.loss_pa / table.storage_pa, eta, rtol=4e-16)  # rounding only


def test_hostile_sweep_tables_for_acld_plot(tmp_path, capsys):
    # acld plot reads a sweep table with the resume reader's checks (acld.io.table)
    from acld.study.table_plot import read_sweep_table

    for rule, paths in _special_files(tmp_path, ".csv").items():
        for path in paths:
            _config_refused(read_sweep_table, path, rule)
            _cli_refused(["plot", path, "--x", "mesh.elements", "--output", tmp_path / "p.png"],
                         capsys, rule)
    assert not (tmp_path / "p.png").exists()
    latin = tmp_path / "latin.csv"
    latin.write_bytes(b"mesh.elements,f1_hz,status,point_key\n\xff,1,ok,x\n")
    _config_refused(read_sweep_table, latin, "not UTF-8 text")


# ------------------------------------------------------------------------ TOML snippets

def test_toml_snippets_read_back_exactly_or_are_refused():
    doc = {"beam": {"length": 0.1 + 0.2, "name": 'a "quoted"\n\\ name\x01', "n": 3,
                    "flag": True, "odd key": 1.0},
           "patches": [{"start": 1e-300, "piezo": {"d31": -1.75e-10}}, {"start": 0.5}]}
    assert tomllib.loads(document_snippet(doc, ["beam", "patches"], "two\nlines")) == doc
    entries = [("g_inf", 5.0e5 / 3, "Pa"), ("ghm", [{"alpha": 1 / 3, "zeta": 2.0,
                                                       "omega": 1e4}], "")]
    assert tomllib.loads(keys_snippet(entries, "fit")) == {
        "g_inf": 5.0e5 / 3, "ghm": [{"alpha": 1 / 3, "zeta": 2.0, "omega": 1e4}]}
    with pytest.raises(acld.ModelError, match="non-finite"):
        keys_snippet([("x", float("nan"), "")])
    with pytest.raises(acld.ModelError, match="cannot write a tuple"):
        document_snippet({"beam": {"x": (1, 2)}}, ["beam"])


def test_the_two_patch_beam_round_trips_through_the_snippet_writer():
    doc = tomllib.loads(TWO_PATCH_TOML)
    assert tomllib.loads(document_snippet(doc, list(doc))) == doc
    assert acld.loads_config(document_snippet(doc, list(doc))) == \
        acld.loads_config(TWO_PATCH_TOML)


def test_every_reader_is_in_acld_io():
    # Nothing outside acld/io parses these files: np.load and json.load(s) of a file
    # appear only there (the CLI and the numeric modules call the io readers).
    root = Path(acld.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        if path.parts[len(root.parts)] in ("io",):
            continue
        text = path.read_text()
        for needle in ("np.load(", "json.load(", "json.loads(Path"):
            if needle in text:
                offenders.append(f"{path.relative_to(root)}: {needle}")
    assert offenders == []
