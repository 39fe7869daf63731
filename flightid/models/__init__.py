"""The aircraft models the estimators, the validation and the report share: the lateral
(:mod:`.lateral`) and longitudinal (:mod:`.longitudinal`) equations of motion, one model per
axis behind one interface (:mod:`.axis`), and the axis selection with each axis's names
(:mod:`.axes`). Kirchhoff's flow-separation state (:mod:`.kirchhoff`) is imported where a
model declares it (:data:`.states.BUILT_IN_STATES`)."""
