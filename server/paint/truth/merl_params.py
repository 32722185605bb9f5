"""Reading the published MERL fits (``shared/data/merl_fits``) into truth-model parameters.

Only :mod:`tools.make_catalog` reads the CSV files; it copies each row it uses, with the
citation below, into the paint file's ``source.truth`` block, so the product never needs the
shared data folder at run time.
"""

from __future__ import annotations

import csv
from pathlib import Path

ABC_CITATION = (
    "ABC BRDF fit of the MERL material (Low, Kronander, Ynnerman, Unger, 'BRDF models for accurate "
    "and efficient rendering of glossy surfaces', ACM TOG 31(1) 2012; parameters by J. Kronander, "
    "as tabulated in jdupuy/dj_brdf dj_brdf.h abc::s_data, commit 94cb16a). MERL BRDF database: "
    "Matusik, Pfister, Brand, McMillan, 'A data-driven reflectance model', ACM TOG 22(3) 2003."
)
SGD_CITATION = (
    "Shifted Gamma Distribution BRDF fit of the MERL material (Bagher, Soler, Holzschuch, 'Accurate "
    "fitting of measured reflectances using a Shifted Gamma micro-facet distribution', CGF 31(4), "
    "EGSR 2012, as tabulated in jdupuy/dj_brdf dj_brdf.h sgd::s_data, commit 94cb16a). MERL BRDF "
    "database: Matusik, Pfister, Brand, McMillan, 'A data-driven reflectance model', ACM TOG 22(3) 2003."
)
ABC_FILE = "merl_abc_low2012_paints.csv"
SGD_FILE = "merl_sgd_bagher2012_paints.csv"


def read_fit_row(csv_path: str | Path, material: str) -> dict[str, float | str]:
    """The row of ``material`` in a fits CSV (comment lines start with '#').

    Raises
    ------
    KeyError
        The material is not in the file (the message lists the ones that are).
    """
    path = Path(csv_path)
    with path.open(newline="") as fh:
        rows = list(csv.DictReader(line for line in fh if not line.startswith("#")))
    for row in rows:
        if row["material"] == material:
            out: dict[str, float | str] = {}
            for key, value in row.items():
                try:
                    out[key] = float(value)
                except (TypeError, ValueError):
                    out[key] = value
            return out
    raise KeyError(f"{path.name}: no material {material!r}; has {[r['material'] for r in rows]}")


def rgb(row: dict, name: str) -> list[float]:
    """The per-channel triple ``name_r, name_g, name_b`` of a fits row."""
    return [float(row[f"{name}_{c}"]) for c in "rgb"]
