#!/usr/bin/env python3
"""Write src/volume/cie1931_2deg.csv, the CIE 1931 2° colour-matching
functions that src/volume/blackbody.rs integrates Planck's law against.

  python3 -m venv /tmp/cie && /tmp/cie/bin/pip install colour-science==0.4.7
  /tmp/cie/bin/python tools/make_cie_cmf.py [OUT]

The values are the CIE's (CIE 018:2019 Table 6, dataset DOI
10.25039/CIE.DS.xvudnb9b, 360–830 nm at 1 nm), as colour-science (PyPI,
BSD-3-Clause) carries them in `colour.MSDS_CMFS["CIE 1931 2 Degree Standard
Observer"]`; each number is written to 10 significant digits. Against the CIE's
own CSV it differs in 8 entries (819–830 nm, the 7th digit: at most 5e-13
absolute, 8.4e-7 relative), far below what the blackbody tests resolve."""
import sys
import warnings

warnings.simplefilter("ignore")  # colour-science warns about absent SciPy/Matplotlib
import colour  # noqa: E402

HEADER = """\
# CIE 1931 2-degree standard observer colour-matching functions: lambda [nm], x, y, z.
# CIE 018:2019 Table 6 (International Commission on Illumination, Vienna), dataset
# DOI 10.25039/CIE.DS.xvudnb9b, CC BY-SA 4.0; 360-830 nm at 1 nm. Written by
# tools/make_cie_cmf.py from colour-science 0.4.7's copy of the table.
"""


def main():
    out = sys.argv[1] if len(sys.argv) > 1 else "src/volume/cie1931_2deg.csv"
    cmfs = colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"]
    lines = [HEADER]
    for lam in range(360, 831):
        # colour-science's copy carries residues of its own arithmetic
        # (|z| < 1e-20 above 650 nm) where the CIE's table has exact zeros.
        x, y, z = (0.0 if abs(v) < 1e-15 else float(v) for v in cmfs[lam])
        lines.append(f"{lam},{x:.10g},{y:.10g},{z:.10g}\n")
    with open(out, "w", newline="\n") as f:
        f.write("".join(lines))


if __name__ == "__main__":
    main()
