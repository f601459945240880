"""``acld control``'s arguments checked before any work, named as typed (review of issue 14).

Each case is one line naming the option, exit 2 and no file. The ranges are the module's
documented constants (``VEM_SCALE_RANGE``, ``ROLLOFF_MAX``); what they reject here once
overflowed (``--rolloff 1e300``: an OverflowError from ``zpk2ss``), failed inside LAPACK
(``--vem-scale 1e300,1e301``) or passed silently (``--vem-scale 1e-9,2`` made g_inf 5e-4 Pa;
``--sensor ''`` fell back to the default sensor and wrote the file).
"""

from __future__ import annotations

import json

import pytest

from acld.cli.main import main


@pytest.mark.parametrize("args, needle", [
    (["--law", "lqg", "--rolloff", "1e300"], "--rolloff: must be <= 1000"),
    (["--law", "hinf", "--sensor", "tip_velocity", "--vem-scale", "1e300,1e301"],
     "--vem-scale: must be <= 1000"),
    (["--law", "lqg", "--vem-scale", "1e-9,2"], "--vem-scale: must be >= 0.001"),
    (["--law", "lqg", "--sensor", ""], "--sensor: '' has an empty item"),
    (["--law", "ppf", "--sensor", "charge_3"], "--sensor: 'charge_3': there is no patch 3"),
    (["--law", "ppf", "--target-modes", "1,1"], "--target-modes: must be distinct"),
    (["--law", "ppf", "--target-modes", "99"], "--target-modes: must be <= 4"),
    (["--law", "hinf", "--sensor", "charge"], "--sensor: unknown 'charge'"),
])
def test_bad_argument_is_one_line_naming_the_option(tmp_path, capsys, args, needle):
    out = tmp_path / "c.npz"
    code = main(["control", "--paper", "structure1", *args, "--output", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("acld: error: ") and needle in err, err
    assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_ppf_text_shows_the_full_loops_first_mode_beside_the_reduced(tmp_path, capsys):
    # On structure 1 the 4-mode charge model has no charge feedthrough, so its loop's
    # first-mode damping (0.24%) is below the open loop's (0.249%) while the full loop's is
    # 0.61% (the reviewer's python-control loops gave both): the text must show the full one.
    out = tmp_path / "c.npz"
    assert main(["control", "--paper", "structure1", "--law", "ppf",
                 "--output", str(out), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    out.unlink()
    assert main(["control", "--paper", "structure1", "--law", "ppf",
                 "--output", str(out)]) == 0
    text = capsys.readouterr().out
    line = next(x for x in text.splitlines() if x.strip().startswith("full-model closed loop"))
    full = data["full_model_first_mode"]["full_damping_ratio"]
    assert f"{100 * full:7.4f}%" in line
    assert full > 1.5 * data["open_loop_damping_ratios"][0]  # issue 14's PPF target
