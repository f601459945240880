"""Named materials (shipped and --materials files) and viscoelastic layers fitted from
measured data on load, with the fit cache; bad materials and data files."""

from __future__ import annotations

import json
import os
import re
from importlib import resources

import numpy as np
import pytest
from acld.generated.kernels import ghm_modulus

import acld
from acld.cli.main import main
from acld.io import fit_cache
from acld.io.materials import material_library, shipped_materials

# Any warning (an optimiser's complaint, overflow) is a failure.
pytestmark = pytest.mark.filterwarnings("error")

STRUCTURE1 = resources.files("acld.data").joinpath("structure1.toml").read_text()
# The paper's structure 1 with every layer naming a shipped material (Table 1 of the paper).
BY_NAME = """
[beam]
material = "paper-aluminium"
length = 0.2616
width = 0.0127
thickness = 0.002286

[[patches]]
start = 0.0654
length = 0.0654
[patches.viscoelastic]
material = "paper-vem"
thickness = 0.00025
[patches.piezo]
material = "paper-piezo"
thickness = 0.000762
"""
# A two-term GHM material of our own (alpha, zeta, omega in rad/s), as in test_ghm_fit.
TWO_TERMS = np.array([[4.0, 2.0, 2 * np.pi * 20.0], [10.0, 5.0, 2 * np.pi * 900.0]])
G_INF_PA = 4.0e5
FREQUENCY_HZ = np.geomspace(1.0, 3000.0, 40)


@pytest.fixture(autouse=True)
def cache(tmp_path, monkeypatch):
    """Each test its own fit cache (never the user's)."""
    folder = tmp_path / "cache"
    monkeypatch.setenv("ACLD_CACHE_DIR", str(folder))
    return folder


def two_patch(vem: str, piezo: str = 'material = "paper-piezo"\nthickness = 0.000762',
              head: str = "") -> str:
    patches = "".join(f"""
[[patches]]
start = {start}
length = 0.0654
[patches.viscoelastic]
thickness = 0.00025
{vem}
[patches.piezo]
{piezo}
""" for start in (0.0, 0.1308))
    return head + """
[beam]
material = "paper-aluminium"
length = 0.2616
width = 0.0127
thickness = 0.002286
""" + patches


def errors_of(capsys) -> str:
    err = capsys.readouterr().err
    assert err.startswith("acld: error: ") and err.count("\n") == 1, err
    return err


# --------------------------------------------------------------------------- by name


def test_a_material_by_name_equals_the_block_written_out():
    # reference: the shipped structure 1, every value written out (the paper's Table 1)
    assert acld.loads_config(BY_NAME) == acld.loads_config(STRUCTURE1)


def test_keys_beside_material_override_it():
    text = BY_NAME.replace('material = "paper-vem"', 'material = "paper-vem"\ndensity = 1300.0')
    vem = acld.loads_config(text).patches[0].viscoelastic
    written = acld.loads_config(STRUCTURE1.replace("density = 1250.0", "density = 1300.0"))
    assert vem.density == 1300.0 and vem == written.patches[0].viscoelastic
    # the layer's own g_inf/ghm replace the material's modulus as a whole
    own = BY_NAME.replace('material = "paper-vem"', 'material = "paper-vem"\ng_inf = 6.0e5\n'
                          'ghm = [ { alpha = 2.0, zeta = 1.0, omega = 3.0e3 } ]')
    vem = acld.loads_config(own).patches[0].viscoelastic
    assert vem.g_inf == 6.0e5 and [t.omega for t in vem.ghm] == [3.0e3]


def test_a_passive_constraining_layer_by_name():
    by_name = two_patch('material = "paper-vem"',
                        piezo="", head="").replace("[patches.piezo]\n",
                                                   '[patches.constraint]\nmaterial = '
                                                   '"paper-aluminium"\nthickness = 5e-4\n')
    written = by_name.replace('material = "paper-aluminium"\nthickness = 5e-4',
                              "youngs_modulus = 7.1e10\ndensity = 2700.0\nthickness = 5e-4")
    config = acld.loads_config(by_name)
    assert config == acld.loads_config(written)
    assert config.patches[0].constraint.youngs_modulus == 7.1e10


def test_every_shipped_material_names_a_source_and_validates():
    shipped = shipped_materials()
    assert set(shipped) == {"paper-aluminium", "paper-vem", "paper-piezo"}
    for material in shipped.values():
        assert "Table 1" in material.values["source"], material.name


def test_a_materials_file_on_the_command_line_two_patches(tmp_path, capsys):
    mats = tmp_path / "mats.toml"
    mats.write_text('[soft-vem]\nsource = "test material"\ndensity = 1100.0\n'
                    'g_inf = 3.0e5\nghm = [ { alpha = 5.0, zeta = 3.0, omega = 2.0e4 } ]\n')
    by_name = tmp_path / "by-name.toml"
    by_name.write_text(two_patch('material = "soft-vem"'))
    written = tmp_path / "written.toml"
    written.write_text(two_patch('density = 1100.0\ng_inf = 3.0e5\n'
                                 'ghm = [ { alpha = 5.0, zeta = 3.0, omega = 2.0e4 } ]'))
    outputs = []
    for args in (["modes", str(by_name), "--materials", str(mats)], ["modes", str(written)]):
        assert main([*args, "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        outputs.append((out["frequencies_hz"], out["damping_ratios"]))
    assert outputs[0] == outputs[1]
    assert main(["modes", str(by_name)]) == 2  # soft-vem is not shipped
    assert "unknown material 'soft-vem'" in errors_of(capsys)


@pytest.mark.parametrize("text, message", [
    ('[x]\nsource = "s"\nthickness = 1e-3\n', r"\[x\]\.thickness: is geometry"),
    ('[x]\nsource = "s"\nstiffness = 1e9\n', r"\[x\]\.stiffness: unknown key"),
    ('[x]\nsource = 3\ndensity = 1e3\n', r"\[x\]\.source: must be a non-empty string"),
    ('[x]\nsource = "s"\ndensity = "heavy"\n', r"\[x\]\.density: must be a number"),
    ('[x]\nsource = "s"\n', r"\[x\]: has no values"),
    ("x = 3\n", r"\[x\]: must be a table"),
    ("[x\n", "is not valid TOML"),
    ('["a b"]\ndensity = 1.0\n', "a material's name is"),
])
def test_bad_materials_files(tmp_path, capsys, text, message):
    mats = tmp_path / "mats.toml"
    mats.write_text(text)
    config = tmp_path / "beam.toml"
    config.write_text(BY_NAME)
    assert main(["modes", str(config), "--materials", str(mats)]) == 2
    err = errors_of(capsys)
    assert str(mats) in err and re.search(message, err), err


def test_materials_files_that_are_not_files(tmp_path, capsys):
    config = tmp_path / "beam.toml"
    config.write_text(BY_NAME)
    big = tmp_path / "big.toml"
    with big.open("wb") as f:
        f.truncate((1 << 20) + 1)
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    for path, message in ((tmp_path / "missing.toml", "file not found"),
                          (tmp_path, "is a folder"), (fifo, "not a regular file"),
                          (big, f"exceeds the {1 << 20} byte limit")):
        assert main(["modes", str(config), "--materials", str(path)]) == 2
        assert message in errors_of(capsys)


def test_one_name_in_two_files_is_an_error(tmp_path):
    a, b = tmp_path / "a.toml", tmp_path / "b.toml"
    for p in (a, b):
        p.write_text('[m]\nsource = "s"\ndensity = 1e3\n')
    with pytest.raises(acld.ConfigError, match=r"b.toml: \[m\]: is also defined in .*a.toml"):
        material_library([a, b])
    # a given file may redefine a shipped name
    a.write_text('[paper-vem]\nsource = "s"\ndensity = 1e3\ng_inf = 1e5\n'
                 'ghm = [ { alpha = 1.0, zeta = 1.0, omega = 1e3 } ]\n')
    assert material_library([a])["paper-vem"].values["density"] == 1e3


def test_bad_uses_of_materials_name_the_file_the_material_and_the_key(tmp_path, capsys):
    mats = tmp_path / "mats.toml"
    mats.write_text('[weak]\nsource = "s"\ndensity = 1100.0\ng_inf = 0.5\n'
                    'ghm = [ { alpha = 5.0, zeta = 3.0, omega = 2.0e4 } ]\n'
                    '[bad-omega]\nsource = "s"\ndensity = 1100.0\ng_inf = 3e5\n'
                    'ghm = [ { alpha = 5.0, zeta = 3.0, omega = 0.0 } ]\n')
    config = tmp_path / "beam.toml"
    cases = [
        ('material = "weak"', rf"{re.escape(str(mats))}: \[weak\]\.g_inf: must be within "
                              r"1\.\.1e\+12 Pa \(got 0\.5\) \(material 'weak', used in "
                              r"patches\[0\]\.viscoelastic\)"),
        ('material = "bad-omega"', r"\[bad-omega\]\.ghm\[0\]\.omega: must be positive"),
        ('material = 3', r"patches\[0\]\.viscoelastic\.material: must be a material's name"),
        ('material = "paper-piezo"', r"'paper-piezo' .* has d31, which a viscoelastic layer "
                                     r"does not take"),
    ]
    for vem, message in cases:
        config.write_text(two_patch(vem))
        assert main(["modes", str(config), "--materials", str(mats)]) == 2
        assert re.search(message, errors_of(capsys))
    assert main(["modes", "--paper", "structure1", "--materials", str(mats)]) == 2
    assert "--materials: goes with CONFIG" in errors_of(capsys)


# --------------------------------------------------------------------------- from data


def write_table(path, g, columns=("storage_modulus_pa", "loss_modulus_pa"), scale=1.0):
    """A CSV of the complex modulus ``g * scale`` (scale: E/G for extension columns)."""
    e = g * scale
    loss = e.imag if columns[1] != "loss_factor" else e.imag / e.real
    rows = "".join(f"{f!r},{s!r},{x!r}\n" for f, s, x in zip(FREQUENCY_HZ.tolist(),
                                                             e.real.tolist(), loss.tolist()))
    path.write_text(f"frequency_hz,{columns[0]},{columns[1]}\n{rows}")
    return path


@pytest.mark.parametrize("columns, nu", [
    (("storage_modulus_pa", "loss_modulus_pa"), None),
    (("storage_modulus_pa", "loss_factor"), None),
    (("youngs_storage_modulus_pa", "youngs_loss_modulus_pa"), 0.45),
    (("youngs_storage_modulus_pa", "loss_factor"), 0.49),
], ids=["shear", "shear-loss-factor", "extension", "extension-loss-factor"])
def test_data_fitted_on_load_recovers_an_exact_ghm_material(tmp_path, columns, nu):
    g = ghm_modulus(2j * np.pi * FREQUENCY_HZ, G_INF_PA, TWO_TERMS)
    # E = 2 (1 + nu) G: the extension table of the same shear material
    write_table(tmp_path / "vem.csv", g, columns, 1.0 if nu is None else 2 * (1 + nu))
    extra = "" if nu is None else f"\npoisson_ratio = {nu}"
    config = tmp_path / "beam.toml"
    config.write_text(two_patch(f'density = 1250.0\ndata = "vem.csv"\nterms = 2{extra}'))
    vem = acld.load_config(config).patches[1].viscoelastic
    # reference: the generating material, at the data and between the data points
    f = np.geomspace(1.0, 3000.0, 157)
    got = ghm_modulus(2j * np.pi * f, vem.g_inf, np.array([[t.alpha, t.zeta, t.omega]
                                                            for t in vem.ghm]))
    assert np.abs(got / ghm_modulus(2j * np.pi * f, G_INF_PA, TWO_TERMS) - 1).max() < 1e-6
    assert vem.fit.n_terms == 2 and vem.fit.max_modulus_error < 1e-6
    assert vem.fit.n_points == FREQUENCY_HZ.size and len(vem.fit.sha256) == 64


def test_the_fit_is_recorded_on_the_model_file(tmp_path, capsys):
    g = ghm_modulus(2j * np.pi * FREQUENCY_HZ, G_INF_PA, TWO_TERMS)
    write_table(tmp_path / "vem.csv", g)
    config = tmp_path / "beam.toml"
    config.write_text(two_patch('density = 1250.0\ndata = "vem.csv"\nterms = 2'))
    out = tmp_path / "beam.npz"
    assert main(["reduce", str(config), "--output", str(out)]) == 0
    meta = acld.load_model(out).metadata
    fit = meta["config"]["patches"][0]["viscoelastic"]["fit"]
    assert fit["data"] == str(tmp_path / "vem.csv") and fit["max_modulus_error"] < 1e-6


def test_the_cache_is_used(tmp_path, cache):
    g = ghm_modulus(2j * np.pi * FREQUENCY_HZ, G_INF_PA, TWO_TERMS)
    write_table(tmp_path / "vem.csv", g)
    config = tmp_path / "beam.toml"
    # two patches of one data file: one fit
    config.write_text(two_patch('density = 1250.0\ndata = "vem.csv"\nterms = 2'))
    before = fit_cache.fits_computed
    first = acld.load_config(config)
    assert fit_cache.fits_computed == before + 1
    entries = list(cache.iterdir())
    assert len(entries) == 1 and entries[0].suffix == ".json"
    stamp = entries[0].stat().st_mtime_ns
    second = acld.load_config(config)
    # evidence that the second load did not refit: no fit counted, the entry untouched
    assert fit_cache.fits_computed == before + 1
    assert list(cache.iterdir()) == entries and entries[0].stat().st_mtime_ns == stamp
    assert second == first
    # other options are another entry: terms = 1 fits again
    config.write_text(two_patch('density = 1250.0\ndata = "vem.csv"\nterms = 1'))
    acld.load_config(config)
    assert fit_cache.fits_computed == before + 2 and len(list(cache.iterdir())) == 2
    # a damaged entry is refitted, not trusted
    config.write_text(two_patch('density = 1250.0\ndata = "vem.csv"\nterms = 2'))
    good = entries[0].read_text()
    for n, damaged in enumerate(("{not json", good.replace('"g_inf": ', '"g_inf": -'))):
        entries[0].write_text(damaged)
        assert acld.load_config(config) == first
        assert fit_cache.fits_computed == before + 3 + n


def test_a_cache_that_cannot_be_written_is_not_an_error(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("ACLD_CACHE_DIR", str(blocker / "cache"))  # under a file
    g = ghm_modulus(2j * np.pi * FREQUENCY_HZ, G_INF_PA, TWO_TERMS)
    write_table(tmp_path / "vem.csv", g)
    config = tmp_path / "beam.toml"
    config.write_text(two_patch('density = 1250.0\ndata = "vem.csv"\nterms = 2'))
    before = fit_cache.fits_computed
    assert acld.load_config(config) == acld.load_config(config)
    assert fit_cache.fits_computed == before + 2


def test_a_sweep_of_a_beam_naming_materials(tmp_path, capsys):
    mats = tmp_path / "mats.toml"
    mats.write_text('[soft-vem]\nsource = "test material"\ndensity = 1100.0\n'
                    'g_inf = 3.0e5\nghm = [ { alpha = 5.0, zeta = 3.0, omega = 2.0e4 } ]\n')
    config = tmp_path / "beam.toml"
    config.write_text(two_patch('material = "soft-vem"'))
    table = tmp_path / "sweep.csv"
    assert main(["sweep", str(config), "--materials", str(mats), "--vary",
                 "patches.0.start=0.0,0.02", "--output", str(table), "--workers", "1",
                 "--json"]) == 0
    capsys.readouterr()
    row = table.read_text().splitlines()[2].split(",")
    # reference: the same beam written out, the first patch moved by hand
    written = two_patch('density = 1100.0\ng_inf = 3.0e5\n'
                        'ghm = [ { alpha = 5.0, zeta = 3.0, omega = 2.0e4 } ]')
    written = written.replace("start = 0.0\n", "start = 0.02\n", 1)
    modes = acld.full_modes(acld.build_model(acld.loads_config(written)), 4).first(4)
    assert np.allclose([float(v) for v in row[1:5]], modes.frequencies_hz, rtol=1e-12)


def test_a_material_with_data_is_relative_to_its_file(tmp_path, capsys):
    folder = tmp_path / "materials"
    folder.mkdir()
    g = ghm_modulus(2j * np.pi * FREQUENCY_HZ, G_INF_PA, TWO_TERMS)
    write_table(folder / "vem.csv", g)
    mats = folder / "mats.toml"
    mats.write_text('[measured]\nsource = "test data"\ndensity = 1250.0\n'
                    'data = "vem.csv"\nterms = 2\n')
    config = tmp_path / "beam.toml"
    config.write_text(two_patch('material = "measured"'))
    vem = acld.load_config(config, materials=[mats]).patches[0].viscoelastic
    assert vem.fit.data == str(folder / "vem.csv")


BAD_DATA = [
    ('data = "missing.csv"', "missing.csv: file not found"),
    ('data = "vem.csv"\nterms = 9', r"patches\[0\]\.viscoelastic\.terms: must be an integer "
                                    r"from 1 to 6"),
    ('terms = 2\ng_inf = 1e5\nghm = [ { alpha = 1.0, zeta = 1.0, omega = 1e3 } ]',
     r"patches\[0\]\.viscoelastic\.terms: goes with data"),
    ('data = "vem.csv"\ng_inf = 1e5', r"patches\[0\]\.viscoelastic\.g_inf: give the modulus "
                                      r"as data or as g_inf and ghm, not both"),
    ('data = "youngs.csv"', "needs the layer's poisson_ratio"),
    ('data = "youngs.csv"\npoisson_ratio = 0.7', r"poisson_ratio: must be a number in "
                                                 r"\(0, 0\.5\]"),
    ('data = "short.csv"\nterms = 2', r"patches\[0\]\.viscoelastic\.data \(.*short.csv\): "
                                      r"terms: 2 terms have 7 parameters"),
    ('data = 3', r"data: must be the path of a CSV modulus table"),
    ('data = "."', "is a folder, not a modulus table"),
]


BAD_DATA.append(('data = "at25.csv"\ntemperature_shift = { model = "wlf", c1 = 9.0, '
                 'c2 = 110.0, reference_temperature = 20.0 }',
                 r"patches\[0\]\.viscoelastic\.temperature_shift\.reference_temperature: "
                 r"must be the temperature the data was measured at \(25 degC; got 20\)"))


@pytest.mark.parametrize("vem, message", BAD_DATA, ids=[m[:30] for _, m in BAD_DATA])
def test_bad_data_files(tmp_path, capsys, vem, message):
    g = ghm_modulus(2j * np.pi * FREQUENCY_HZ, G_INF_PA, TWO_TERMS)
    write_table(tmp_path / "vem.csv", g)
    write_table(tmp_path / "youngs.csv", g, ("youngs_storage_modulus_pa", "loss_factor"))
    lines = write_table(tmp_path / "at25.csv", g).read_text().splitlines()
    (tmp_path / "at25.csv").write_text("temperature_c," + lines[0] + "\n"
                                       + "".join(f"25,{line}\n" for line in lines[1:]))
    (tmp_path / "short.csv").write_text("frequency_hz,storage_modulus_pa,loss_factor\n"
                                        + "".join(f"{f},1e6,0.5\n" for f in range(1, 6)))
    config = tmp_path / "beam.toml"
    config.write_text(two_patch(f"density = 1250.0\n{vem}"))
    assert main(["modes", str(config)]) == 2
    assert re.search(message, errors_of(capsys))
