"""One description of a data reduction, read by ``flightid run`` and ``flightid campaign`` alike.

A **data reduction** is a set of flight records reduced together: made (simulated, imported or
read), reconstructed together when ``[reconstruction]`` is enabled, then estimated together by
each method. One rule says which records go together:

* the records listed in ``[[records]]`` form **one** data reduction: every record, and every
  window a record lists in ``windows``, is reduced together (a record with ``estimate = false``
  serves the reconstruction only);
* ``[grid]`` and ``[[runs]]`` make **separate** data reductions, one per point: every list is an
  axis (values, a list of windows ``window = [[t0, t1], ...]``, a glob or list of paths, a seed
  range ``{start, stop}``) and each point of their product is a reduction of one record.

``flightid run`` carries out a file that describes one reduction, in this process, and writes
its records, estimates and report; ``flightid campaign`` carries out any number of them on Dask
and writes one table. A run is a campaign with a single grid point. The file::

    title = "..."                     # and description = "..." or [...]
    output = "folder"                 # relative to where you run; -o replaces it
    truth = true                      # compare against the records' true values, where known

    [defaults]                        # values every record starts from (any record key)
    model = "lateral"

    [[records]]                       # a simulated record ...
    name = "case5"                    # default: the case ("case5") or the file's stem
    model = "jsbsim"                  # "lateral" (default, the paper's 3-DOF) or "jsbsim"
    case = 5                          # or "case5": the paper's manoeuvres 1..7; "elv3211", ...; "msine_ar"
    speed_kts = 160                   # altitude_ft, rate_hz, duration, noise_pct, nonlinear
    sensors = "default"               # a sensor preset or a JSON file of sensor errors
    seed = 1                          # noise and sensor errors; "$seed" of the methods

    [[records]]                       # ... or a record from a file
    path = "flight.mat"               # see below
    windows = [[50, 80], [110, 140]]  # or window = [t0, t1]; records NAME_1, NAME_2
    estimate = false                  # for the reconstruction only

    [grid]                            # instead of [[records]]: one reduction per point
    case = [5, 7]
    noise_pct = [1, 5]
    seed = {start = 0, stop = 10}

    [[runs]]                          # more points: the keys of [grid], and path, window, group
    path = "flights/*.csv"
    window = [[0, 30], [30, 60]]
    group = "fleet 160 kn"            # the campaign summary groups by it

    [reconstruction]                  # enabled (default true) + FlightPathReconstruction options
    estimate_delays = true

    [[methods]]                       # method, label, then the estimator's options inline
    method = "delta-paper"
    label = "delta-paper"             # default: the method
    seed = "$seed"                    # the reduction's seed (a [[records]] reduction: the first record's)

    [reference]                       # file = "EST.json", builtin = "attas-160" or values = {...}

    [validation]                      # [[records]] only: records held back from the estimation,
    records = ["ailrud1_2"]           # each method's model flown on them (after the reconstruction)
    biases = "default"                # output biases refit: "default" (accelerations), "all", "none"

    [repeatability]                   # [[records]] only: these records (or "all": every record
    records = ["ailrud1_1", "ailrud2_1"]  # estimated from) of at least two flights (a record's flight
                                      # is its file, or flight = "..." in its [[records]] entry): each
                                      # method on each flight's records together, flight against
                                      # flight, and on each record alone, manoeuvre against the same
                                      # kind of manoeuvre of another flight (report section,
                                      # repeatability.csv, estimates/LABEL@FLIGHT.json, LABEL@RECORD.json);
                                      # records that excite no axis in common are refused before any work

    [structure]                       # the model structure selected on the estimation records (after
    method = "stepwise"               # the reconstruction): "stepwise" (default) or "mof", then the
    axis = "lateral"                  # selection method's options (flightid structure's flags), e.g.
    terms = ["beta*abs(beta)"]        # expressions added to the pool; writes OUT/structure.md and
    use = true                        # OUT/model.toml; use (default true): the methods that take a
                                      # model file (ls, oem, fem) estimate it (one naming its own
                                      # model too is an error: two models); false: select only

``path`` means one thing everywhere: a ``.mat`` file is imported (ATTAS format); a CSV with
``column_map`` is imported through the map; ``STEM.csv`` whose sidecar ``STEM.json`` exists and
whose columns are contract channels is read as a contract record; ``format = "attas" | "csv" |
"record"`` says it explicitly. Every path-valued option (record paths, column maps, sensor
files, reference files, oem start-value files) is relative to the config file.

``methods = ["ls", "oem"]`` is the short form. A method's options and the [reconstruction]'s
are the estimators' constructor options, the same that ``flightid estimate`` and ``flightid
reconstruct`` take as flags, read by one reader (:mod:`.options`); ``options = {...}`` in
``[[methods]]`` and ``[campaign] name`` are refused with the hint to write the options inline
and ``title`` instead.

Modules: :mod:`.config` (the schema), :mod:`.options` (the estimators' options), :mod:`.reduce`
(make or load records, reconstruct, estimate by each method), :mod:`.run` (``flightid run``),
:mod:`.demo`. Campaigns: :mod:`flightid.campaign`.
"""

from .config import Config, MethodSpec, RecordSpec, Reduction, read_config
from .demo import DEMO_CONFIG, demo_config, run_demo
from .reduce import estimate_each, make_records, reconstruct, reduction_records
from .run import RunResult, print_result, run, run_config

__all__ = ["Config", "DEMO_CONFIG", "MethodSpec", "RecordSpec", "Reduction", "RunResult", "demo_config",
           "estimate_each", "make_records", "print_result", "read_config", "reconstruct", "reduction_records", "run",
           "run_config", "run_demo"]
