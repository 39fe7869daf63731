"""The aircraft models the estimators, the validation and the report share: the lateral
(:mod:`.lateral`) and longitudinal (:mod:`.longitudinal`) equations of motion, one model per
axis behind one interface (:mod:`.axis`), and the axis selection with each axis's names
(:mod:`.axes`)."""

from . import kirchhoff  # noqa: F401  (registers the "kirchhoff" state model for model files)
