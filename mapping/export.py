"""Shipping trained checkpoints: model weights and config only (no optimizer state), float16,
with their training history (``command.txt``, ``metrics.jsonl``, following ``init=`` chains),
the data files' hashes and the evaluation's summary — a few MB that the evaluation loads like
the originals (``tools/export_weights.py``)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from mapping.checkpoint import load_checkpoint, save_checkpoint
from mjnav.files import portable


@dataclass
class ExportConfig:
    source: str = "outputs/mapper/best"  # a folder of member*.pt, or one .pt file
    output: str = "weights/l2m_best"
    eval: str = ""  # tools/eval_mapper.py's output for these weights (empty: <source>/eval.json)


def _slim(blob: dict) -> dict:
    keep = {k: blob[k] for k in ("config", "identity", "epoch", "last") if k in blob}
    keep["model"] = {k: v.half() if v.is_floating_point() else v for k, v in blob["model"].items()}
    return keep


def _history(src: Path) -> dict[str, str]:
    """The run's ``command.txt`` and ``metrics.jsonl``; when it was started from other weights
    (``init=``), theirs come first, so a fine-tuned export keeps its whole training history.
    Exporting the same run again over its ``init`` folder does not repeat it."""
    cfg = json.loads((src / "config.json").read_text()) if (src / "config.json").exists() else {}
    init = Path(cfg["init"]) if cfg.get("init") else None
    out = {}
    for name in ("command.txt", "metrics.jsonl"):
        text = (src / name).read_text() if (src / name).exists() else ""
        if text and not text.endswith("\n"):
            text += "\n"
        if init is not None and name == "metrics.jsonl":
            rows = [json.loads(line) for line in text.splitlines() if line.strip()]
            text = "".join(json.dumps({**r, "init": str(init)}) + "\n" for r in rows)
        before = (init / name).read_text() if init is not None and (init / name).exists() else ""
        if before and not before.endswith("\n"):
            before += "\n"
        out[name] = before if text and before.endswith(text) else before + text
    return out


def file_sha256(path: Path, chunk: int = 1 << 24) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        while block := f.read(chunk):
            h.update(block)
    return h.hexdigest()


def _data_hashes(src: Path, extra: list[str]) -> dict:
    """sha256 and size of the data files the run names (``data``, ``val_data``) and ``extra``
    ones (the evaluation's), where they exist here: which data made these weights."""
    cfg = json.loads((src / "config.json").read_text()) if (src / "config.json").exists() else {}
    out = {}
    for key, name in [("data", cfg.get("data")), ("val_data", cfg.get("val_data"))] + [
        ("eval_data", e) for e in extra
    ]:
        if name and Path(name).is_file():
            out[key] = {
                "path": portable(name),  # relative to the repository where it lies inside
                "bytes": Path(name).stat().st_size,
                "sha256": file_sha256(Path(name)),
            }
    return out


def _save(blob: dict, path: Path) -> None:
    save_checkpoint(blob, path)  # (the same bytes for the same weights: no churn in git)


def export(cfg: ExportConfig) -> list[str]:
    """``cfg.source`` (a folder of member*.pt, or one .pt) slimmed into ``cfg.output``; the files written."""
    src, out = Path(cfg.source), Path(cfg.output)
    if src.is_file():
        _save(_slim(load_checkpoint(src)), out)
        return [str(out)]
    paths = sorted(src.glob("member*.pt"))
    if not paths:
        raise FileNotFoundError(f"no member*.pt in {src}; train with tools/train_mapper.py")
    history = _history(src)  # read first: ``init`` may be the output folder itself
    written = []
    for p in paths:
        _save(_slim(load_checkpoint(p)), out / p.name)
        written.append(str(out / p.name))
    if (src / "config.json").exists():
        (out / "train_config.json").write_text((src / "config.json").read_text())
    for name, text in history.items():
        if text:
            (out / name).write_text(text)
    evaluation = Path(cfg.eval) if cfg.eval else src / "eval.json"
    ev = json.loads(evaluation.read_text()) if evaluation.exists() else None
    hashes = _data_hashes(src, [ev["data"]] if ev and ev.get("data") else [])
    if hashes:
        (out / "data_hashes.json").write_text(json.dumps(hashes, indent=1) + "\n")
    if ev is not None:
        (out / "eval_summary.json").write_text(
            json.dumps(
                {
                    "occupancy_mean": ev["occupancy"]["mean"],
                    "semantic_mean": ev["semantic"]["mean"],
                    # the thesis's table 4.2 definition (absent in evaluations made before it)
                    **{
                        f"{head}_l2m": ev[head]["l2m"]
                        for head in ("occupancy", "semantic")
                        if "l2m" in ev[head]
                    },
                    "unobserved_semantic_f1": ev["unobserved_semantic_f1"],
                    **{k: v for k, v in ev.items() if k.startswith("uncertainty_auroc")},
                    "windows": ev["windows"],
                },
                indent=1,
            )
        )
    return written
