"""Proof of match: an aircraft model flown open loop through flight records' measured inputs
and judged by the objective tests of 14 CFR Part 60 Appendix A (Table A2A) that each record
supports. ``part60``: the tolerances as data, which tests a record supports, their
evaluation; ``free_response``: period and damping of a mode's free oscillation; ``match``:
the whole comparison, one :class:`ProofResult` (its report: :mod:`flightid.report.proof`)."""

from .match import ProofResult, match
from .part60 import TESTS, TestResult, evaluate, supported_tests

__all__ = ["ProofResult", "TESTS", "TestResult", "evaluate", "match", "supported_tests"]
