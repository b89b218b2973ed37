"""Draw the thesis's figures 4.2–4.4 (mean F1, spatial and object, per setting) from sweep runs.

    python tools/plot_sweep.py sweep_dir=outputs/sweeps/<stamp> kind=loss_weights   (or losses, lstm, width)

Writes <sweep_dir>/<kind>.png and <kind>.json; ``definition=l2m`` (default: L2M's 9 semantic classes,
as thesis table 4.2) or ``mjnav`` (every class present).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import hydra
from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig

from mapping.sweeps import SETTINGS, paired_by_seed, plot, read_runs, summarise
from mjnav.cli import run_tool
from mjnav.errors import ConfigError
from mjnav.files import write_json
from mjnav.stats import describe

# the thesis's baseline setting of each sweep: the others are compared with it
REFERENCES = {"loss_weights": "λs/λo=1", "losses": "ce/ce", "lstm": "no LSTM", "width": "width 8"}
TITLES = {
    "loss_weights": "Figure 4.2: loss weights",
    "losses": "Figure 4.3: loss functions",
    "lstm": "Figure 4.4: LSTM",
    "width": "Capacity: the UNets' base width",
}


@dataclass
class PlotSweepConfig:
    sweep_dir: str = "???"
    kind: str = "loss_weights"
    definition: str = "l2m"  # l2m: L2M's 9 semantic classes (table 4.2); mjnav: every class present
    reference: str = ""  # differences from this setting, paired by seed; empty: the kind's default


ConfigStore.instance().store(name="plot_sweep_schema", node=PlotSweepConfig)


def run(c: PlotSweepConfig) -> Path:
    """The figure and its JSON into the sweep folder; the paired differences printed."""
    if c.kind not in SETTINGS:
        raise ConfigError(f"kind={c.kind!r} is not one of {', '.join(SETTINGS)}")
    runs = read_runs(c.sweep_dir)
    if not runs:
        raise ConfigError(f"no finished runs (config.json + metrics.jsonl) below {c.sweep_dir}")
    reference = c.reference or REFERENCES[c.kind]
    summary = summarise(runs, c.kind, c.definition)
    paired = paired_by_seed(runs, c.kind, reference, c.definition)
    out = Path(c.sweep_dir)
    label = "L2M's" if c.definition == "l2m" else "mjnav's"
    plot(summary, f"{TITLES[c.kind]}, {label} definition", out / f"{c.kind}.png")
    blob = {"definition": c.definition, "settings": summary, f"minus {reference}": paired}
    write_json(out / f"{c.kind}.json", blob)
    for name, s in summary.items():
        sp, ob = (f"{s[k]:.3f} ± {s[k + '_std']:.3f}" for k in ("spatial_f1", "object_f1"))
        print(f"{name}: spatial F1 {sp}, object F1 {ob} ({s['seeds']} seeds)")
    for name, d in paired.items():
        sp, ob = (describe(*d[k], d["seeds"], "seeds") for k in ("spatial_f1", "object_f1"))
        print(
            f"{name} − {reference}, paired by seed (95 % t-interval, {d['seeds']} seeds): "
            f"spatial {sp}, object {ob}"
        )
    return out / f"{c.kind}.png"


@hydra.main(version_base="1.3", config_path="../conf", config_name="plot_sweep")
def main(cfg: DictConfig) -> None:
    png = run_tool(run, cfg)
    if png is not None:
        print(f"written to {png}")


if __name__ == "__main__":
    main()
