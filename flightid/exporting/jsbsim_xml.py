"""The text of a JSBSim aircraft in flightid's conventions: the one writer behind the
package's ATTAS (``tools/make_attas_xml.py``) and every model ``flightid export`` writes.

:class:`AircraftXML` holds what an aircraft file says (name, constants, derivative tables
against one schedule, surfaces, engines, sensors, header); :func:`aircraft_xml` writes it.
The conventions written into every file (CONVENTIONS.md):

- all aerodynamic forces in body axes (JSBSim axes X, Y, Z), so that the side force is
  exactly ``qbar S Cy`` along body y, the force an accelerometer at the CG measures;
- rolling and yawing moments ``qbar S (b/2) Cl``: the contract's half-span coefficients, so
  the moment JSBSim applies is the contract's (JSBSim's own Cl would be Cl/2);
- rate regressors ``p s/V`` = ``p * aero/bi2vel`` (bi2vel = b/(2V) = s/V);
- lift and drag in stability axes written as body-axis X and Z forces, so that the
  contract's CL = CX sin(alpha) - CZ cos(alpha) and CD = -CX cos(alpha) - CZ sin(alpha) of
  the accelerometers (thrust removed) are exactly the tables' CL, CD; pitching moment
  ``qbar S cbar Cm``, its rate regressor ``q cbar/(2V)`` = ``q * aero/ci2vel``;
- ``fcs/da-rad`` = (right - left)/2, trailing edge down positive (positive rolls left);
  ``fcs/dr-rad`` trailing edge left positive (positive yaws the nose left);
  ``fcs/de-rad`` trailing edge down positive; the manoeuvre's deflections arrive in radians
  about the trim as ``fcs/*-cmd-rad`` (the JSBSim driver's interface);
- the aerodynamic reference point (AERORP) is the moment reference of the derivatives.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from ..aircraft import AircraftConstants
from ..records import LATERAL_COEFFICIENTS, LATERAL_REGRESSORS, LONGITUDINAL_MODELS
from ..simulation.jsbsim_model import STABILISER_PROPERTY
from .jsbsim_stall import separated_terms, stall_functions, stall_system

#: Structural frame (JSBSim: x aft, y right, z up, metres from the nose datum) position of the CG.
CG_STRUCTURAL = (10.0, 0.0, 0.0)

#: kg m^2 in one slug ft^2 (JSBSim's slug: 32.174049 lb of 0.45359237 kg).
KG_M2_PER_SLUG_FT2 = 32.174049 * 0.45359237 * 0.3048 ** 2

#: The schedule of the ATTAS tables: (JSBSim property, what it is, its unit).
EAS_SCHEDULE = ("velocities/ve-kts", "equivalent airspeed", "kn")
MACH_SCHEDULE = ("velocities/mach", "Mach number", "")
#: The column of a 2-D schedule (rows: equivalent airspeed).
ALTITUDE_SCHEDULE = ("position/h-sl-ft", "altitude", "ft")

#: Gear: only for completeness (flights start airborne, gear up); about 0.1 m static compression.
GEAR = (("NOSE", (2.5, 0.0, -2.4), 200000.0), ("LEFT_MAIN", (10.6, -2.3, -2.6), 800000.0),
        ("RIGHT_MAIN", (10.6, 2.3, -2.6), 800000.0))


@dataclass
class AircraftXML:
    """What one aircraft file says. ``lateral`` and ``longitudinal``: {breakpoint of the
    schedule: {parameter: value}} (one breakpoint: constant values); ``surfaces``: {"elevator",
    "aileron", "rudder": {"min", "max" (deg)[, "lag" (1/s), "rate" (deg/s)]}} (no lag: the
    surface follows its command); ``engine_positions`` body axes, m from the CG;
    ``beta_effective_deg`` / ``cl_stall_deg``: the ATTAS's nonlinear pieces (None: linear);
    ``kirchhoff``: the parameters of a switched Kirchhoff stall (:mod:`.jsbsim_stall`; with
    ``cl_stall_deg``), None: none;
    ``notes``: text added to a derivative's description (its source, its std);
    ``value_format``: how the derivatives' values are written; ``terms``: a model file's terms
    beyond the linear ones, {coefficient: ((parameter, factors), ...)} with factors
    ((variable, power, power of its absolute value), ...) as :class:`flightid.models.terms.Term`
    has them, each parameter's values in ``lateral`` / ``longitudinal`` like a derivative's;
    ``column_schedule``: the second variable of 2-D tables (``lateral`` / ``longitudinal`` then
    keyed by (row, column) breakpoints of a full grid)."""

    name: str
    constants: AircraftConstants
    lateral: dict
    longitudinal: dict
    fileheader: str
    generated_by: str
    surfaces: dict
    engine_positions: list
    engine_file: str = "M45H"
    engine_inclination_deg: float = 0.0
    fuel_kg: tuple = (1500.0, 1500.0)
    accel_position: tuple = (0.0, 0.0, 0.0)
    schedule: tuple = EAS_SCHEDULE
    prefix: str = "aero/attas"
    longitudinal_models: dict = field(default_factory=lambda: dict(LONGITUDINAL_MODELS))
    beta_effective_deg: list | None = None
    cl_stall_deg: list | None = None
    kirchhoff: dict | None = None
    tail_metrics: str = ""
    titles: tuple = ("lateral-directional: derivative tables", "longitudinal: derivative tables")
    about: str = "about the CG"
    notes: dict = field(default_factory=dict)
    flap_deg: float = 1.0
    value_format: str = "{:.6g}"
    terms: dict = field(default_factory=dict)
    column_schedule: tuple | None = None


def body_to_structural(pos, cg=CG_STRUCTURAL) -> tuple:
    """Body axes (m from the CG, x fwd, y right, z down) -> structural (x aft, y right, z up)."""
    x, y, z = pos
    return (cg[0] - x, cg[1] + y, cg[2] - z)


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


def table2(row_var: str, column_var: str, values: dict, indent: str, fmt: str = "{:.6g}") -> str:
    """A 2-D table of ``values`` {(row, column): value} over a full grid of breakpoints."""
    rows, cols = sorted({r for r, _ in values}), sorted({c for _, c in values})
    lines = [f"{indent}      {'':<10} " + " ".join(f"{c:<18.6g}" for c in cols)]
    lines += [f"{indent}      {r:<10.6g} " + " ".join(f"{fmt.format(values[(r, c)]):<18}" for c in cols) for r in rows]
    body = "\n".join(lines)
    return (f"{indent}<table>\n{indent}  <independentVar lookup=\"row\">{row_var}</independentVar>\n"
            f"{indent}  <independentVar lookup=\"column\">{column_var}</independentVar>\n"
            f"{indent}  <tableData>\n{body}\n{indent}  </tableData>\n{indent}</table>\n")


def term_property(name: str) -> str:
    """A parameter's name as a JSBSim property name (letters, digits, '_'): the contract's names
    as they are, a term's spelled out: ``Cn_beta*abs(beta)`` -> ``Cn_beta_x_abs_beta``,
    ``Cn_beta**3`` -> ``Cn_beta_pow3``, ``Cy_abs(beta)**2`` -> ``Cy_abs_beta_pow2``."""
    return re.sub(r"abs\((\w+)\)", r"abs_\1", name).replace("**", "_pow").replace("*", "_x_")


def derivative_functions(tables: dict, order, indent: str, schedule=EAS_SCHEDULE, about: str = "about the CG",
                         notes: dict | None = None, fmt: str = "{:.6g}", column=None) -> str:
    """aero/derivatives/<name>: each derivative's table against the schedule (one breakpoint:
    its value; ``column``: 2-D tables against the schedule and it), values written with
    ``fmt``; ``notes`` adds text to a derivative's description."""
    out = []
    points = sorted(tables)
    var, what, unit = schedule
    for name in order:
        note = (notes or {}).get(name, "")
        if column is not None:
            body = table2(var, column[0], {x: tables[x][name] for x in points}, indent + "  ", fmt)
            desc = (f"{name} (contract normalisation, {about}) against {what} (rows) and {column[1]} (columns); "
                    "constant outside the grid")
        elif len(points) == 1:
            body = f"{indent}  <value> {fmt.format(tables[points[0]][name])} </value>\n"
            desc = f"{name} (contract normalisation, {about}), one flight condition"
        else:
            body = table1(var, [(x, tables[x][name]) for x in points], indent + "  ", fmt)
            desc = (f"{name} (contract normalisation, {about}) against {what}; constant outside "
                    f"{points[0]:g}-{points[-1]:g}{unit and ' ' + unit}")
        out.append(f'{indent}<function name="aero/derivatives/{term_property(name)}">\n'
                   f"{indent}  <description>{desc}{note}</description>\n" + body + f"{indent}</function>\n")
    return "".join(out)


def regressor_properties(a: AircraftXML) -> dict:
    """The properties the derivatives multiply, by regressor name (and the model-file terms'
    Mach number, JSBSim's own ``velocities/mach``)."""
    p = a.prefix
    return {"beta": f"{p}/beta-effective-rad" if a.beta_effective_deg else "aero/beta-rad",
            "p": f"{p}/p-norm", "r": f"{p}/r-norm", "da": "fcs/da-rad", "dr": "fcs/dr-rad",
            "alpha": "aero/alpha-rad", "alpha2": f"{p}/alpha-squared", "q": f"{p}/q-norm", "de": "fcs/de-rad",
            "alphadot": f"{p}/alphadot-norm", "mach": "velocities/mach", "ih": STABILISER_PROPERTY}


def uses_stabiliser(a: AircraftXML) -> bool:
    """Whether a term of the aircraft reads the stabiliser ih (CL_ih, Cm_ih)."""
    return any(v == "ih" for ts in a.terms.values() for _, factors in ts for v, *_ in factors)


def _factor(prop: str, power: int, abs_power: int) -> str:
    """One factor of a term: ``prop`` to ``power`` times its absolute value to ``abs_power``."""
    base, out = f"<property>{prop}</property>", []
    for p, x in ((power, base), (abs_power, f"<abs> {base} </abs>")):
        if p:
            out.append(x if p == 1 else f"<pow> {x} <value> {p} </value> </pow>")
    return " ".join(out)


def coefficient_sum(a: AircraftXML, coef: str, regressors, indent: str, increment: str = "") -> str:
    """<prefix>/<coef> = C_0 + sum of C_x times the property of x, + each model-file term's
    parameter times its product of powers and absolute values (+ a nonlinear increment)."""
    props = regressor_properties(a)
    parts = [f"{indent}    <property>aero/derivatives/{coef}_0</property>\n"]
    for x in regressors:
        parts.append(f"{indent}    <product> <property>aero/derivatives/{coef}_{x}</property> "
                     f"<property>{props[x]}</property> </product>\n")
    for name, factors in a.terms.get(coef, ()):
        parts.append(f"{indent}    <product> <property>aero/derivatives/{term_property(name)}</property> "
                     + " ".join(_factor(props[v], e, k) for v, e, k in factors) + " </product>\n")
    return (f'{indent}<function name="{a.prefix}/{coef}">\n'
            f"{indent}  <description>{coef}, contract normalisation (CONVENTIONS.md)</description>\n"
            f"{indent}  <sum>\n" + "".join(parts) + increment + f"{indent}  </sum>\n{indent}</function>\n")


def fcs_channel(name: str, surface: dict, norm_prop: list[str], norm_sign: float, out: str) -> str:
    """One surface: JSBSim's normalised trim and pilot commands in radians plus the driver's
    ``fcs/<name>-cmd-rad``, through the actuator (a lag and a rate limit where ``surface``
    gives them, else the command itself), clipped to the deflection limits."""
    lo, hi = np.radians(surface["min"]), np.radians(surface["max"])
    full = max(abs(lo), abs(hi))
    inputs = "".join(f"      <input>{p}</input>\n" for p in norm_prop)
    dynamics = ""
    if surface.get("lag") is not None:
        dynamics += f"      <lag> {surface['lag']:g} </lag>\n"
    if surface.get("rate") is not None:
        dynamics += f"      <rate_limit> {np.radians(surface['rate']):.6f} </rate_limit>\n"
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
{dynamics}      <clipto> <min> {lo:.6f} </min> <max> {hi:.6f} </max> </clipto>
      <output>{out}</output>
    </actuator>
  </channel>
"""


def aircraft_xml(a: AircraftXML) -> str:
    """The aircraft file's text."""
    return (f"""<?xml version="1.0"?>
<!-- {a.generated_by} -->
<fdm_config name="{a.name}" version="2.0" release="BETA">

 <fileheader>
{a.fileheader} </fileheader>

""" + _metrics(a) + _mass_balance(a) + " <ground_reactions>\n" + _gear() + " </ground_reactions>\n\n"
            + " <propulsion>\n" + _propulsion(a) + " </propulsion>\n\n" + _sensors(a) + _flight_control(a)
            + _aerodynamics(a) + "\n</fdm_config>\n")


def _metrics(a: AircraftXML) -> str:
    ac = a.constants
    aero_rp = body_to_structural(ac.moment_reference)
    return f""" <metrics>
  <wingarea unit="M2"> {ac.S:.4f} </wingarea>
  <wingspan unit="M"> {2 * ac.s:.4f} </wingspan>
  <chord unit="M"> {ac.cbar:.4f} </chord>
{a.tail_metrics}{loc('AERORP', aero_rp, '  ')}{loc('EYEPOINT', (2.2, -0.5, 1.0), '  ')}{loc('VRP', (0.0, 0.0, 0.0), '  ')} </metrics>

"""


def _mass_balance(a: AircraftXML) -> str:
    ac = a.constants
    empty_kg = ac.mass - sum(a.fuel_kg)
    return f""" <mass_balance negated_crossproduct_inertia="false">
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
{loc('CG', CG_STRUCTURAL, '  ')} </mass_balance>

"""


def _gear() -> str:
    gear = ""
    for name, pos, k in GEAR:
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
    return gear


def _propulsion(a: AircraftXML) -> str:
    """The engines (left first) on the direct thruster, and the fuel tanks at the CG (so that
    the inertia is the file's; the driver freezes the fuel burn)."""
    engines = sorted((body_to_structural(p) for p in a.engine_positions), key=lambda p: p[1])
    prop = ""
    for n, pos in enumerate(engines):
        prop += f"""  <engine file="{a.engine_file}">
    <feed> {n % len(a.fuel_kg)} </feed>
    <thruster file="direct">
{loc(None, pos, '      ')}      <orient unit="DEG"> <roll> 0 </roll> <pitch> {a.engine_inclination_deg:g} </pitch> <yaw> 0 </yaw> </orient>
    </thruster>
  </engine>
"""
    for n, fuel in enumerate(a.fuel_kg):
        prop += f"""  <tank type="FUEL" number="{n}">
{loc(None, CG_STRUCTURAL, '    ')}    <capacity unit="KG"> {fuel * 1.5:.1f} </capacity>
    <contents unit="KG"> {fuel:.1f} </contents>
  </tank>
"""
    return prop


def _sensors(a: AircraftXML) -> str:
    accel = body_to_structural(a.accel_position)
    accel_sensors = "".join(f"""    <accelerometer name="sensors/accel-{ax.lower()}">
{loc(None, accel, '      ')}      <axis> {ax} </axis>
      <output>sensors/accelerometer-{ax.lower()}</output>
    </accelerometer>
""" for ax in ("X", "Y", "Z"))
    stall = stall_system(a.prefix, a.kirchhoff) if a.kirchhoff else ""
    return stall + f""" <system name="sensors">
  <channel name="accelerometers">
{accel_sensors}  </channel>
 </system>

"""


def _flight_control(a: AircraftXML) -> str:
    sf = a.surfaces
    channels = (fcs_channel("elevator", sf["elevator"], ["fcs/elevator-cmd-norm", "fcs/pitch-trim-cmd-norm"], 1.0,
                            "fcs/de-rad")
                + fcs_channel("aileron", sf["aileron"], ["fcs/aileron-cmd-norm", "fcs/roll-trim-cmd-norm"], -1.0,
                              "fcs/da-rad")
                + fcs_channel("rudder", sf["rudder"], ["fcs/rudder-cmd-norm", "fcs/yaw-trim-cmd-norm"], -1.0,
                              "fcs/dr-rad"))
    return f""" <flight_control name="{a.name} FCS">
  <property value="{a.flap_deg:.1f}">fcs/flap-cmd-deg</property>
  <property value="0.0">fcs/elevator-cmd-rad</property>
  <property value="0.0">fcs/aileron-cmd-rad</property>
  <property value="0.0">fcs/rudder-cmd-rad</property>
{_stabiliser_property(a)}  <!-- fcs/*-cmd-rad: the manoeuvre's deflections in radians about the trim setting (flightid
       conventions); fcs/*-cmd-norm and fcs/pitch-trim-cmd-norm: JSBSim's normalised pilot and
       trim commands (JSBSim's conventions: positive aileron rolls right, positive rudder yaws right). -->
{channels}  <channel name="surfaces">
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

"""


def _stabiliser_property(a: AircraftXML) -> str:
    """The stabiliser's property where a term reads it (0 as loaded: the driver sets it), else nothing."""
    if not uses_stabiliser(a):
        return ""
    return (f'  <property value="0.0">{STABILISER_PROPERTY}</property>\n'
            "  <!-- the stabiliser angle ih (rad, trailing edge down positive as de, the record's whole value,\n"
            "       not about its trim): CL_ih ih and Cm_ih ih read it; 0 as loaded -->\n")


def _normalised_rates(a: AircraftXML) -> tuple[str, str]:
    """(the lateral regressor functions: effective sideslip, p s/V, r s/V; the longitudinal
    ones: q cbar/(2V), alpha^2, alphadot cbar/(2V) where a model uses it, the stall increment)."""
    p = a.prefix
    lateral = ""
    if a.beta_effective_deg:
        rows = [(np.radians(x), np.radians(y)) for x, y in a.beta_effective_deg]
        lateral += (f'  <function name="{p}/beta-effective-rad">\n'
                    "    <description>sideslip the beta terms see: beta within +/-5 deg, less beyond</description>\n"
                    + table1("aero/beta-rad", rows, "    ") + "  </function>\n")
    lateral += f"""  <function name="{p}/p-norm">
    <description>p s/V (bi2vel = b/(2V) = s/V)</description>
    <product> <property>velocities/p-aero-rad_sec</property> <property>aero/bi2vel</property> </product>
  </function>
  <function name="{p}/r-norm">
    <description>r s/V</description>
    <product> <property>velocities/r-aero-rad_sec</property> <property>aero/bi2vel</property> </product>
  </function>
"""
    longitudinal = f"""  <function name="{p}/q-norm">
    <description>q cbar/(2V) (ci2vel = cbar/(2V))</description>
    <product> <property>velocities/q-aero-rad_sec</property> <property>aero/ci2vel</property> </product>
  </function>
  <function name="{p}/alpha-squared">
    <description>alpha^2 (rad^2)</description>
    <product> <property>aero/alpha-rad</property> <property>aero/alpha-rad</property> </product>
  </function>
"""
    if any("alphadot" in xs for xs in a.longitudinal_models.values()):
        longitudinal += f"""  <function name="{p}/alphadot-norm">
    <description>alphadot cbar/(2V)</description>
    <product> <property>aero/alphadot-rad_sec</property> <property>aero/ci2vel</property> </product>
  </function>
"""
    if a.cl_stall_deg:
        rows = [(np.radians(x), c) for x, c in a.cl_stall_deg]
        longitudinal += (f'  <function name="{p}/CL-stall">\n'
                         "    <description>lift lost in the stall: 0 from -10 to 12 deg angle of attack</description>\n"
                         + table1("aero/alpha-rad", rows, "    ") + "  </function>\n")
    if a.kirchhoff:
        longitudinal += stall_functions(p, a.kirchhoff, table=bool(a.cl_stall_deg))
    return lateral, longitudinal


def _aerodynamics(a: AircraftXML) -> str:
    lateral_rates, longitudinal_rates = _normalised_rates(a)
    terms = (lambda coefs: [n for c in coefs for n, _ in a.terms.get(c, ())])
    lateral_order = [f"{c}_{x}" for c in LATERAL_COEFFICIENTS for x in ("0",) + LATERAL_REGRESSORS]
    lateral_order += terms(LATERAL_COEFFICIENTS)
    longitudinal_order = [f"{c}_{x}" for c, xs in a.longitudinal_models.items() for x in ("0",) + tuple(xs)]
    longitudinal_order += terms(a.longitudinal_models)
    increments = {"CL": f"      <property>{a.prefix}/CL-stall</property>\n"} if a.cl_stall_deg else {}
    if a.kirchhoff:
        increments = separated_terms(a.prefix, a.kirchhoff)
    functions = (lambda tables, order: derivative_functions(tables, order, "  ", a.schedule, a.about, a.notes,
                                                            a.value_format, a.column_schedule))
    return (f""" <aerodynamics>
  <alphalimits unit="DEG"> <min> -10 </min> <max> 16 </max> </alphalimits>

  <!-- ===== {a.titles[0]} ===== -->
{functions(a.lateral, lateral_order)}
""" + lateral_rates + "".join(coefficient_sum(a, c, LATERAL_REGRESSORS, "  ") for c in LATERAL_COEFFICIENTS)
            + f"""
  <!-- ===== {a.titles[1]} ===== -->
{functions(a.longitudinal, longitudinal_order)}
""" + longitudinal_rates
            + "".join(coefficient_sum(a, c, xs, "  ", increments.get(c, "")) for c, xs in a.longitudinal_models.items())
            + _forces(a.prefix) + _moments(a.prefix) + " </aerodynamics>\n")


def _forces(p: str) -> str:
    """Forces in body axes: the side force, and lift and drag written as X and Z."""
    return f"""
  <!-- ===== forces (body axes) and moments (about the aerodynamic reference point = CG) ===== -->
  <axis name="X">
    <function name="aero/force/X-lbs">
      <description>X = qbar S (CL sin(alpha) - CD cos(alpha)): the stability-axis CL, CD of the
       contract give back exactly CL = CX sin(alpha) - CZ cos(alpha), CD = -CX cos(alpha) - CZ sin(alpha)</description>
      <product>
        <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
        <difference>
          <product> <property>{p}/CL</property> <sin> <property>aero/alpha-rad</property> </sin> </product>
          <product> <property>{p}/CD</property> <cos> <property>aero/alpha-rad</property> </cos> </product>
        </difference>
      </product>
    </function>
  </axis>
  <axis name="Y">
    <function name="aero/force/Y-lbs">
      <description>Y = qbar S Cy (body axes, positive right)</description>
      <product> <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>{p}/Cy</property> </product>
    </function>
  </axis>
  <axis name="Z">
    <function name="aero/force/Z-lbs">
      <description>Z = -qbar S (CL cos(alpha) + CD sin(alpha))</description>
      <product>
        <value> -1 </value>
        <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property>
        <sum>
          <product> <property>{p}/CL</property> <cos> <property>aero/alpha-rad</property> </cos> </product>
          <product> <property>{p}/CD</property> <sin> <property>aero/alpha-rad</property> </sin> </product>
        </sum>
      </product>
    </function>
  </axis>
"""


#: The moments: JSBSim axis, moment, description, reference length, factor, coefficient.
MOMENTS = (("ROLL", "L", "L = qbar S (b/2) Cl: the contract's half-span Cl", "bw-ft", "<value> 0.5 </value> ", "Cl"),
           ("PITCH", "M", "M = qbar S cbar Cm", "cbarw-ft", "", "Cm"),
           ("YAW", "N", "N = qbar S (b/2) Cn: the contract's half-span Cn", "bw-ft", "<value> 0.5 </value> ", "Cn"))


def _moments(p: str) -> str:
    """Moments about the aerodynamic reference point, the lateral ones on the half span."""
    return "".join(f"""  <axis name="{axis}">
    <function name="aero/moment/{m}-lbsft">
      <description>{desc}</description>
      <product>
        <property>aero/qbar-psf</property> <property>metrics/Sw-sqft</property> <property>metrics/{length}</property>
        {factor}<property>{p}/{coef}</property>
      </product>
    </function>
  </axis>
""" for axis, m, desc, length, factor, coef in MOMENTS)
