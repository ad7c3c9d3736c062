"""Build ``transit_ship.py`` into ``TransitShip.fmu`` with pythonfmu, as its authors would (no vesselpf involved).

Usage::

    python examples/third_party_hull/build_fmu.py --out TransitShip.fmu

The same as ``pythonfmu build -f transit_ship.py``: pythonfmu's default options, so the model description has
neither units nor output dependencies (README.md).
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCRIPT = HERE / "transit_ship.py"


def build(out) -> Path:
    """Build the FMU into ``out`` (a ``.fmu`` path); returns it."""
    from pythonfmu.builder import FmuBuilder

    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="transit_ship_") as td:
        fmu = Path(FmuBuilder.build_FMU(SCRIPT, dest=td))
        shutil.move(str(fmu), str(out))
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--out", default="TransitShip.fmu", help="the .fmu to write (default: TransitShip.fmu)")
    print(build(p.parse_args(argv).out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
