#!/opt/murk-venv/bin/python
"""Rel-RMSE of renders against a reference (benches/README.md, "The
light-aligned deep shadow map"): the RMSE of the beauty's RGB over the
reference's mean, as bench_equal_error.py measures it.

  $MURK_PY tools/bench/prod_error.py REF.exr A.exr [B.exr ...]
"""
import os
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_equal_error import rel_rmse, rgb  # noqa: E402


def main():
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    ref = rgb(sys.argv[1])
    for path in sys.argv[2:]:
        img = rgb(path)
        bias = float((img.mean() - ref.mean()) / ref.mean())
        print(f"{path}: rel-RMSE {100 * rel_rmse(img, ref):.3f} %, mean {100 * bias:+.3f} %")


if __name__ == "__main__":
    main()
