"""Write docs/results.md from the runs' output files: mjnav's numbers beside the thesis's tables
4.2 and 4.3, with the configs, seeds, scene hashes and commit that produced them, and a reading
of which findings hold (decided from the numbers, not typed).

    python tools/make_report.py [output=docs/results.md]

Inputs (conf/make_report.yaml, schema :class:`policy.report.ReportConfig`): the ``eval.json``
of each mapper (tools/eval_mapper.py) and the output folder of each navigation run
(tools/evaluate.py). Missing inputs are listed in the report, not invented.
"""

from __future__ import annotations

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mjnav.cli import run_tool
from policy.report import ReportConfig, run

ConfigStore.instance().store(name="make_report_schema", node=ReportConfig)


@hydra.main(version_base="1.3", config_path="../conf", config_name="make_report")
def main(cfg: DictConfig) -> None:
    print(run_tool(run, cfg))


if __name__ == "__main__":
    main()
