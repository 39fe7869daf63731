"""Aircraft constants: mass, inertia and reference geometry, by name or from a record's sidecar."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

from .errors import FlightIDError

_REQUIRED = ("mass", "Ix", "Iy", "Iz", "Ixz", "S", "s")


@dataclass(frozen=True)
class AircraftConstants:
    """Constants of one aircraft in SI units.

    ``s`` is the lateral reference length, half the wing span (CONVENTIONS.md);
    ``moment_reference`` is the point, in metres from the CG in body axes, about which
    the rolling and yawing moments and their derivatives are expressed.
    """

    name: str
    mass: float
    Ix: float
    Iy: float
    Iz: float
    Ixz: float
    S: float
    s: float
    cbar: float = float("nan")
    moment_reference: tuple[float, float, float] = (0.0, 0.0, 0.0)
    extra: dict = field(default_factory=dict, compare=False)

    @property
    def span(self) -> float:
        return 2.0 * self.s

    def to_dict(self) -> dict:
        out = asdict(self)
        extra = out.pop("extra")
        out["moment_reference"] = list(self.moment_reference)
        if out["cbar"] != out["cbar"]:  # NaN: not known
            out.pop("cbar")
        out.update(extra)
        return out

    @classmethod
    def from_dict(cls, d: dict) -> "AircraftConstants":
        if not isinstance(d, dict):
            raise FlightIDError("sidecar 'aircraft' must be an object with mass, inertia and geometry")
        name = d.get("name")
        if not any(k in d for k in _REQUIRED):
            # A sidecar may name a known aircraft and give nothing else.
            if isinstance(name, str):
                return get_aircraft(name)
        missing = [k for k in _REQUIRED if k not in d]
        if missing:
            raise FlightIDError(
                f"aircraft constants incomplete: missing {', '.join(missing)} in sidecar 'aircraft'"
                + (f" and '{name}' is not a known aircraft" if name else "")
            )
        vals = {}
        for k in _REQUIRED + ("cbar",):
            if k in d:
                try:
                    vals[k] = float(d[k])
                except (TypeError, ValueError):
                    raise FlightIDError(f"aircraft constant '{k}' is not a number: {d[k]!r}") from None
        for k in ("mass", "Ix", "Iy", "Iz", "S", "s"):
            if not vals[k] > 0:
                raise FlightIDError(f"aircraft constant '{k}' must be positive, got {vals[k]}")
        mref = d.get("moment_reference", (0.0, 0.0, 0.0))
        try:
            mref = tuple(float(x) for x in mref)
            assert len(mref) == 3
        except Exception:
            raise FlightIDError("aircraft 'moment_reference' must be [x, y, z] in metres") from None
        extra = {k: v for k, v in d.items() if k not in _REQUIRED + ("cbar", "name", "moment_reference")}
        return cls(name=str(name or "unnamed"), moment_reference=mref, extra=extra, **vals)


#: The DLR ATTAS research aircraft (Jategaonkar, Flight Vehicle System Identification).
ATTAS = AircraftConstants(
    name="ATTAS", mass=17631.0, Ix=1.33367e5, Iy=2.52687e5, Iz=3.59593e5, Ixz=1.14420e4,
    S=64.0, s=10.75, cbar=3.159,
)

#: Sensor and reference positions of the ATTAS, metres from the CG, body axes.
ATTAS_GEOMETRY = {
    "aerodynamic_centre": (-0.02, -0.01, -0.12),
    "accel_position": (-1.010, 0.886, 0.103),
    "engine_position": (-1.343, 2.990, -0.652),
    "flow_position": (13.080, -0.010, -0.027),
}

KNOWN_AIRCRAFT = {"ATTAS": ATTAS}


def get_aircraft(name: str) -> AircraftConstants:
    """Constants of a known aircraft by name (case-insensitive)."""
    for key, ac in KNOWN_AIRCRAFT.items():
        if key.lower() == str(name).lower():
            return ac
    raise FlightIDError(
        f"unknown aircraft '{name}': give its constants in the sidecar (known: {', '.join(KNOWN_AIRCRAFT)})"
    )


#: The ATTAS lateral-directional derivatives at 1 deg landing flap (the Delta-method paper's
#: reference columns, half-span normalisation, about the CG), by equivalent airspeed in knots (the
#: paper's indicated airspeed, taken as equivalent airspeed throughout the toolkit).
#: The 250 kn Cn_da is not legible in the paper and is kept 0.
ATTAS_REFERENCE_DERIVATIVES = {
    160.0: {"Cy_0": 0.0, "Cy_beta": -1.132, "Cy_p": 0.303, "Cy_r": 0.727, "Cy_da": 0.029, "Cy_dr": 0.191,
            "Cl_0": 0.0, "Cl_beta": -0.126, "Cl_p": -0.978, "Cl_r": 0.418, "Cl_da": -0.247, "Cl_dr": 0.046,
            "Cn_0": 0.0, "Cn_beta": 0.281, "Cn_p": -0.115, "Cn_r": -0.495, "Cn_da": 0.0, "Cn_dr": -0.166},
    250.0: {"Cy_0": 0.0, "Cy_beta": -1.156, "Cy_p": 0.207, "Cy_r": 0.511, "Cy_da": 0.0037, "Cy_dr": 0.222,
            "Cl_0": 0.0, "Cl_beta": -0.116, "Cl_p": -1.014, "Cl_r": 0.319, "Cl_da": -0.256, "Cl_dr": 0.043,
            "Cn_0": 0.0, "Cn_beta": 0.297, "Cn_p": -0.049, "Cn_r": -0.599, "Cn_da": 0.0, "Cn_dr": -0.169},
}


def attas_derivatives(eas_kts: float = 160.0) -> dict:
    """ATTAS reference derivatives at an equivalent airspeed (kn), linear in speed between 160 and 250 kn
    (held constant outside), as the 3-DOF reference model uses them."""
    lo, hi = ATTAS_REFERENCE_DERIVATIVES[160.0], ATTAS_REFERENCE_DERIVATIVES[250.0]
    w = min(max((float(eas_kts) - 160.0) / 90.0, 0.0), 1.0)
    return {k: (1 - w) * lo[k] + w * hi[k] for k in lo}
