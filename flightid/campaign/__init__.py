"""Monte-Carlo campaigns and fleet data reduction on Dask.

A campaign (a TOML file, :mod:`.config`) is a grid or list of runs, simulations or real
record windows, each estimated by every listed method. Each run is a pure, seeded function
of its spec (:mod:`.execute`); :class:`Campaign` runs them on a local or remote Dask
cluster, writes each as soon as it finishes, resumes what is missing (:mod:`.runner`), and
reduces everything to one table and a per-method, per-parameter summary (:mod:`.table`).

    from flightid.campaign import Campaign
    result = Campaign.from_toml("tools/campaign_small.toml").run("out", workers=2)
    result.summary[["method", "parameter", "rms_error", "honesty_ratio"]]
"""

from .config import MethodSpec, RunSpec, read_config, run_id
from .execute import execute_run
from .runner import Campaign, CampaignResult, campaign_cli, read_results
from .table import TIMING_COLUMNS, build_table, honesty_overview, reproducible_part, summarize

__all__ = ["Campaign", "CampaignResult", "MethodSpec", "RunSpec", "TIMING_COLUMNS", "build_table", "campaign_cli",
           "execute_run", "honesty_overview", "read_config", "read_results", "reproducible_part", "run_id",
           "summarize"]
