"""Numbers printed in the paper, for comparison (never for fitting).

Source: ``shared/paper/acld-paper.txt``, Table 2 (natural frequencies, Hz), read as
NOTES.md explains: "before" is the full GHM model, "after" the condensed one.
"""

from __future__ import annotations

#: Table 2, "before" (full GHM model) columns, modes 1-4, Hz.
TABLE2_FULL_HZ = {
    "structure1": (27.24, 150.54, 444.06, 874.34),
    "structure2": (24.76, 160.84, 460.35, 879.23),
    "structure3": (21.28, 158.79, 448.75, 883.02),
}
#: Table 2, "after" (condensed model) columns, modes 1-4, Hz.
TABLE2_CONDENSED_HZ = {
    "structure1": (27.24, 150.54, 444.05, 874.34),
    "structure2": (24.76, 160.83, 460.35, 879.23),
    "structure3": (21.28, 158.78, 448.74, 883.01),
}
#: Table 2, "Shi [10]" and "Present" columns: a reference beam the paper never describes.
TABLE2_SHI_HZ = (27.9, 150.12, 442.97, 831.76)
TABLE2_PRESENT_HZ = (27.89, 150.12, 443.65, 832.14)
SHI_NOTE = ("The 'Shi [10]' / 'Present' columns of Table 2 refer to a reference beam that "
            "the paper does not describe; no patch placement on the 8-element mesh "
            "reproduces them within 1% (NOTES.md), so they are shown, not reproduced.")
