"""Beams the paper never printed, shared by the control, tuning and simulation tests."""

from __future__ import annotations

from functools import lru_cache

import acld

_PATCH = """
[[patches]]
start = {start}
length = 0.0436
[patches.viscoelastic]
thickness = 0.00025
density = 1250.0
g_inf = 5.0e5
ghm = [ {{ alpha = 6.0, zeta = 4.0, omega = 1.0e4 }} ]
[patches.piezo]
thickness = 0.000762
youngs_modulus = 7.4e10
density = 7600.0
d31 = -1.75e-10
{rating}"""

#: Two patches (elements 2-3 and 6-7 of 12) on the paper's 0.2616 m beam, with the paper's
#: materials (Table 1); the second patch has a 200 V actuator rating.
TWO_PATCH_TOML = """
[beam]
length = 0.2616
width = 0.0127
thickness = 0.002286
youngs_modulus = 7.1e10
density = 2700.0

[mesh]
elements = 12
""" + _PATCH.format(start=0.0218, rating="") + _PATCH.format(start=0.109,
                                                              rating="max_voltage = 200.0")


@lru_cache(maxsize=1)
def two_patch_model():
    """The 4-mode reduced model of :data:`TWO_PATCH_TOML` (8 states, 2 voltages)."""
    return acld.reduce_model(acld.loads_config(TWO_PATCH_TOML)).reduced
