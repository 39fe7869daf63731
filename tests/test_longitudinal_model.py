"""The output-error method's longitudinal model against the JSBSim ATTAS it has never seen fly:
flown with the sidecar's truth on the measured inputs it reproduces JSBSim's outputs, the
JSBSim trim is its equilibrium, and its short period is the classical one of the derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from flightid.errors import FlightIDError
from flightid.models import longitudinal as lm
from flightid.manoeuvres import preset
from flightid.records import FlightRecord
from flightid.sensors import PRESETS, apply_sensors
from flightid.simulation import simulate

#: Largest rms and peak model-minus-JSBSim error, as fractions of each output's peak-to-peak
#: excursion. Measured on elv3211 at 160 / 220 kn (rms; peak): V 4.2e-3 / 4.0e-3; 7.6e-3,
#: alpha 6.1e-4 / 6.5e-4; 2.2e-3, q 8.2e-4; 7.3e-3, theta 1.6e-3; 3.3e-3, ax 7.3e-4; 3.0e-3,
#: az 6.9e-4; 2.3e-3, qdot 5.5e-4; 3.4e-3, h 4.9e-3; 9.0e-3 (JSBSim integrates a rotating
#: round Earth, an actuator between the samples; the model a flat one, de interpolated).
RMS_LIMIT = {"V": 1e-2, "alpha": 2e-3, "q": 2e-3, "theta": 4e-3, "ax": 2e-3, "az": 2e-3, "qdot": 2e-3, "h": 1.2e-2}
PEAK_LIMIT = {"V": 2e-2, "alpha": 6e-3, "q": 1.5e-2, "theta": 8e-3, "ax": 8e-3, "az": 6e-3, "qdot": 8e-3, "h": 2e-2}
LATERAL = ("beta", "p", "r", "phi", "pdot", "rdot", "ay", "da", "dr")


@pytest.fixture(scope="module")
def elv3211():
    return {kts: simulate(preset("elv3211"), model="jsbsim", speed_kts=kts) for kts in (160, 220)}


def fly(record: FlightRecord, derivatives=None, constants=None) -> np.ndarray:
    """The model's outputs over ``record`` from its first sample's measured state."""
    D = lm.derivative_matrix(record.meta["truth"] if derivatives is None else derivatives)
    ex, _ = lm.exogenous_table(record)
    c = lm.constants_vector(record) if constants is None else constants
    h0 = record["h"][0] if record.has("h") else 0.0
    x0 = lm.initial_state(record["V"][0], record["alpha"][0], record["q"][0], record["theta"][0], h0, ex[0], c)
    return lm.simulate_record(D, x0, ex, ex, ex, c, record.dt, 1, lm.NO_HIDDEN, lm.NO_TERMS)


def relative_errors(record: FlightRecord, y: np.ndarray) -> dict:
    """{output: (rms, peak)} of model minus record, over the record's peak-to-peak excursion."""
    out = {}
    for j, o in enumerate(lm.OUTPUTS):
        if record.has(o):
            e, span = y[:, j] - record[o], np.ptp(record[o])
            out[o] = (float(np.sqrt(np.mean(e * e)) / span), float(np.max(np.abs(e)) / span))
    return out


@pytest.mark.parametrize("kts", [160, 220])
def test_truth_model_reproduces_jsbsim_outputs(elv3211, kts):
    rec = elv3211[kts]
    errors = relative_errors(rec, fly(rec))
    assert set(errors) == set(lm.OUTPUTS)
    for o, (rms, peak) in errors.items():
        assert rms < RMS_LIMIT[o] and peak < PEAK_LIMIT[o], (o, rms, peak)
    # the excursions are the manoeuvre's, not noise-sized: 4 deg of alpha, 8 deg/s of q
    assert np.ptp(rec["alpha"]) > 0.06 and np.ptp(rec["q"]) > 0.14


@pytest.mark.parametrize("kts", [160, 220])
def test_jsbsim_trim_is_the_models_equilibrium(elv3211, kts):
    """The thrust, elevator and angle of attack JSBSim trimmed with balance the model's forces
    and moment: the truth derivatives, the thrust line and the record's gravity together."""
    rec = elv3211[kts]
    ex, _ = lm.exogenous_table(rec)
    c = lm.constants_vector(rec)
    x0 = lm.initial_state(rec["V"][0], rec["alpha"][0], 0.0, rec["theta"][0], rec["h"][0], ex[0], c)
    e = ex[0]
    udot, wdot, qdot, thetadot, *_ = lm.model_rates(*x0[:4], *e[:6], e[8], lm.derivative_matrix(rec.meta["truth"]), c,
                                                 lm.NO_HIDDEN, lm.NO_TERMS)
    # measured 4e-6 / 6e-5 m/s^2 and 1e-9 rad/s^2; standard gravity instead would leave wdot at 0.04
    assert abs(udot) < 5e-4 and abs(wdot) < 5e-4 and abs(qdot) < 1e-6 and thetadot == 0.0
    assert abs(c[-1] - 9.7653) < 1e-3  # WGS84 normal gravity at the equator, 4877 m


def linearised(record: FlightRecord) -> np.ndarray:
    """d(udot, wdot, qdot, thetadot)/d(u, w, q, theta) at the record's trim, central differences."""
    ex, _ = lm.exogenous_table(record)
    c = lm.constants_vector(record)
    D = lm.derivative_matrix(record.meta["truth"])
    e = ex[0]
    x0 = lm.initial_state(record["V"][0], record["alpha"][0], 0.0, record["theta"][0], 0.0, ex[0], c)[:4]
    A = np.zeros((4, 4))
    for j in range(4):
        dx = np.zeros(4)
        dx[j] = 1e-6 * max(abs(x0[j]), 1.0)
        fp = lm.model_rates(*(x0 + dx), *e[:6], e[8], D, c, lm.NO_HIDDEN, lm.NO_TERMS)[:4]
        fm = lm.model_rates(*(x0 - dx), *e[:6], e[8], D, c, lm.NO_HIDDEN, lm.NO_TERMS)[:4]
        A[:, j] = (np.array(fp) - np.array(fm)) / (2 * dx[j])
    return A


@pytest.mark.parametrize("kts", [160, 220])
def test_short_period_is_the_classical_approximation(elv3211, kts):
    """The short-period root of the model's 4x4 linearisation against the two-state
    approximation from the derivatives alone (alpha, q; Z_alpha = -qbar S (CL_alpha + CD)/m,
    Z_q, M_alpha, M_q): measured 0.02 % apart in frequency, 0.2 % in damping."""
    rec = elv3211[kts]
    lam = np.linalg.eigvals(linearised(rec))
    short = max(lam, key=lambda x: abs(x) if x.imag > 0 else 0.0)
    phugoid = min(lam, key=lambda x: abs(x) if x.imag > 0 else np.inf)
    tr, ac = rec.meta["truth"], rec.aircraft
    V, alpha, rho = rec["V"][0], rec["alpha"][0], rec["rho"][0]
    qS, cb = 0.5 * rho * V * V * ac.S, ac.cbar
    CD = tr["CD_0"] + tr["CD_alpha"] * alpha + tr["CD_alpha2"] * alpha ** 2 + tr["CD_de"] * rec["de"][0]
    Za, Zq = -qS * (tr["CL_alpha"] + CD) / ac.mass, -qS * cb * tr["CL_q"] / (2 * V * ac.mass)
    Ma, Mq = qS * cb * tr["Cm_alpha"] / ac.Iy, qS * cb * cb * tr["Cm_q"] / (2 * V * ac.Iy)
    approx = max(np.linalg.eigvals(np.array([[Za / V, 1 + Zq / V], [Ma, Mq]])), key=lambda x: x.imag)
    assert abs(abs(short) / abs(approx) - 1) < 0.01
    assert abs((-short.real / abs(short)) / (-approx.real / abs(approx)) - 1) < 0.02
    assert 0.3 < -short.real / abs(short) < 0.7 and 0 < -phugoid.real / abs(phugoid) < 0.2
    assert abs(phugoid) < 0.1 * abs(short)  # the two modes far apart, as the approximation needs


def test_sensor_positions_are_modelled(elv3211):
    """Accelerometer and nose boom where the ATTAS has them (apply_sensors, no errors): the
    model at the sensors reproduces them as at the CG; taking them at the CG misses alpha by
    the boom's q x_f / V (measured 4.8e-2 of alpha's excursion rms) and ax, az by the lever arm."""
    at = {k: PRESETS["attas"][k] for k in ("accel_position", "flow_position")}
    rec = apply_sensors(elv3211[160], {**at, "channels": {}})
    for o, (rms, peak) in relative_errors(rec, fly(rec)).items():
        assert rms < RMS_LIMIT[o] and peak < PEAK_LIMIT[o], (o, rms, peak)
    c = lm.constants_vector(rec)
    c[10:16] = 0.0  # CONSTANTS: xa .. zf
    wrong = relative_errors(rec, fly(rec, constants=c))
    assert wrong["alpha"][0] > 10 * RMS_LIMIT["alpha"] and wrong["az"][0] > 3 * RMS_LIMIT["az"]


@pytest.fixture(scope="module")
def combined():
    return simulate(preset("combined"), model="jsbsim", speed_kts=160)


def test_lateral_motion_enters_as_exogenous(combined):
    """The combined elevator + aileron + rudder run banks 8 deg: with the record's v, p, r, phi
    the model follows JSBSim as on a pure elevator run; a longitudinal-only copy of the record
    (lateral motion taken as zero, and said) misses V and theta by 20 and 37 times more."""
    good = relative_errors(combined, fly(combined))
    for o, (rms, peak) in good.items():
        assert rms < RMS_LIMIT[o] and peak < PEAK_LIMIT[o], (o, rms, peak)
    only = FlightRecord(combined.data.drop(columns=list(LATERAL)), combined.meta, "longitudinal only")
    _, notes = lm.exogenous_table(only)
    assert notes == ["no beta, p, r, phi channel(s): taken as zero in the longitudinal model"]
    bad = relative_errors(only, fly(only))
    assert bad["V"][0] > 10 * good["V"][0] and bad["theta"][0] > 10 * good["theta"][0]


def test_diverging_model_yields_inf(elv3211):
    truth = dict(elv3211[160].meta["truth"], Cm_alpha=+3.0, Cm_q=+20.0)  # statically and dynamically unstable
    y = fly(elv3211[160], truth)
    assert np.isinf(y[-1]).all() and np.isfinite(y[0]).all()


def test_bad_records_are_one_line_errors(elv3211):
    rec = elv3211[160]
    meta = dict(rec.meta, aircraft={k: v for k, v in rec.meta["aircraft"].items() if k != "cbar"})
    with pytest.raises(FlightIDError, match="mean chord"):
        lm.constants_vector(FlightRecord(rec.data, meta, "no chord"))
    with pytest.raises(FlightIDError, match="density"):
        lm.exogenous_table(FlightRecord(rec.data.drop(columns=["rho", "qbar"]), rec.meta, "no rho"))
    with pytest.raises(FlightIDError, match="unknown longitudinal derivative 'Cm_beta'"):
        lm.derivative_matrix({"Cm_beta": 1.0})
