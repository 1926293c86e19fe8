"""Material records and the presets in ``fixtures/materials/*.json``.

A record holds SI values: Young's modulus E (Pa), Poisson's ratio nu, the
material fringe constant f_sigma (N/m per fringe), the specimen thickness (m),
the calibrated P/Nd constant (N/m per fringe, or None), and the friction
coefficient mu. Presets are read from the project's ``fixtures/materials``
folder (and from every folder in the ``PHOTOLATTICE_MATERIALS`` path list);
a path to a JSON file of the same form is accepted wherever a name is.
"""

import dataclasses
import json
import os
from pathlib import Path

from .._shared.errors import InputError
from .._shared.validation import positive_number
from .stress_optic import theoretical_pnd

_FIXTURE_DIR = Path(__file__).resolve().parents[2] / "fixtures" / "materials"

_FIELDS = {
    "name": "name",
    "youngs_modulus_Pa": "E_Pa",
    "poisson_ratio": "nu",
    "fringe_constant_N_per_m": "f_sigma_N_per_m",
    "thickness_m": "thickness_m",
    "pnd_N_per_m": "pnd_N_per_m",
    "friction_coefficient": "mu",
}


@dataclasses.dataclass(frozen=True)
class Material:
    """A photoelastic (or lattice) material in SI units."""

    name: str
    youngs_modulus_Pa: float
    poisson_ratio: float
    fringe_constant_N_per_m: float | None
    thickness_m: float
    pnd_N_per_m: float | None
    friction_coefficient: float
    source: str = ""

    @property
    def theoretical_pnd_N_per_m(self):
        """pi f_sigma / 2, or None where f_sigma is unknown."""
        if self.fringe_constant_N_per_m is None:
            return None
        return theoretical_pnd(self.fringe_constant_N_per_m)

    def pnd_report(self):
        """One line comparing the calibrated P/Nd with the theoretical pi f_sigma / 2."""
        theory = self.theoretical_pnd_N_per_m
        if theory is None:
            return f"{self.name}: no fringe constant, no P/Nd"
        if self.pnd_N_per_m is None:
            return f"{self.name}: P/Nd theoretical pi*f_sigma/2 = {theory:,.0f} N/m (not calibrated)"
        diff = (theory - self.pnd_N_per_m) / self.pnd_N_per_m
        return (f"{self.name}: P/Nd calibrated {self.pnd_N_per_m:,.0f} N/m, "
                f"theoretical pi*f_sigma/2 = {theory:,.0f} N/m ({diff:+.1%})")


def _search_dirs():
    dirs = [Path(p) for p in os.environ.get("PHOTOLATTICE_MATERIALS", "").split(os.pathsep) if p]
    dirs.append(_FIXTURE_DIR)
    return [d for d in dirs if d.is_dir()]


def list_materials():
    """Names of the presets that can be loaded by name, sorted."""
    names = set()
    for d in _search_dirs():
        names.update(p.stem for p in d.glob("*.json"))
    return sorted(names)


def material_from_dict(record, *, where="material"):
    """Build a :class:`Material` from a JSON-style dict (keys of the preset files)."""
    if not isinstance(record, dict):
        raise InputError(f"{where}: expected a JSON object, got {type(record).__name__}")
    values = {}
    for attr, key in _FIELDS.items():
        if key not in record:
            raise InputError(f"{where}: missing key '{key}'; every material gives "
                             + ", ".join(_FIELDS.values()))
        values[attr] = record[key]
    if not isinstance(values["name"], str) or not values["name"]:
        raise InputError(f"{where}.name: expected a non-empty string")
    for attr in ("youngs_modulus_Pa", "thickness_m"):
        values[attr] = positive_number(values[attr], f"{where}.{_FIELDS[attr]}")
    for attr in ("fringe_constant_N_per_m", "pnd_N_per_m"):
        if values[attr] is not None:
            values[attr] = positive_number(values[attr], f"{where}.{_FIELDS[attr]}")
    nu = values["poisson_ratio"]
    if isinstance(nu, bool) or not isinstance(nu, (int, float)) or not -1.0 < nu < 0.5:
        raise InputError(f"{where}.nu: Poisson's ratio must be a number in (-1, 0.5), got {nu!r}")
    values["poisson_ratio"] = float(nu)
    values["friction_coefficient"] = positive_number(values["friction_coefficient"], f"{where}.mu",
                                                     allow_zero=True)
    return Material(source=str(record.get("source", "")), **values)


def load_material(name_or_path):
    """Load a preset by name (``'psm1'``, ``'quartz'``) or a material JSON file by path."""
    candidate = Path(str(name_or_path))
    if candidate.suffix == ".json":
        path = candidate
        if not path.is_file():
            raise InputError(f"material: no file {path}; give a preset name ({', '.join(list_materials())}) "
                             "or the path of a material JSON file")
    else:
        path = next((d / f"{name_or_path}.json" for d in _search_dirs()
                     if (d / f"{name_or_path}.json").is_file()), None)
        if path is None:
            known = ", ".join(list_materials()) or "none found"
            raise InputError(f"material: unknown material {name_or_path!r}; known presets: {known} "
                             "(or give the path of a material JSON file)")
    try:
        record = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"material file {path}: not valid JSON ({exc.msg} at line {exc.lineno})") from None
    return material_from_dict(record, where=f"material {path.name}")
