"""The data contract: flight records and estimates, their checks and their files.

One module per job: :mod:`.channels` (the channel tables and parameter names), :mod:`.types`
(:class:`FlightRecord` and :class:`Estimate`), :mod:`.io` (CSV and JSON reading and writing),
:mod:`.checks` (plausibility checks of a record), :mod:`.kinematic_units` (units by kinematic
consistency), :mod:`.plausibility` (of estimated derivatives), :mod:`.files` (writable outputs
that are not inputs, atomic writes), :mod:`.estimates` (estimates read as inputs, checked entry by
entry), :mod:`.labels` (unique labels, the label of an estimate) and :mod:`.gravity` (the
acceleration of gravity a record was flown in). The names are
re-exported here, so ``from flightid.records import FlightRecord`` is the import every stage
uses.
"""

from .channels import (CHANNELS, KNOWN_PARAMETERS, LATERAL_COEFFICIENTS, LATERAL_PARAMETERS, LATERAL_REGRESSORS,
                       LONGITUDINAL_COEFFICIENTS, LONGITUDINAL_MODELS, LONGITUDINAL_OPTIONAL, LONGITUDINAL_PARAMETERS,
                       LONGITUDINAL_STAGES, MIN_SAMPLES, OTHER_KNOWN_COLUMNS, PLAUSIBLE_DEGREES, PLAUSIBLE_RADIANS,
                       STAGE_CHANNELS)
from .checks import check_magnitudes, check_units_by_kinematics, check_frame
from .estimates import check_estimate, check_parameters, load_estimates, read_estimate
from .files import atomic_write, check_folder_writable, check_not_input, check_writable, command_inputs, note_input
from .io import OTHER_SEPARATORS, other_separator, read_channels, read_json, record_paths, to_json
from .labels import method_key, method_labels, unique_labels
from .types import Estimate, FlightRecord, as_records, read_records, record_list, write_records

__all__ = [
    "CHANNELS", "KNOWN_PARAMETERS", "LATERAL_COEFFICIENTS", "LATERAL_PARAMETERS", "LATERAL_REGRESSORS",
    "LONGITUDINAL_COEFFICIENTS", "LONGITUDINAL_MODELS", "LONGITUDINAL_OPTIONAL", "LONGITUDINAL_PARAMETERS",
    "LONGITUDINAL_STAGES", "MIN_SAMPLES", "OTHER_KNOWN_COLUMNS", "PLAUSIBLE_DEGREES", "PLAUSIBLE_RADIANS",
    "STAGE_CHANNELS",
    "check_magnitudes", "check_units_by_kinematics", "check_frame",
    "check_estimate", "check_parameters", "load_estimates", "read_estimate",
    "atomic_write", "check_folder_writable", "check_writable", "check_not_input", "command_inputs", "note_input",
    "OTHER_SEPARATORS", "other_separator", "read_channels", "read_json", "record_paths", "to_json",
    "method_key", "method_labels", "unique_labels",
    "Estimate", "FlightRecord", "as_records", "read_records", "record_list", "write_records",
]
