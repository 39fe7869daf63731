#!/usr/bin/env python3
"""Generate the JSBSim ATTAS model (``aircraft/ATTAS/``) from the toolkit's ATTAS constants.

The committed XML under ``aircraft/ATTAS/`` is what JSBSim loads and what
``flightid.simulation.jsbsim`` reads the aircraft constants and the true derivatives from;
this script is how it was made, so that the mass, inertia, geometry and the lateral
derivative tables come from one place (``flightid.aircraft``) and the longitudinal design
tables below are written down with their reasons.

    python3 tools/make_attas_xml.py           # rewrite aircraft/ATTAS/
    python3 tools/make_attas_xml.py --check   # exit 1 if the committed files differ (also --smoke)

The file itself is written by ``flightid.exporting.jsbsim_xml`` (the writer ``flightid export``
uses for identified models too), whose docstring lists the conventions written into it (body-axis
forces, half-span Cl and Cn, q cbar/(2V), the surfaces' signs, the aerodynamic reference point at
the CG); this script gives it the ATTAS: constants, tables, stall and sideslip fall-off,
actuators, engines, and writes the engine files.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from flightid.aircraft import ATTAS, ATTAS_GEOMETRY, ATTAS_REFERENCE_DERIVATIVES
from flightid.exporting.jsbsim_xml import AircraftXML, aircraft_xml, body_to_structural

OUT = ROOT / "aircraft" / "ATTAS"

#: Fuel aboard (kg), in two tanks lumped at the CG so that the published inertia, which is the
#: aircraft's with the test's fuel, is exactly the one flown; fuel burn is frozen by the driver.
FUEL_KG = (1500.0, 1500.0)

#: Longitudinal derivatives (CONVENTIONS.md "Longitudinal": stability-axis CL, CD, Cm about the
#: CG, q as q cbar/(2V), de trailing edge down positive) against equivalent airspeed, written
#: like the lateral tables. ATTAS-like design values, not identified ones: an equation-error
#: fit of the real fAttasElv1 (200 kn, 16,000 ft, thrust and its moment removed) gives
#: CL_alpha 5.6, CL_de 0.76, Cm_0 0.11, Cm_alpha -1.04, Cm_q -33, Cm_de -1.46, CD_0 0.037,
#: CD_alpha 0.15, CD_alpha2 1.9. CL_0 0.25 and CL_alpha 5.1 are the 3-DOF model's nominal lift
#: curve (the same trim angle of attack); Cm_0 puts the trim elevator near the real flight's
#: (+2.3 deg at 200 kn). The values do not change with speed: the speed changes within one
#: manoeuvre (a few knots in a 3-2-1-1, 15 kn in a phugoid) would otherwise act as speed
#: derivatives the contract's models do not have, and the truth would hold at the trim speed
#: only (a compressibility growth of CL_alpha by 6 % from 160 to 250 kn biased CL_q and CL_de
#: of a 3-2-1-1 at 220 kn by 2 %, and Cm_q of a phugoid by 12 %). There is no Cm_alphadot
#: term: Cm_q is the whole pitch damping, as in the ATTAS toolbox's own models.
LONGITUDINAL_VALUES = {"CL_0": 0.25, "CL_alpha": 5.1, "CL_q": 6.0, "CL_de": 0.36,
                       "CD_0": 0.038, "CD_alpha": 0.16, "CD_alpha2": 1.75, "CD_de": 0.05,
                       "Cm_0": 0.10, "Cm_alpha": -1.10, "Cm_q": -26.0, "Cm_de": -1.50}
LONGITUDINAL_DERIVATIVES = {kts: LONGITUDINAL_VALUES for kts in (160.0, 250.0)}

#: Stall: lift lost against the linear lift curve, zero from -10 to 12 deg angle of
#: attack, so that the derivatives are the truth there; CL_max about 1.40 at 16 deg.
CL_STALL_DEG = [(-30.0, 1.40), (-20.0, 0.53), (-10.0, 0.0), (12.0, 0.0), (14.0, -0.126),
                (16.0, -0.274), (18.0, -0.532), (22.0, -1.11), (30.0, -1.97)]

#: Kirchhoff's flow separation (Fischenberg's stall model, as flightid.models.kirchhoff fits it),
#: off unless the property aero/attas/kirchhoff-on is set to 1 (``simulate_jsbsim(...,
#: stall=True)``): then it replaces the CL-stall table (flightid.exporting.jsbsim_stall writes
#: it). alpha* 13.75 deg: the flow is attached (1 - x below 1e-4) at the 4-6 deg of the other
#: manoeuvres; with the switch off every term is multiplied by zero and the flight is the one
#: without it, to the bit.
KIRCHHOFF = {"a1": 28.0, "alpha_star": 0.24, "tau1": 0.2, "tau2": 0.3, "CD_sep": 0.06, "Cm_sep": -0.08}

#: Sideslip seen by the beta terms of Cy, Cl, Cn: exactly beta within +/-5 deg (the tables'
#: linear range), falling off beyond it (fin and dihedral effect losing effectiveness).
BETA_EFFECTIVE_DEG = [(-30.0, -20.5), (-20.0, -16.0), (-10.0, -9.2), (-5.0, -5.0),
                      (5.0, 5.0), (10.0, 9.2), (20.0, 16.0), (30.0, 20.5)]

#: Control surfaces: limits (deg), actuator first-order lag (1/s) and rate limit (deg/s);
#: assumed values for fast hydraulic actuators, not from the source.
SURFACES = {
    "elevator": {"min": -25.0, "max": 15.0, "lag": 20.0, "rate": 60.0},
    "aileron": {"min": -20.0, "max": 20.0, "lag": 20.0, "rate": 60.0},
    "rudder": {"min": -25.0, "max": 25.0, "lag": 20.0, "rate": 60.0},
}

#: Engines: two Rolls-Royce/SNECMA M45H turbofans, 7,760 lbf static thrust each, their thrust
#: lines parallel to body x (no inclination: the source gives none).
ENGINE = {"milthrust_lbf": 7760.0, "bypass": 2.8, "tsfc": 0.46, "inclination_deg": 0.0}

HEADER = """  <author> flightid </author>
  <description> DLR ATTAS (modified VFW-614) research aircraft, for lateral-directional and
   longitudinal system identification studies, landing flap 1 deg </description>
  <reference refID="Jategaonkar" author="R. V. Jategaonkar"
   title="Flight Vehicle System Identification: A Time-Domain Methodology (mass, inertia, geometry)" date="2015"/>
  <reference refID="Delta" author="(the Delta-method paper)"
   title="Estimation of Aircraft Lateral-Directional Parameters Using Neural Networks (the Delta-method paper: derivative tables)" date=""/>
  <note> Conventions (flightid CONVENTIONS.md): all aerodynamic forces are in body axes;
   the lateral-directional coefficients aero/attas/Cy, Cl, Cn use the HALF span s = b/2
   (rolling moment = qbar S s Cl), rate regressors p s/V and r s/V (aero/bi2vel = b/(2V)).
   da = (right - left)/2 aileron, trailing edge down positive (positive da rolls left);
   dr trailing edge left positive (positive dr yaws the nose left); de trailing edge down
   positive. The aerodynamic reference point is the CG: the derivatives are about the CG. </note>
  <note> The lateral derivatives are tables against equivalent airspeed whose values at 160
   and 250 kn are the published ATTAS values (Cn_da at 250 kn is illegible in the source
   and kept 0); the beta terms are linear within +/-5 deg of sideslip and fall off beyond.
   The longitudinal derivatives (aero/derivatives/CL_*, CD_*, Cm_*: stability-axis lift and
   drag, pitching moment about the CG, q cbar/(2V) = q * aero/ci2vel) are tables against
   equivalent airspeed too, exact from -10 to 12 deg angle of attack (a stall increment
   beyond); they, the engines and the actuators are ATTAS-like design values (see
   tools/make_attas_xml.py), not identified ones. </note>
  <note> Sensors (from the CG, body axes): accelerometer {accel} m
   (the accelerometers below), nose-boom flow sensors {flow} m
   (structural {flow_structural} m). </note>
"""

#: The tail's areas and arms (m2, m): not used by the aerodynamics, given for completeness.
TAIL_METRICS = """  <htailarea unit="M2"> 16.5 </htailarea>
  <htailarm unit="M"> 10.5 </htailarm>
  <vtailarea unit="M2"> 12.0 </vtailarea>
  <vtailarm unit="M"> 9.6 </vtailarm>
"""


def attas() -> AircraftXML:
    """The ATTAS as the shared writer takes it."""
    geo = ATTAS_GEOMETRY
    flow = body_to_structural(geo["flow_position"])
    x, y, z = geo["engine_position"]
    header = HEADER.format(accel=tuple(geo["accel_position"]), flow=tuple(geo["flow_position"]),
                           flow_structural=tuple(round(v, 4) for v in flow))
    return AircraftXML(
        name="ATTAS", constants=ATTAS, lateral=ATTAS_REFERENCE_DERIVATIVES, longitudinal=LONGITUDINAL_DERIVATIVES,
        fileheader=header,
        generated_by="Generated by tools/make_attas_xml.py from flightid/aircraft.py; edit that script, not this file.",
        surfaces=SURFACES, engine_positions=[(x, y, z), (x, -y, z)], engine_file="M45H",
        engine_inclination_deg=ENGINE["inclination_deg"], fuel_kg=FUEL_KG, accel_position=geo["accel_position"],
        beta_effective_deg=BETA_EFFECTIVE_DEG, cl_stall_deg=CL_STALL_DEG, tail_metrics=TAIL_METRICS, kirchhoff=KIRCHHOFF,
        titles=("lateral-directional: derivative tables (the truth)",
                "longitudinal: derivative tables (the truth; design values)"))


def thrust_lapse(mach: float, density_alt_ft: float) -> float:
    """Maximum-thrust lapse of a medium-bypass turbofan: density ratio^0.8, a ram dip and recovery."""
    sigma = (1.0 - 6.8756e-6 * density_alt_ft) ** 4.2559 if density_alt_ft < 36089 else 0.2971 * np.exp(
        -(density_alt_ft - 36089) / 20806.0)
    return max(0.0, sigma ** 0.8 * (1.0 - 0.45 * mach + 0.35 * mach * mach))


def engine_xml() -> str:
    machs = [0.0, 0.2, 0.4, 0.6, 0.8, 1.0]
    alts = [-10000, 0, 10000, 20000, 30000, 40000, 50000]

    def table(f):
        head = "          " + " ".join(f"{a:>8d}" for a in alts)
        rows = "\n".join(f"     {m:4.1f} " + " ".join(f"{f(m, a):8.4f}" for a in alts) for m in machs)
        return (f"""   <table>
    <independentVar lookup="row">velocities/mach</independentVar>
    <independentVar lookup="column">atmosphere/density-altitude</independentVar>
    <tableData>
{head}
{rows}
    </tableData>
   </table>""")

    return f"""<?xml version="1.0"?>
<!-- Generated by tools/make_attas_xml.py. Rolls-Royce/SNECMA M45H-01 turbofan of the VFW-614 /
     ATTAS: {ENGINE['milthrust_lbf']:g} lbf static thrust; thrust lapse of a generic medium-bypass
     turbofan (density ratio^0.8 with a ram-drag dip), not manufacturer data. -->
<turbine_engine name="M45H">
  <milthrust unit="LBS"> {ENGINE['milthrust_lbf']:g} </milthrust>
  <bypassratio> {ENGINE['bypass']:g} </bypassratio>
  <tsfc> {ENGINE['tsfc']:g} </tsfc>
  <bleed> 0.03 </bleed>
  <idlen1> 30.0 </idlen1>
  <idlen2> 60.0 </idlen2>
  <maxn1> 100.0 </maxn1>
  <maxn2> 100.0 </maxn2>
  <augmented> 0 </augmented>
  <injected> 0 </injected>

  <function name="IdleThrust">
{table(lambda m, a: 0.06 * thrust_lapse(m, a) * max(0.0, 1.0 - 1.2 * m))}
  </function>

  <function name="MilThrust">
{table(thrust_lapse)}
  </function>
</turbine_engine>
"""


DIRECT_XML = """<?xml version="1.0"?>
<!-- Thrust applied directly along the engine axis (the turbine computes it). -->
<direct name="Direct">
</direct>
"""


def files() -> dict[Path, str]:
    return {OUT / "ATTAS.xml": aircraft_xml(attas()), OUT / "Engines" / "M45H.xml": engine_xml(),
            OUT / "Engines" / "direct.xml": DIRECT_XML}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", "--smoke", action="store_true", dest="check",
                    help="only compare with the committed files (the smallest case: writes nothing)")
    args = ap.parse_args(argv)
    stale = []
    for path, text in files().items():
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(path)
            continue
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)
        print(f"wrote {path.relative_to(ROOT)}")
    if stale:
        print("out of date: " + ", ".join(str(p.relative_to(ROOT)) for p in stale))
        return 1
    if args.check:
        print(f"{OUT.relative_to(ROOT)} is up to date")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
