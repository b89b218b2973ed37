"""The mapper online: the L2M ensemble run along B agents' trajectories, one step at a time, its
egocentric predictions registered into each agent's global maps (eq. 2.5).

Steps are grouped in windows of ``window`` steps exactly as in training (thesis table A.2,
episode length 10): at step k of a window the input is the projection accumulated over the
window's steps 0..k and the LSTM state is the one carried from the window's first step; both
restart with the next window. The global maps keep the memory across windows.

Without an ensemble (``ensemble=None``) the maps hold the projection alone — the frontier
baseline's map, with no prediction beyond what the camera saw. A ``predictor`` takes the
ensemble's place with crops of its own at the same steps, registered and fused the same way, σ
= 0 — the ground truth's crop at the pose bounds what any predictor can add
(:class:`policy.maps.PerfectMaps`).

All agents of a step are processed together: one back-projection, one re-binning of every
window's points (:func:`~mapping.projection.projection_of_windows`), one ensemble call and one
registration into the global maps (:func:`~mapping.global_map.update_many`). With
``predict_every`` = k > 1 the ensemble predicts on the accumulated window only every k-th step
(and on a window's last step); the steps between only add their points to the window.
"""

from __future__ import annotations

import copy
from typing import Protocol

import torch

from mapping.evidence import ObservationCounts, RevisedMu, check_prediction_points
from mapping.global_map import GlobalMaps, update_many
from mapping.models import Ensemble, inference_precision
from mapping.projection import (
    UNKNOWN,
    ProjectionConfig,
    projection_of_windows,
    visible_points,
)


class Predictor(Protocol):
    """What takes the ensemble's place (``OnlineMapper(predictor=…)``): for the agents (batch
    indices) predicting this step and their poses (A, 3), egocentric crops of spatial-class
    probabilities (A, 3, S, S) and class probabilities (A, C, S, S) as :mod:`mapping.projection`
    lays crops out (``proj.size``, ``proj.cell_m``)."""

    def __call__(
        self, agents: list[int], poses: torch.Tensor, proj: ProjectionConfig
    ) -> tuple[torch.Tensor, torch.Tensor]: ...


def _map_tree(fn, tree):
    """``fn`` applied to every tensor of nested (tuples, lists, dicts of) tensors; None stays."""
    if tree is None:
        return None
    if isinstance(tree, torch.Tensor):
        return fn(tree)
    if isinstance(tree, dict):
        return {k: _map_tree(fn, v) for k, v in tree.items()}
    return type(tree)(_map_tree(fn, t) for t in tree)


def _rows(tree, idx: torch.Tensor):
    """Select batch rows of nested tensors."""
    return _map_tree(lambda t: t[idx], tree)


def _as_float(tree):
    """Nested tensors with the floating ones in float32 (bf16 inference hands back bfloat16
    LSTM states)."""
    return _map_tree(lambda t: t.float() if t.is_floating_point() else t, tree)


def _put_rows(dst, src, idx: torch.Tensor, batch: int):
    """Write ``src``'s rows into ``dst`` at ``idx`` (allocating zeros for a None ``dst``)."""
    if src is None:
        return dst
    if isinstance(src, torch.Tensor):
        if dst is None:
            dst = torch.zeros((batch, *src.shape[1:]), dtype=src.dtype)
        dst[idx] = src
        return dst
    dst = dst if dst is not None else [None] * len(src)
    return type(src)(_put_rows(d, s, idx, batch) for d, s in zip(dst, src, strict=True))


def _cat(trees: list):
    """Concatenate nested (tuples of) tensors along the batch; None stays None."""
    first = trees[0]
    if first is None:
        return None
    if isinstance(first, torch.Tensor):
        return torch.cat(trees)
    if isinstance(first, dict):
        return {k: _cat([t[k] for t in trees]) for k in first}
    return type(first)(_cat(list(parts)) for parts in zip(*trees, strict=True))


def fixed_batches(fn, rows: int, micro: int, *args):
    """``fn(*args)`` computed in batches of exactly ``micro`` rows (the last one padded with
    copies of its final row, the padding dropped): every row's result is then the same however
    many rows come together — oneDNN picks its kernels by batch size, and those differ in the
    last bits (batch 1 always did here). ``args``: nested tensors with ``rows`` leading rows or
    None; ``fn`` returns such a tree."""
    outs = []
    for lo in range(0, rows, micro):
        idx = torch.arange(lo, min(lo + micro, rows))
        idx = torch.cat([idx, idx[-1:].expand(micro - len(idx))])
        out = fn(*(_rows(a, idx) for a in args))
        outs.append(_rows(out, torch.arange(min(micro, rows - lo))))
    return _cat(outs)


def _zero_rows(tree, i: int) -> None:
    _map_tree(lambda t: t.__setitem__(i, 0), tree)


def _copy_row(tree, src: int, dst: int) -> None:
    _map_tree(lambda t: t.__setitem__(dst, t[src]), tree)


class OnlineMapper:
    """Global maps of ``batch`` agents, updated from each step's depth, labels and pose."""

    def __init__(
        self,
        batch: int,
        K,
        proj: ProjectionConfig,
        ensemble: Ensemble | None = None,
        window: int = 10,
        segmenter: torch.nn.Module | None = None,
        predict_every: int = 1,
        micro_batch: int = 8,
        evidence_range_m: float = 4.0,
        precision: str = "fp32",
        prediction_points: float | None = None,
        predictor: Predictor | None = None,
    ):
        if predict_every < 1:
            raise ValueError(f"mapping.predict_every={predict_every} must be >= 1")
        inference_precision(precision)  # refuses an unknown name now, not at the first step
        self.precision = precision
        if ensemble is not None and predictor is not None:
            raise ValueError("OnlineMapper: an ensemble or a predictor, not both")
        self.batch, self.proj, self.ensemble, self.window = batch, proj, ensemble, window
        self.predictor = predictor
        self.predict_every, self.micro_batch = predict_every, micro_batch
        self._steps = [0] * batch  # steps of each agent's episode so far
        self.K = torch.as_tensor(K, dtype=torch.float32)
        self.segmenter = segmenter
        self.maps: list[GlobalMaps | None] = [None] * batch
        # what each agent observed itself, point by point (mapping.evidence), within this range
        self.counts: list[ObservationCounts | None] = [None] * batch
        self.evidence_range_m = evidence_range_m
        # per agent, the window's steps so far: (visible points, their labels, pose)
        self._frames: list[list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]] = [
            [] for _ in range(batch)
        ]
        # where the agent observed labelled points, μ revised by them (mapping.evidence
        # .with_observed_labels, the prediction weighted as this many points); None: as fused
        check_prediction_points(prediction_points)  # fail at the start
        self.prediction_points = prediction_points
        self._revised: list[RevisedMu | None] = [None] * batch
        self.states = None  # per member (occupancy, semantic) LSTM states, rows = agents
        self.last: dict[str, torch.Tensor] = {}  # the latest egocentric predictions, rows = agents

    def reset(self, i: int, origin: tuple[float, float], shape: tuple[int, int]) -> None:
        """Agent ``i`` starts a new episode on a global grid at ``origin`` of ``shape`` cells."""
        n = self.proj.num_classes
        self.maps[i] = GlobalMaps(1, n, shape, origin, self.proj.cell_m)
        self.counts[i] = ObservationCounts(
            shape, origin, self.proj, self.evidence_range_m, recent=self.window
        )
        self._frames[i] = []
        self._steps[i] = 0
        if self.prediction_points is not None:
            self._revised[i] = RevisedMu(self.prediction_points)
        _zero_rows(self.states, i)

    def copy_row(self, src: int, dst: int) -> None:
        """Agent ``dst`` takes agent ``src``'s whole state (global maps, observation counts,
        the window's frames, LSTM states, revised μ, step count): fed the same observations,
        it goes on exactly as ``src`` would."""
        self.maps[dst] = copy.deepcopy(self.maps[src])
        self.counts[dst] = copy.deepcopy(self.counts[src])
        self._frames[dst] = copy.deepcopy(self._frames[src])
        self._steps[dst] = self._steps[src]
        self._revised[dst] = copy.deepcopy(self._revised[src])
        _copy_row(self.states, src, dst)

    def mu(self, i: int) -> torch.Tensor:
        """Agent ``i``'s class probabilities (C, H, W): the fused map, revised by the labels it
        observed where ``prediction_points`` is set (kept up to date cell-box by cell-box: only
        the cells the latest steps changed are revised again). A view: later steps change it."""
        fused = self.maps[i].semantic[0]
        if self._revised[i] is None:
            return fused
        return self._revised[i].get(fused, self.counts[i])

    def labels(self, rgb, semantic):
        """The label images the projection uses: the segmenter's from RGB, or the given ones."""
        if self.segmenter is None:
            return torch.as_tensor(semantic).long()
        rgb = torch.as_tensor(rgb)
        with torch.no_grad(), inference_precision(self.precision):
            return fixed_batches(self.segmenter.labels, len(rgb), self.micro_batch, rgb)

    def _predicts(self, i: int) -> bool:
        """Whether agent ``i``'s ensemble predicts at its current step: every step at
        ``predict_every=1`` (the thesis); else every k-th step of a window, the window's last
        step (so every observation reaches the global map) and an episode's first step."""
        k, t = self.predict_every, len(self._frames[i]) - 1
        return k == 1 or self._steps[i] == 0 or t % k == k - 1 or t == self.window - 1

    def step(self, agents: list[int], depth, labels, poses) -> None:
        """One step of ``agents`` (indices into the batch): depth (A, H, W) m, labels (A, H, W)
        category ids, poses (A, 3); updates their observation counts and global maps (with
        ``predict_every`` > 1, only the agents whose ensemble predicts this step)."""
        if not agents:
            return
        depth = torch.as_tensor(depth, dtype=torch.float32)
        labels = torch.as_tensor(labels).long()
        poses = torch.as_tensor(poses, dtype=torch.float32)
        # each frame is back-projected once; the window's points are re-binned every step
        visible = visible_points(depth, self.K, labels, self.proj)
        for j, i in enumerate(agents):
            if len(self._frames[i]) == self.window:  # a new window: accumulation and LSTM restart
                self._frames[i] = []
                _zero_rows(self.states, i)
            self._frames[i].append((*visible[j], poses[j]))
            box = self.counts[i].add(*visible[j], poses[j])
            if self._revised[i] is not None:
                self._revised[i].mark(box)
        predicts = self.ensemble is not None or self.predictor is not None
        rows = [j for j, i in enumerate(agents) if not predicts or self._predicts(i)]
        for i in agents:
            self._steps[i] += 1
        if not rows:
            return
        agents = [agents[j] for j in rows]
        poses = poses[rows]
        spatial, semantic = projection_of_windows([self._frames[i] for i in agents], self.proj)
        observed = spatial[:, UNKNOWN] < 0.5
        if self.ensemble is not None:
            idx = torch.as_tensor(agents)
            states = None if self.states is None else [_rows(s, idx) for s in self.states]
            with inference_precision(self.precision):
                out, new = _as_float(
                    fixed_batches(
                        lambda sp, se, st: self.ensemble.step(sp, se, st),
                        len(agents),
                        self.micro_batch,
                        spatial,
                        semantic,
                        states,
                    )
                )
            if self.ensemble.has_lstm:
                self.states = [
                    _put_rows(None if self.states is None else self.states[m], s, idx, self.batch)
                    for m, s in enumerate(new)
                ]
            occ, sem, var = out["occupancy"], out["semantic"], out["semantic_var"]
        elif self.predictor is not None:
            occ, sem = self.predictor(agents, poses, self.proj)
            var = torch.zeros_like(sem)
        else:  # the projection alone: uniform (no evidence) where nothing was observed; one
            # observation of a class gives it ≈ 0.5 (several agreeing ones are needed to pass the
            # stop threshold: a single mislabelled frame should not stop the agent)
            n = semantic.shape[1]
            obs = observed.unsqueeze(1)
            occ = torch.where(obs, 0.9 * spatial + 0.1 / 3, torch.full_like(spatial, 1 / 3))
            sem = torch.where(
                obs & (semantic.sum(1, keepdim=True) > 0), 0.5 * semantic + 0.5 / n, 1 / n
            )
            var = torch.zeros_like(sem)
        self.last = {
            "agents": agents,
            "spatial": spatial,
            "semantic_in": semantic,
            "occupancy": occ,
            "semantic": sem,
            "variance": var,
        }
        boxes = update_many([self.maps[i] for i in agents], poses, occ, sem, var, observed)
        for i, box in zip(agents, boxes, strict=True):
            if self._revised[i] is not None:
                self._revised[i].mark(box)
