#!/usr/bin/env python3
"""Generate the JSBSim ATTAS model (``aircraft/ATTAS/``) from the toolkit's ATTAS constants.

The committed XML under ``aircraft/ATTAS/`` is what JSBSim loads and what
``flightid.simulation.jsbsim`` reads the aircraft constants and the true derivatives from;
this script is how it was made, so that the mass, inertia, geometry and the lateral
derivative tables come from one place (``flightid.aircraft``) and the longitudinal design
tables below are written down with their reasons.

    python3 tools/make_attas_xml.py           # rewrite aircraft/ATTAS/
    python3 tools/make_attas_xml.py --check   # exit 1 if the committed files differ

Conventions written into the XML (CONVENTIONS.md):
- all aerodynamic forces in body axes (JSBSim axes X, Y, Z), so that the side force is exactly
  ``qbar S Cy`` along body y, the force an accelerometer at the CG measures;
- rolling and yawing moments ``qbar S (b/2) Cl``: the contract's half-span coefficients, so the
  moment JSBSim applies is the published one (JSBSim's own Cl would be Cl/2);
- rate regressors ``p s/V`` = ``p * aero/bi2vel`` (bi2vel = b/(2V) = s/V);
- lift and drag in stability axes written as body-axis X and Z forces, so that the
  contract's CL = CX sin(alpha) - CZ cos(alpha) and CD = -CX cos(alpha) - CZ sin(alpha) of
  the accelerometers (thrust removed) are exactly the tables' CL, CD; pitching moment
  ``qbar S cbar Cm``, its rate regressor ``q cbar/(2V)`` = ``q * aero/ci2vel``;
- ``fcs/da-rad`` = (right - left)/2, trailing edge down positive (positive rolls left);
  ``fcs/dr-rad`` trailing edge left positive (positive yaws the nose left);
  ``fcs/de-rad`` trailing edge down positive;
- aerodynamic reference point at the CG: the derivatives are about the CG.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from flightid.aircraft import ATTAS, ATTAS_GEOMETRY, ATTAS_REFERENCE_DERIVATIVES
from flightid.records import (LATERAL_COEFFICIENTS, LATERAL_PARAMETERS, LATERAL_REGRESSORS, LONGITUDINAL_MODELS,
                              LONGITUDINAL_PARAMETERS)

OUT = ROOT / "aircraft" / "ATTAS"

#: Structural frame (JSBSim: x aft, y right, z up, metres from the nose datum) position of the CG.
CG_STRUCTURAL = (10.0, 0.0, 0.0)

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

#: kg m^2 in one slug ft^2 (JSBSim's slug: 32.174049 lb of 0.45359237 kg).
KG_M2_PER_SLUG_FT2 = 32.174049 * 0.45359237 * 0.3048 ** 2



def body_to_structural(pos):
    """Body axes (m from the CG, x fwd, y right, z down) -> structural (x aft, y right, z up)."""
    x, y, z = pos
    return (CG_STRUCTURAL[0] - x, CG_STRUCTURAL[1] + y, CG_STRUCTURAL[2] - z)


def loc(name: str | None, pos, indent: str, unit: str = "M") -> str:
    attr = f' name="{name}"' if name else ""
    x, y, z = pos
    return (f'{indent}<location{attr} unit="{unit}">\n'
            f"{indent}  <x> {x:.4f} </x> <y> {y:.4f} </y> <z> {z:.4f} </z>\n"
            f"{indent}</location>\n")


def table1(var: str, rows, indent: str, fmt: str = "{:.6g}") -> str:
    lines = "\n".join(f"{indent}      {a:<10.6g} {fmt.format(b)}" for a, b in rows)
    return (f"{indent}<table>\n{indent}  <independentVar lookup=\"row\">{var}</independentVar>\n"
            f"{indent}  <tableData>\n{lines}\n{indent}  </tableData>\n{indent}</table>\n")


def derivative_functions(tables: dict, order, indent: str) -> str:
    """aero/derivatives/<name>: each derivative's table against equivalent airspeed."""
    out = []
    speeds = sorted(tables)
    for name in order:
        rows = [(kts, tables[kts][name]) for kts in speeds]
        out.append(f'{indent}<function name="aero/derivatives/{name}">\n'
                   f"{indent}  <description>{name} (contract normalisation, about the CG) against "
                   f"equivalent airspeed; constant outside {speeds[0]:g}-{speeds[-1]:g} kn</description>\n"
                   + table1("velocities/ve-kts", rows, indent + "  ")
                   + f"{indent}</function>\n")
    return "".join(out)


#: The properties the derivatives multiply, by regressor name.
REGRESSOR_PROPERTIES = {
    "beta": "aero/attas/beta-effective-rad", "p": "aero/attas/p-norm", "r": "aero/attas/r-norm",
    "da": "fcs/da-rad", "dr": "fcs/dr-rad",
    "alpha": "aero/alpha-rad", "alpha2": "aero/attas/alpha-squared", "q": "aero/attas/q-norm", "de": "fcs/de-rad",
}


def coefficient_sum(coef: str, regressors, indent: str, increment: str = "") -> str:
    """aero/attas/<coef> = C_0 + sum of C_x times the property of x (+ a nonlinear increment)."""
    parts = [f"{indent}    <property>aero/derivatives/{coef}_0</property>\n"]
    for x in regressors:
        parts.append(f"{indent}    <product> <property>aero/derivatives/{coef}_{x}</property> "
                     f"<property>{REGRESSOR_PROPERTIES[x]}</property> </product>\n")
    return (f'{indent}<function name="aero/attas/{coef}">\n'
            f"{indent}  <description>{coef}, contract normalisation (CONVENTIONS.md)</description>\n"
            f"{indent}  <sum>\n" + "".join(parts) + increment + f"{indent}  </sum>\n{indent}</function>\n")


def fcs_channel(name: str, norm_prop: list[str], norm_sign: float, rad_cmd: str, out: str) -> str:
    s = SURFACES[name]
    lo, hi = np.radians(s["min"]), np.radians(s["max"])
    full = max(abs(lo), abs(hi))
    inputs = "".join(f"      <input>{p}</input>\n" for p in norm_prop)
    return f"""  <channel name="{name}">
    <summer name="fcs/{name}-norm-sum">
{inputs}      <clipto> <min> -1 </min> <max> 1 </max> </clipto>
    </summer>
    <pure_gain name="fcs/{name}-norm-rad">
      <input>fcs/{name}-norm-sum</input>
      <gain> {norm_sign * full:.6f} </gain>
    </pure_gain>
    <!-- the trim and pilot commands (JSBSim's normalised ones) in radians, plus the manoeuvre's -->
    <summer name="fcs/{name}-cmd-total-rad">
      <input>fcs/{name}-cmd-rad</input>
      <input>fcs/{name}-norm-rad</input>
    </summer>
    <actuator name="fcs/{name}-actuator">
      <input>fcs/{name}-cmd-total-rad</input>
      <lag> {s['lag']:g} </lag>
      <rate_limit> {np.radians(s['rate']):.6f} </rate_limit>
      <clipto> <min> {lo:.6f} </min> <max> {hi:.6f} </max> </clipto>
      <output>{out}</output>
    </actuator>
  </channel>
"""


def aircraft_xml() -> str:
    ac, geo = ATTAS, ATTAS_GEOMETRY
    cg = CG_STRUCTURAL
    accel = body_to_structural(geo["accel_position"])
    flow = body_to_structural(geo["flow_position"])
    engines = [body_to_structural(geo["engine_position"]),
               body_to_structural((geo["engine_position"][0], -geo["engine_position"][1], geo["engine_position"][2]))]
    engines.sort(key=lambda p: p[1])  # left engine first
    empty_kg = ac.mass - sum(FUEL_KG)
    stall = "      <property>aero/attas/CL-stall</property>\n"
    stall_rows = [(np.radians(a), c) for a, c in CL_STALL_DEG]
    beta_rows = [(np.radians(a), np.radians(b)) for a, b in BETA_EFFECTIVE_DEG]

    accel_sensors = "".join(f"""    <accelerometer name="sensors/accel-{ax.lower()}">
{loc(None, accel, '      ')}      <axis> {ax} </axis>
      <output>sensors/accelerometer-{ax.lower()}</output>
    </accelerometer>
""" for ax in ("X", "Y", "Z"))

    gear = ""
    # gear: only for completeness (flights start airborne, gear up); about 0.1 m static compression
    for name, pos, k in (("NOSE", (2.5, 0.0, -2.4), 200000.0), ("LEFT_MAIN", (10.6, -2.3, -2.6), 800000.0),
                         ("RIGHT_MAIN", (10.6, 2.3, -2.6), 800000.0)):
        gear += f"""  <contact type="BOGEY" name="{name}">
{loc(None, pos, '    ')}    <static_friction> 0.8 </static_friction>
    <dynamic_friction> 0.5 </dynamic_friction>
    <rolling_friction> 0.02 </rolling_friction>
    <spring_coeff unit="N/M"> {k:.0f} </spring_coeff>
    <damping_coeff unit="N/M/SEC"> {k / 5:.0f} </damping_coeff>
    <max_steer unit="DEG"> {60 if name == 'NOSE' else 0} </max_steer>
    <brake_group> {'NONE' if name == 'NOSE' else name.split('_')[0]} </brake_group>
    <retractable> 1 </retractable>
  </contact>
"""

    prop = ""
    for n, pos in enumerate(engines):
        prop += f"""  <engine file="M45H">
    <feed> {n} </feed>
    <thruster file="direct">
{loc(None, pos, '      ')}      <orient unit="DEG"> <roll> 0 </roll> <pitch> {ENGINE['inclination_deg']:g} </pitch> <yaw> 0 </yaw> </orient>
    </thruster>
  </engine>
"""
    for n, fuel in enumerate(FUEL_KG):
        prop += f"""  <tank type="FUEL" number="{n}">
{loc(None, cg, '    ')}    <capacity unit="KG"> {fuel * 1.5:.1f} </capacity>
    <contents unit="KG"> {fuel:.1f} </contents>
  </tank>
"""

    return f"""<?xml version="1.0"?>
<!-- Generated by tools/make_attas_xml.py from flightid/aircraft.py; edit that script, not this file. -->
<fdm_config name="ATTAS" version="2.0" release="BETA">

 <fileheader>
  <author> flightid </author>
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
  <note> Sensors (from the CG, body axes): accelerometer {tuple(geo['accel_position'])} m
   (the accelerometers below), nose-boom flow sensors {tuple(geo['flow_position'])} m
   (structural {tuple(round(v, 4) for v in flow)} m). </note>
 </fileheader>

 <metrics>
  <wingarea unit="M2"> {ac.S:.4f} </wingarea>
  <wingspan unit="M"> {2 * ac.s:.4f} </wingspan>
  <chord unit="M"> {ac.cbar:.4f} </chord>
  <htailarea unit="M2"> 16.5 </htailarea>
  <htailarm unit="M"> 10.5 </htailarm>
  <vtailarea unit="M2"> 12.0 </vtailarea>
  <vtailarm unit="M"> 9.6 </vtailarm>
{loc('AERORP', cg, '  ')}{loc('EYEPOINT', (2.2, -0.5, 1.0), '  ')}{loc('VRP', (0.0, 0.0, 0.0), '  ')} </metrics>

 <mass_balance negated_crossproduct_inertia="false">
  <!-- Ixz is the product of inertia integral(x z dm) in body axes (CONVENTIONS.md), positive
       for the ATTAS; JSBSim's structural frame flips x and z, which leaves the xz product unchanged. -->
  <!-- in SLUG*FT2 converted exactly (JSBSim's own KG*M2 factor is off by 1e-4):
       Ix {ac.Ix:g}, Iy {ac.Iy:g}, Iz {ac.Iz:g}, Ixz {ac.Ixz:g} kg m^2 -->
  <ixx unit="SLUG*FT2"> {ac.Ix / KG_M2_PER_SLUG_FT2:.6f} </ixx>
  <iyy unit="SLUG*FT2"> {ac.Iy / KG_M2_PER_SLUG_FT2:.6f} </iyy>
  <izz unit="SLUG*FT2"> {ac.Iz / KG_M2_PER_SLUG_FT2:.6f} </izz>
  <ixy unit="SLUG*FT2"> 0.0 </ixy>
  <ixz unit="SLUG*FT2"> {ac.Ixz / KG_M2_PER_SLUG_FT2:.6f} </ixz>
  <iyz unit="SLUG*FT2"> 0.0 </iyz>
  <emptywt unit="KG"> {empty_kg:.1f} </emptywt>
{loc('CG', cg, '  ')} </mass_balance>

 <ground_reactions>
{gear} </ground_reactions>

 <propulsion>
{prop} </propulsion>

 <system name="sensors">
  <channel name="accelerometers">
{accel_sensors}  </channel>
 </system>

 <flight_control name="ATTAS FCS">
  <property value="1.0">fcs/flap-cmd-deg</property>
  <property value="0.0">fcs/elevator-cmd-rad</property>
  <property value="0.0">fcs/aileron-cmd-rad</property>
  <property value="0.0">fcs/rudder-cmd-rad</property>
  <!-- fcs/*-cmd-rad: the manoeuvre's deflections in radians about the trim setting (flightid
       conventions); fcs/*-cmd-norm and fcs/pitch-trim-cmd-norm: JSBSim's normalised pilot and
       trim commands (JSBSim's conventions: positive aileron rolls right, positive rudder yaws right). -->
{fcs_channel('elevator', ['fcs/elevator-cmd-norm', 'fcs/pitch-trim-cmd-norm'], 1.0, 'fcs/elevator-cmd-rad', 'fcs/de-rad')}{fcs_channel('aileron', ['fcs/aileron-cmd-norm', 'fcs/roll-trim-cmd-norm'], -1.0, 'fcs/aileron-cmd-rad', 'fcs/da-rad')}{fcs_channel('rudder', ['fcs/rudder-cmd-norm', 'fcs/yaw-trim-cmd-norm'], -1.0, 'fcs/rudder-cmd-rad', 'fcs/dr-rad')}  <channel name="surfaces">
    <!-- JSBSim's standard surface properties, for output and visuals: TE down positive ailerons -->
    <pure_gain name="fcs/right-aileron-gain">
      <input>fcs/da-rad</input> <gain> 1.0 </gain> <output>fcs/right-aileron-pos-rad</output>
    </pure_gain>
    <pure_gain name="fcs/left-aileron-gain">
      <input>fcs/da-rad</input> <gain> -1.0 </gain> <output>fcs/left-aileron-pos-rad</output>
    </pure_gain>
    <pure_gain name="fcs/rudder-gain">
      <input>fcs/dr-rad</input> <gain> 1.0 </gain> <output>fcs/rudder-pos-rad</output>
    </pure_gain>
    <pure_gain name="fcs/elevator-gain">
      <input>fcs/de-rad</input> <gain> 1.0 </gain> <output>fcs/elevator-pos-rad</output>
    </pure_gain>
    <pure_gain name="fcs/flap-gain">
      <input>fcs/flap-cmd-deg</input> <gain> 1.0 </gain>
      <clipto> <min> 0 </min> <max> 35 </max> </clipto>
      <output>fcs/flap-pos-deg</output>
    </pure_gain>
  </channel>
 </flight_control>

 <aerodynamics>
  <alphalimits unit="DEG"> <min> -10 </min> <max> 16 </max> </alphalimits>

  <!-- ===== lateral-directional: derivative tables (the truth) ===== -->
{derivative_functions(ATTAS_REFERENCE_DERIVATIVES, LATERAL_PARAMETERS, '  ')}
  <function name="aero/attas/beta-effective-rad">
    <description>sideslip the beta terms see: beta within +/-5 deg, less beyond</description>
{table1('aero/beta-rad', beta_rows, '    ')}  </function>
  <function name="aero/attas/p-norm">
    <description>p s/V (bi2vel = b/(2V) = s/V)</description>
    <product> <property>velocities/p-aero-rad_sec</property> <property>aero/bi2vel</property> </product>
  </function>
  <function name="aero/attas/r-norm">
    <description>r s/V</description>
    <product> <property>velocities/r-aero-rad_sec</property> <property>aero/bi2vel</property> </product>
  </function>
{''.join(coefficient_sum(c, LATERAL_REGRESSORS, '  ') for c in LATERAL_COEFFICIENTS)}
  <!-- ===== longitudinal: derivative tables (the truth; design values) ===== -->
{derivative_functions(LONGITUDINAL_DERIVATIVES, LONGITUDINAL_PARAMETERS, '  ')}
  <function name="aero/attas/q-norm">
    <description>q cbar/(2V) (ci2vel = cbar/(2V))</description>
    <product> <property>velocities/q-aero-rad_sec</property> <property>aero/ci2vel</property> </product>
  </function>
  <function name="aero/attas/alpha-squared">
    <description>alpha^2 (rad^2)</description>
    <product> <property>aero/alpha-rad</property> <property>aero/alpha-rad</property> </product>
  </function>
  <function name="aero/attas/CL-stall">
    <description>lift lost in the stall: 0 from -10 to 12 deg angle of attack</description>
{table1('aero/alpha-rad', stall_rows, '    ')}  </function>
{''.join(coefficient_sum(c, xs, '  ', stall if c == 'CL' else '') for c, xs in LONGITUDINAL_MODELS.items())}
  <!-- ===== forces (body axes) and moments (about the aerodynamic reference point = CG) ===== -->
  <axis name="X">
    <function name="aero/force/X-lbs">
      <description>X = qbar S (CL sin(alpha) - CD cos(alpha)): the stability-axis CL, CD of the
       contract give back exactly CL = CX sin(alpha) - CZ cos(alpha), CD = -CX cos(alpha) - CZ sin(alpha)</description>
      <product>
        <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
        <difference>
          <product> <property>aero/attas/CL</property> <sin> <property>aero/alpha-rad</property> </sin> </product>
          <product> <property>aero/attas/CD</property> <cos> <property>aero/alpha-rad</property> </cos> </product>
        </difference>
      </product>
    </function>
  </axis>
  <axis name="Y">
    <function name="aero/force/Y-lbs">
      <description>Y = qbar S Cy (body axes, positive right)</description>
      <product> <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>aero/attas/Cy</property> </product>
    </function>
  </axis>
  <axis name="Z">
    <function name="aero/force/Z-lbs">
      <description>Z = -qbar S (CL cos(alpha) + CD sin(alpha))</description>
      <product>
        <value> -1 </value>
        <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
        <sum>
          <product> <property>aero/attas/CL</property> <cos> <property>aero/alpha-rad</property> </cos> </product>
          <product> <property>aero/attas/CD</property> <sin> <property>aero/alpha-rad</property> </sin> </product>
        </sum>
      </product>
    </function>
  </axis>
  <axis name="ROLL">
    <function name="aero/moment/L-lbsft">
      <description>L = qbar S (b/2) Cl: the contract's half-span Cl</description>
      <product>
        <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
        <value> 0.5 </value> <property>aero/attas/Cl</property>
      </product>
    </function>
  </axis>
  <axis name="PITCH">
    <function name="aero/moment/M-lbsft">
      <description>M = qbar S cbar Cm</description>
      <product>
        <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/cbarw-ft</property>
        <property>aero/attas/Cm</property>
      </product>
    </function>
  </axis>
  <axis name="YAW">
    <function name="aero/moment/N-lbsft">
      <description>N = qbar S (b/2) Cn: the contract's half-span Cn</description>
      <product>
        <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/bw-ft</property>
        <value> 0.5 </value> <property>aero/attas/Cn</property>
      </product>
    </function>
  </axis>
 </aerodynamics>

</fdm_config>
"""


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
    return {OUT / "ATTAS.xml": aircraft_xml(), OUT / "Engines" / "M45H.xml": engine_xml(),
            OUT / "Engines" / "direct.xml": DIRECT_XML}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="only compare with the committed files")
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
