"""Where the package's shipped files live (AMENT_PREFIX_PATH may be unset with the PyPI wheels).

One search for every caller (model files, criteria constants, bags): the source checkout
(editable install, tests), then the install prefix the package itself sits in (a colcon or pip
install: <prefix>/lib/pythonX.Y/site-packages/cspine_ros next to <prefix>/share/cspine_ros), then
sys.prefix and every AMENT_PREFIX_PATH entry.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

_PKG = Path(__file__).resolve().parent


def _candidates() -> list[Path]:
    out = [_PKG.parent]  # source checkout: config/ sits beside the package
    out += [p / "share" / "cspine_ros" for p in _PKG.parents]
    out.append(Path(sys.prefix) / "share" / "cspine_ros")
    out += [Path(p) / "share" / "cspine_ros" for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    return out


def share_dir() -> Path:
    """The folder holding config/ and bags/ (see module docstring for the search order)."""
    cands = _candidates()
    for cand in cands:
        if (cand / "config" / "upper_cervical.yaml").is_file():
            return cand
    raise FileNotFoundError("cspine_ros share folder (config/, bags/) not found; looked in: "
                            + ", ".join(str(c) for c in cands))


#: Shipped model files by name (``seed`` is the paper's model under its other name; ``occupant_*``: the neck
#: model on the NBDL restraint, base = the vehicle, for the ``vehicle`` IMU mount: docs/occupant.md).
MODELS = {"full_cervical": "full_cervical.yaml", "upper_cervical": "upper_cervical.yaml", "seed": "upper_cervical.yaml",
          "upper_cervical_damped": "upper_cervical_damped.yaml",
          "occupant_upper_cervical": "occupant_upper_cervical.yaml",
          "occupant_full_cervical": "occupant_full_cervical.yaml"}
#: The neck model each occupant model carries (a neck model name given with the vehicle mount means this).
OCCUPANT_MODELS = {"upper_cervical": "occupant_upper_cervical", "seed": "occupant_upper_cervical",
                   "full_cervical": "occupant_full_cervical"}
#: The model the node, the demo and the offline tools use unless told otherwise.
DEFAULT_MODEL = "upper_cervical"


def default_model_path() -> Path:
    return model_path(DEFAULT_MODEL)


def model_path(name_or_path: str | os.PathLike[str]) -> Path:
    """A shipped model by name (:data:`MODELS`), or a model file path as given. ValueError for a bare
    name that is neither (the message lists the shipped names)."""
    s = os.fspath(name_or_path)
    if s in MODELS:
        return share_dir() / "config" / MODELS[s]
    p = Path(s)
    if p.suffix.lower() in (".yaml", ".yml") or p.exists() or os.sep in s:
        return p
    raise ValueError(f"unknown model {s!r}: give a model file path or one of {sorted(MODELS)}")


def bags_dir() -> Path:
    return share_dir() / "bags"
