"""The map-prediction dataset: windows of steps read from HDF5 (written by ``mjnav.datagen``),
with the model's inputs — projections accumulated over the window so far — computed here, not
stored (L2M's ``get_acc_proj_grid``)."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import torch
from torch.utils.data import Dataset

from mapping.projection import ProjectionConfig, accumulated_projection

REQUIRED = ("depth", "semantic", "pose", "gt_semantic", "gt_occupancy")


class DatasetError(ValueError):
    """A map-data file that is missing, truncated or of the wrong shape."""


def check_file(path: str | Path, num_classes: int = 27) -> dict:
    """Open ``path`` read-only and check it; returns its attributes. DatasetError names the file
    and the problem."""
    path = Path(path)
    if not path.exists():
        raise DatasetError(
            f"map data {path} does not exist; collect it with tools/collect_map_data.py"
        )
    try:
        with h5py.File(path, "r") as f:
            missing = [k for k in REQUIRED if k not in f]
            if missing:
                raise DatasetError(
                    f"map data {path} lacks {', '.join(missing)}; it is not a map-data file or is incomplete"
                )
            n = f["depth"].shape[0]
            for k in REQUIRED:
                if f[k].shape[0] != n:
                    raise DatasetError(
                        f"map data {path}: '{k}' holds {f[k].shape[0]} windows, depth {n}: truncated; recollect"
                    )
            attrs = dict(f.attrs)
            if int(attrs.get("num_classes", -1)) != num_classes:
                raise DatasetError(
                    f"map data {path} has {attrs.get('num_classes')} classes, the model {num_classes}"
                )
            s = int(attrs["crop_size"])
            if f["gt_semantic"].shape[2:] != (s, s):
                raise DatasetError(
                    f"map data {path}: ground truth is {f['gt_semantic'].shape[2:]}, crop_size says {s}"
                )
            attrs["windows"] = n
            return attrs
    except OSError as e:
        raise DatasetError(f"map data {path} is corrupt or truncated ({e}); recollect it") from None


class MapWindows(Dataset):
    """Items: spatial (T, 3, S, S), semantic (T, C, S, S) accumulated projections, and targets
    occupancy (T, S, S), semantic (T, S, S) (long)."""

    def __init__(
        self,
        path: str | Path,
        indices: np.ndarray | None = None,
        num_classes: int = 27,
        segmenter: torch.nn.Module | None = None,
    ):
        """``segmenter``: project its labels of the stored RGB (``segmentation=learned``)
        instead of the simulator's (``gt``)."""
        self.path = Path(path)
        self.segmenter = segmenter
        self.attrs = check_file(path, num_classes)
        self.indices = np.arange(self.attrs["windows"]) if indices is None else np.asarray(indices)
        self.K = torch.tensor(np.asarray(self.attrs["K"]), dtype=torch.float32)
        self.cfg = ProjectionConfig(
            size=int(self.attrs["crop_size"]),
            cell_m=float(self.attrs["crop_cell_m"]),
            camera_height_m=float(self.attrs.get("camera_height_m", 1.25)),
            num_classes=num_classes,
        )
        self._file: h5py.File | None = None

    def __len__(self) -> int:
        return len(self.indices)

    def _f(self) -> h5py.File:
        if self._file is None:  # opened lazily: one handle per DataLoader worker
            self._file = h5py.File(self.path, "r")
        return self._file

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        f, k = self._f(), int(self.indices[i])
        depth = torch.from_numpy(f["depth"][k].astype(np.float32)).unsqueeze(0)
        if self.segmenter is not None:
            if "rgb" not in f:
                raise DatasetError(
                    f"{self.path} has no RGB for the learned segmenter; collect with rgb=true"
                )
            labels = self.segmenter.labels(torch.from_numpy(f["rgb"][k])).unsqueeze(0)
        else:
            labels = torch.from_numpy(f["semantic"][k].astype(np.int64)).unsqueeze(0)
        poses = torch.from_numpy(f["pose"][k]).unsqueeze(0)
        spatial, semantic = accumulated_projection(depth, self.K, labels, poses, self.cfg)
        return {
            "spatial": spatial[0],
            "semantic": semantic[0],
            "occupancy_target": torch.from_numpy(f["gt_occupancy"][k].astype(np.int64)),
            "semantic_target": torch.from_numpy(f["gt_semantic"][k].astype(np.int64)),
        }
