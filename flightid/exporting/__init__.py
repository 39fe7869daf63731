"""Identified models written back as flight dynamics models: :func:`export` writes estimates
as a JSBSim aircraft folder (:mod:`.jsbsim`) from their aerodynamic database (:mod:`.database`:
conditions, schedule, the derivatives a base model supplies) through the shared JSBSim writer
(:mod:`.jsbsim_xml`, which also writes the package's own ATTAS).

Above the estimators and the report in the layering (it reads estimates, their records and
the report's flight conditions); nothing below imports it.
"""

from .jsbsim import ExportedModel, export

__all__ = ["ExportedModel", "export"]
