"""Reading checkpoints safely: the one way mjnav opens a ``.pt`` file.

``torch.load`` runs with ``weights_only=True`` — tensors and plain containers only — so a file
that would execute pickled code is refused instead of run (torch < 2.6 defaults to running it).
Every failure is a :class:`CheckpointError` of one line that names the file: missing, truncated
or not a torch file, holding code, or not an mjnav checkpoint (lacking the keys it must have).
"""

from __future__ import annotations

import pickle
import re
import zipfile
from collections.abc import Callable
from pathlib import Path

import torch

from mjnav.errors import MjnavError
from mjnav.files import atomic_path


class CheckpointError(MjnavError, ValueError):
    """A checkpoint that is missing, truncated, foreign or unsafe to load."""


def save_checkpoint(blob: dict, path: str | Path) -> Path:
    """``blob`` written with ``torch.save`` to ``path`` atomically (a temporary file beside it,
    renamed: a crash never leaves half a checkpoint) and through a file object, so the archive's
    inner folder is named after nothing temporary: saving the same blob again gives the same
    bytes (no churn in git for shipped weights). The one writer :func:`load_checkpoint` reads."""
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        torch.save(blob, fh)
    return path


def load_checkpoint(
    path: str | Path,
    required: tuple[str, ...] = ("config", "model"),
    map_location: str | torch.device = "cpu",
) -> dict:
    """The dict stored in ``path``, checked to hold the ``required`` keys (and, when
    ``config`` is required, a ``config`` dict). Raises CheckpointError naming the file."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"checkpoint {path} does not exist")
    try:
        blob = torch.load(path, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:
        found = re.search(r"GLOBAL ([\w.]+)", str(e))
        what = f"it would call {found.group(1)}" if found else "it is not plain data"
        raise CheckpointError(
            f"checkpoint {path} holds Python objects beyond tensors and plain containers "
            f"({what}); refusing to load it — load only files from sources you trust, and "
            "re-save their state_dict"
        ) from None
    except (RuntimeError, EOFError, OSError, zipfile.BadZipFile, ValueError) as e:
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        raise CheckpointError(
            f"checkpoint {path} is truncated or not a torch file ({reason[:160]}); "
            "re-train or re-export it"
        ) from None
    if not isinstance(blob, dict):
        raise CheckpointError(
            f"checkpoint {path} holds a {type(blob).__name__}, not an mjnav checkpoint dict"
        )
    missing = [k for k in required if k not in blob]
    if missing:
        raise CheckpointError(
            f"checkpoint {path} is not an mjnav checkpoint: it lacks {', '.join(missing)} "
            f"(it has {', '.join(map(str, list(blob)[:8])) or 'nothing'})"
        )
    if "config" in required and not isinstance(blob["config"], dict):
        raise CheckpointError(f"checkpoint {path}: 'config' is not a dict")
    return blob


def load_model(
    path: str | Path,
    build: Callable[[dict], torch.nn.Module],
    what: str,
    map_location: str | torch.device = "cpu",
) -> torch.nn.Module:
    """The module ``build(config)`` makes from a checkpoint's stored config, with its weights,
    in eval mode; CheckpointError names the file when config and weights do not fit (``what``:
    the kind of model, for the message)."""
    blob = load_checkpoint(path, map_location=map_location)
    try:
        model = build(blob["config"])
        model.load_state_dict(blob["model"])
    except (KeyError, TypeError, RuntimeError) as e:
        reason = str(e).splitlines()[0]
        raise CheckpointError(
            f"checkpoint {path} does not hold a {what} its stored config describes ({reason[:200]})"
        ) from None
    model.stored_config = blob["config"]  # what it was trained with, for checks by callers
    return model.eval()
