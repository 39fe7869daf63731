"""The data contract: flight records and estimates, their checks and their files.

One module per job: :mod:`.channels` (the channel tables and parameter names), :mod:`.types`
(:class:`FlightRecord` and :class:`Estimate`), :mod:`.io` (CSV and JSON reading and writing),
:mod:`.checks` (plausibility checks of a record), :mod:`.kinematic_units` (units by kinematic
consistency), :mod:`.plausibility` (of estimated derivatives), :mod:`.files` (writable outputs
that are not inputs, atomic writes) and :mod:`.labels` (unique labels). The names are
re-exported here, so ``from flightid.records import FlightRecord`` is the import every stage
uses.
"""

from .channels import (CHANNELS, LATERAL_COEFFICIENTS, LATERAL_PARAMETERS, LATERAL_REGRESSORS,
                       LONGITUDINAL_COEFFICIENTS, LONGITUDINAL_MODELS, LONGITUDINAL_PARAMETERS, LONGITUDINAL_STAGES,
                       MIN_SAMPLES, OTHER_KNOWN_COLUMNS, PLAUSIBLE_DEGREES, PLAUSIBLE_RADIANS, STAGE_CHANNELS)
from .checks import check_magnitudes, check_units_by_kinematics, validate_frame
from .files import atomic_write, check_folder_writable, check_not_input, check_writable, command_inputs, note_input
from .io import OTHER_SEPARATORS, other_separator, read_channels, read_json, record_paths, to_json
from .labels import unique_labels
from .types import Estimate, FlightRecord, as_records, read_records, record_list, write_records

__all__ = [
    "CHANNELS", "LATERAL_COEFFICIENTS", "LONGITUDINAL_COEFFICIENTS", "LONGITUDINAL_MODELS", "LONGITUDINAL_PARAMETERS",
    "LONGITUDINAL_STAGES", "MIN_SAMPLES", "OTHER_KNOWN_COLUMNS", "LATERAL_PARAMETERS", "PLAUSIBLE_DEGREES",
    "PLAUSIBLE_RADIANS", "LATERAL_REGRESSORS", "STAGE_CHANNELS",
    "check_magnitudes", "check_units_by_kinematics", "validate_frame", "atomic_write", "check_folder_writable",
    "check_writable", "check_not_input", "command_inputs", "note_input",
    "OTHER_SEPARATORS", "other_separator", "read_channels", "read_json", "record_paths", "to_json",
    "unique_labels", "Estimate", "FlightRecord", "as_records", "read_records", "record_list", "write_records",
]
