"""Monte-Carlo campaigns and fleet data reduction on Dask.

A campaign is a config of the one schema (:mod:`flightid.runs`) with any number of data
reductions: [grid] and [[runs]] make one per point (simulations, or record files and their
windows), each reconstructed when [reconstruction] is enabled and estimated by every listed
method. Each run is a pure, seeded function of its task (:mod:`.execute`); :class:`Campaign`
runs them on a local or remote Dask cluster, writes each as soon as it finishes, resumes what
is missing (:mod:`.runner`), and reduces everything to one table and a per-method,
per-parameter summary (:mod:`.table`).

    from flightid.campaign import Campaign, honesty_parts
    result = Campaign.from_toml("tools/campaign_small.toml").run("out", workers=2)
    result.summary[["method", "parameter", "rms_error", "honesty_ratio"]]
    honesty_parts(result.table)        # RMS(error/std): its bias and scatter parts, a verdict per method
"""

from .execute import condition, execute_run, run_id, task
from .runner import Campaign, CampaignResult, campaign_cli, read_results
from .table import (TIMING_COLUMNS, build_table, honesty_overview, honesty_parts, reproducible_part, split_verdict,
                    summarize)

__all__ = ["Campaign", "CampaignResult", "TIMING_COLUMNS", "build_table", "campaign_cli", "condition",
           "execute_run", "honesty_overview", "honesty_parts", "read_results", "reproducible_part", "run_id",
           "split_verdict", "summarize", "task"]
