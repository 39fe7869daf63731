"""flightid's version, defined once (``pyproject.toml`` carries the same number): the package's
``__version__``, the reports' and the exported models' "written by" lines read it here."""

__version__ = "0.1.0"
