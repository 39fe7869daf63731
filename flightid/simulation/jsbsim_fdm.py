"""JSBSim itself: a quiet flight-dynamics model of the ATTAS loaded from the package's own
aircraft folder, its integrators, and JSBSim's full trim at an equivalent airspeed and
altitude with a one-line reason where it fails."""

from __future__ import annotations

import contextlib
import ctypes
import io
import os
import sys
import tempfile
import threading
from pathlib import Path

from ..errors import FlightIDError
from ..units import FT
from .jsbsim_model import LBF, MODEL, aircraft_root


_QUIET_LOCK = threading.Lock()  # the redirection is process-wide: one at a time


def _flush_c_stdio() -> None:
    try:
        ctypes.CDLL(None).fflush(None)
    except Exception:  # no C library handle on this platform: nothing buffered we can reach
        pass


@contextlib.contextmanager
def _quiet(box: list):
    """Silence JSBSim's console output and keep it in ``box``: its C++ streams reach either the
    process's file descriptors 1 and 2 or Python's ``sys.stdout``/``sys.stderr`` (the bindings
    may route them there), so both are redirected. Process-wide while it lasts: used only
    around loading and trimming."""
    with _QUIET_LOCK:
        for stream in (sys.stdout, sys.stderr):
            try:
                stream.flush()
            except Exception:
                pass
        saved = [os.dup(1), os.dup(2)]
        py_out = io.StringIO()
        with tempfile.TemporaryFile() as tmp:
            try:
                os.dup2(tmp.fileno(), 1)
                os.dup2(tmp.fileno(), 2)
                with contextlib.redirect_stdout(py_out), contextlib.redirect_stderr(py_out):
                    yield box
            finally:
                _flush_c_stdio()
                os.dup2(saved[0], 1)
                os.dup2(saved[1], 2)
                for fd in saved:
                    os.close(fd)
                tmp.seek(0)
                box.append(tmp.read().decode("utf-8", "replace") + py_out.getvalue())


def new_fdm(dt: float, chatter: list, aircraft: Path | None = None):
    """A quiet JSBSim instance with an aircraft loaded, time step ``dt``. ``aircraft``: the
    aircraft folder (holding ``NAME.xml``; its engines in ``NAME/Engines`` or, in a stock JSBSim
    root's layout ``ROOT/aircraft/NAME``, in ``ROOT/engine``); None: the package's own ATTAS."""
    import jsbsim  # deferred: loading JSBSim's C++ library is slow, and only a flight needs it

    folder = aircraft_root() / MODEL if aircraft is None else Path(aircraft).resolve()
    root, name = folder.parent, folder.name
    engine = root.parent / "engine" if root.name == "aircraft" and (root.parent / "engine").is_dir() \
        else folder / "Engines"
    systems = root.parent / "systems" if root.name == "aircraft" and (root.parent / "systems").is_dir() else folder
    old = os.environ.get("JSBSIM_DEBUG")
    os.environ["JSBSIM_DEBUG"] = "0"  # no banner from the constructor
    try:
        with _quiet(chatter):
            fdm = jsbsim.FGFDMExec(str(root), None)
            fdm.set_debug_level(0)
            ok = fdm.load_model_with_paths(name, str(root), str(engine), str(systems), True)
    finally:
        if old is None:
            os.environ.pop("JSBSIM_DEBUG", None)
        else:
            os.environ["JSBSIM_DEBUG"] = old
    if not ok:
        said = " ".join(chatter[-1].split())[:200] if chatter else ""
        raise FlightIDError(f"JSBSim could not load {folder / (name + '.xml')}: {said or 'no reason given'}")
    fdm.set_dt(dt)
    return fdm


#: Adams-Bashforth 3 for all four of JSBSim's integrations: converged at 125 Hz, where JSBSim's
#: default rectangular Euler for the body rates is not.
INTEGRATORS = {f"simulation/integrator/{a}/{b}": 4 for a in ("rate", "position") for b in ("rotational", "translational")}


_TRIM_AXES = {
    "wdot": "no lift balance (angle of attack at its limit: too slow for level flight?)",
    "udot": "no thrust-drag balance (throttle at its limit)",
    "qdot": "no pitching-moment balance (elevator at its limit)",
    "vdot": "no side-force balance", "pdot": "no rolling-moment balance", "rdot": "no yawing-moment balance",
}


def _trim_reason(text: str) -> str:
    for axis, why in _TRIM_AXES.items():
        if f"{axis} doesn't appear to be trimmable" in text:
            return why
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return lines[-1][:120] if lines else "JSBSim's trim did not converge"


def trim_level_flight(fdm, speed_kts: float, altitude_ft: float, gamma_deg: float = 0.0) -> None:
    """JSBSim's full trim (all six accelerations) wings level at ``speed_kts`` EAS and
    ``altitude_ft``, climbing at the flight-path angle ``gamma_deg`` (0: level flight); a
    condition it cannot trim at is a one-line FlightIDError saying which balance failed."""
    import jsbsim  # deferred: loading JSBSim's C++ library is slow, and only a flight needs it

    # Order matters: the position first (setting it re-derives the airspeed), the speed last.
    ic = {"ic/lat-geod-deg": 0.0, "ic/long-gc-deg": 0.0, "ic/psi-true-deg": 0.0, "ic/phi-deg": 0.0,
          "ic/gamma-deg": gamma_deg, "ic/beta-deg": 0.0, "ic/terrain-elevation-ft": 0.0,
          "ic/h-sl-ft": altitude_ft, "ic/ve-kts": speed_kts}
    for k, v in ic.items():
        fdm[k] = v
    for k, v in INTEGRATORS.items():
        fdm[k] = v
    fdm["propulsion/set-running"] = -1
    fdm["propulsion/fuel_freeze"] = 1
    fdm["gear/gear-cmd-norm"] = 0.0
    fdm["gear/gear-pos-norm"] = 0.0
    chatter: list = []
    where = f"trim failed at {speed_kts:g} kn, {altitude_ft:g} ft" + (f", gamma {gamma_deg:.2f} deg" if gamma_deg else "")
    try:
        with _quiet(chatter):
            fdm.run_ic()
            fdm["simulation/do_simple_trim"] = 1  # full trim: all six accelerations
    except jsbsim.TrimFailureError:
        raise FlightIDError(f"{where}: {_trim_reason(chatter[-1] if chatter else '')}") from None
    except Exception as exc:  # JSBSim raises plain errors on bad initial conditions
        raise FlightIDError(f"{where}: {' '.join(str(exc).split())[:160]}") from None
    resid = {k: abs(fdm[f"accelerations/{k}"]) for k in ("udot-ft_sec2", "vdot-ft_sec2", "wdot-ft_sec2")}
    resid.update({k: abs(fdm[f"accelerations/{k}"]) for k in ("pdot-rad_sec2", "qdot-rad_sec2", "rdot-rad_sec2")})
    worst = max(resid, key=lambda k: resid[k] / (0.01 if "ft" in k else 1e-4))
    if resid[worst] > (0.01 if "ft" in worst else 1e-4):
        raise FlightIDError(f"{where}: residual {worst.split('-')[0]} = {resid[worst]:.3g} after JSBSim's trim")
    if abs(fdm["velocities/ve-kts"] - speed_kts) > 0.01:
        raise FlightIDError(f"{where}: JSBSim flies {fdm['velocities/ve-kts']:.2f} kn, not {speed_kts:g} kn")


def trim_state(fdm) -> dict:
    """Angles, airspeed, surfaces, throttle and thrust of the trimmed aircraft (SI)."""
    return {
        "alpha": fdm["aero/alpha-rad"], "theta": fdm["attitude/theta-rad"], "V": fdm["velocities/vt-fps"] * FT,
        "de": fdm["fcs/de-rad"], "da": fdm["fcs/da-rad"], "dr": fdm["fcs/dr-rad"],
        "throttle": fdm["fcs/throttle-cmd-norm[0]"],
        "thrust": (fdm["propulsion/engine[0]/thrust-lbs"] + fdm["propulsion/engine[1]/thrust-lbs"]) * LBF,
    }
