"""Map sources: where an agent's maps come from. One interface, one class per method.

The evaluation engine (:mod:`policy.engine`) holds a batch of agents; a map source keeps their
maps. Each step it gets the observations of the agents still running (``step``), and each agent
reads its own views (``view``): μ (C, H, W) class probabilities on the semantic grid, σ their
standard deviation (or None), the free space the planner may use, and the cells never observed
(or None), and what the agent itself observed (obstacles, label points). A source also builds the agent that suits its maps (``agent``): the oracle plans on
the true, finer navigation grid; projection-only maps explore frontiers.

    L2MMaps          the L2M ensemble online (mapping.online.OnlineMapper) — the thesis's method
    PerfectMaps      L2M with a perfect predictor: the ground truth's crop at the pose in the
                     ensemble's place (same windows, registration, fusion; σ = 0) — its ceiling
    ProjectionMaps   the depth/label projection alone, no prediction — the frontier baseline
    TrueMaps         the ground-truth semantic map and navigation grid — the oracle baseline

Adding a method = adding a class with these six methods, a ``name`` and a ``from_config``,
decorated with :func:`register`: the evaluation, the benchmarks and the report find methods in
:data:`SOURCES` by name and ask the class what it needs (``observes``: whether it builds maps
from the agent's observations — labels, and RGB for a learned segmenter —, ``needs_ensemble``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import torch

from mapping.evidence import check_prediction_points
from mapping.online import OnlineMapper
from mapping.projection import OCCUPIED, ProjectionConfig
from mjnav.categories import CATEGORY_ID, FREE_SPACE, NUM_CATEGORIES, VOID, occupancy_crop
from mjnav.geometry import GridFrame
from policy.agent import AgentConfig, MapView, MultiObjectAgent

# L2M's μ where the agent observed labelled points: the prediction weighs as this many points —
# about what one 128 × 128 frame (79° field of view) puts in a cell of a 0.5 m tall object 5 m
# away (estimated from the geometry, not measured); one look from closer outweighs it
PREDICTION_POINTS = 10.0


@dataclass
class HouseTruth:
    """A house's ground truth, shared by its episodes: the semantic grid as one-hot μ (with every
    object's footprint in its class, also where another object covers it from above), the
    navigation grid (where the agent's centre fits, on its finer frame) and the semantic grid's
    free space. The oracle plans on it; videos show it beside the prediction."""

    frame: GridFrame  # the semantic grid (the agents' global maps use it too)
    mu: np.ndarray  # (C, H, W) float32 one-hot
    nav_free: np.ndarray  # (H', W') bool, already inflated by the agent's radius
    nav_frame: GridFrame
    map_free: np.ndarray  # (H, W) bool free space on ``frame``
    # (H, W) bool: where the agent's centre fits, on ``frame`` — a cell holding a navigable cell
    # of the finer navigation grid (None where the grids do not nest)
    map_passable: np.ndarray | None = None
    # (H', W') bool: free space on ``nav_frame`` (``map_free`` at the finer cells, with every
    # navigable cell): distances to objects are measured through it; None where grids do not nest
    nav_space: np.ndarray | None = None
    # (H, W) uint8: the bundle's top-down semantic grid on ``frame`` (the training labels' crops
    # come from it: mjnav.datagen.semantic_crop)
    semantic: np.ndarray | None = None

    @classmethod
    def from_bundle(cls, bundle) -> HouseTruth:
        """From a scene bundle's grids (``semantic`` + ``sem_spec``, ``navigation`` +
        ``nav_spec``; its frames are :class:`~mjnav.geometry.GridFrame`)."""
        sem = bundle.semantic
        mu = np.zeros((NUM_CATEGORIES, *sem.shape), np.float32)
        rows, cols = np.indices(sem.shape)
        mu[sem, rows, cols] = 1.0
        # every object's footprint too: the top-down grid shows the topmost category only, and
        # a chair under a table is still an instance the task counts
        frame = bundle.sem_spec
        for obj in bundle.objects.values():
            cat = CATEGORY_ID.get(obj["category"])
            if cat is None or obj["category"] in ("structure", "free-space", "void"):
                continue
            lo = frame.to_cell(np.asarray(obj["bbox_min"][:2]))
            hi = frame.to_cell(np.asarray(obj["bbox_max"][:2]))
            r0, c0 = np.maximum(lo, 0)
            r1, c1 = np.minimum(hi + 1, frame.shape)
            # the box's cells some object covers (not the floor a box corner spans)
            mu[cat, r0:r1, c0:c1] = np.maximum(
                mu[cat, r0:r1, c0:c1], sem[r0:r1, c0:c1] != FREE_SPACE
            )
        nav = bundle.navigation.astype(bool)
        free = sem == FREE_SPACE
        space = None
        if (passable_ := pooled(nav, bundle.nav_spec, bundle.sem_spec)) is not None:
            k = int(round(bundle.sem_spec.cell_m / bundle.nav_spec.cell_m))  # they nest
            up = np.repeat(np.repeat(free, k, 0), k, 1)
            if up.shape[0] >= nav.shape[0] and up.shape[1] >= nav.shape[1]:
                space = up[: nav.shape[0], : nav.shape[1]] | nav
        return cls(bundle.sem_spec, mu, nav, bundle.nav_spec, free, passable_, space, sem)


def pooled(fine: np.ndarray, fine_frame: GridFrame, frame: GridFrame) -> np.ndarray | None:
    """A bool grid on a finer frame pooled onto ``frame`` (a cell is True where any of its
    sub-cells is); None unless the finer cells nest in ``frame``'s (same origin, k × k each)."""
    k = frame.cell_m / fine_frame.cell_m
    h, w = frame.shape
    if (
        abs(k - round(k)) > 1e-6
        or not np.allclose(frame.origin, fine_frame.origin)
        or fine.shape[0] < h * round(k)
        or fine.shape[1] < w * round(k)
    ):
        return None
    k = int(round(k))
    return fine[: h * k, : w * k].reshape(h, k, w, k).any(axis=(1, 3))


SOURCES: dict[str, type[MapSource]] = {}  # method name → its map source class (register)


def register(cls: type[MapSource]) -> type[MapSource]:
    """Class decorator: ``cls`` is the map source of the method ``cls.name``."""
    if cls.name in SOURCES and SOURCES[cls.name] is not cls:
        raise ValueError(f"map source {cls.name!r} is registered twice")
    SOURCES[cls.name] = cls
    return cls


def source_class(method: str) -> type[MapSource]:
    """The registered map source of ``method``; ValueError naming the choices."""
    if method not in SOURCES:
        raise ValueError(f"method={method!r}: use one of {', '.join(SOURCES)}")
    return SOURCES[method]


class MapSource:
    """The interface (see the module docstring). ``capacity``: agents held at once; agent ``i``
    is a row 0..capacity-1, re-used by the next episode after ``reset``."""

    name = "base"
    modalities: tuple[str, ...] = ()  # sensors needed beyond depth and labels ("rgb")
    observes = True  # maps built from the agent's observations (labels, its own stop's evidence)
    needs_ensemble = False  # reads an ensemble's checkpoints (``checkpoints=``)

    @classmethod
    def from_config(cls, cfg, camera_height_m: float) -> MapSource:
        """The source for an evaluation's settings (``policy.evaluation.EvaluationConfig``:
        its segmentation, segmenter, checkpoints, …), its models loaded."""
        raise NotImplementedError

    def open(self, capacity: int, K: np.ndarray) -> None:
        raise NotImplementedError

    def reset(self, i: int, truth: HouseTruth) -> None:
        raise NotImplementedError

    def step(self, agents: list[int], obs: dict[str, np.ndarray], poses: np.ndarray) -> None:
        """One step of ``agents``: ``obs`` rows in the same order (depth (A, H, W) m, semantic
        (A, H, W) ids, rgb (A, H, W, 3) when asked), ``poses`` (A, 3) world x, y, yaw."""
        raise NotImplementedError

    def view(self, i: int, sigma: bool) -> MapView:
        raise NotImplementedError

    def copy(self, src: int, dst: int) -> None:
        """Row ``dst`` takes row ``src``'s maps: fed the same observations from here on, it
        gives the same views (the engine runs an episode's two stop modes as one until they
        part, then copies)."""
        raise NotImplementedError

    def agent(self, targets: list[int], truth: HouseTruth, cfg: AgentConfig) -> MultiObjectAgent:
        """A new episode's agent: plans on its own free-space map (updated from the views),
        everything unknown is free at first."""
        cfg = replace(cfg, planner=replace(cfg.planner, cell_m=truth.frame.cell_m))
        free = np.ones(truth.frame.shape, bool)
        return MultiObjectAgent(targets, truth.frame, free, truth.frame, cfg)


def _segmenter(cfg):
    """The evaluation's segmenter (None for the simulator's labels), ready for inference."""
    from mapping.train import segmenter_for

    segmenter = segmenter_for(cfg.segmentation, cfg.segmenter, cfg.segmenter_min_confidence)
    if segmenter is not None:
        segmenter.for_inference()  # BatchNorm folded, channels-last (same labels, faster)
    return segmenter


def _online_kw(cfg, camera_height_m: float) -> dict:
    """What every online source takes from the settings: projection, segmenter, schedule."""
    return {
        "proj": ProjectionConfig(camera_height_m=camera_height_m),
        "segmenter": _segmenter(cfg),
        "predict_every": cfg.predict_every,
        "precision": cfg.precision,
    }


class _OnlineMaps(MapSource):
    """Maps built online from the agents' observations (:class:`~mapping.online.OnlineMapper`)."""

    def __init__(
        self,
        proj: ProjectionConfig,
        ensemble=None,
        segmenter: torch.nn.Module | None = None,
        predict_every: int = 1,
        precision: str = "fp32",
        prediction_points: float | None = None,
        predictor=None,
    ):
        self.proj, self.ensemble, self.segmenter = proj, ensemble, segmenter
        self.predictor = predictor  # mapping.online.Predictor in the ensemble's place, or None
        self.predict_every, self.precision = predict_every, precision
        # where the agent observed labelled points, μ is revised by them, the map's μ weighted
        # as this many points (mapping.online.OnlineMapper.mu); None: μ as fused
        check_prediction_points(prediction_points)  # fail at construction, not at open
        self.prediction_points = prediction_points
        self.modalities = ("rgb",) if segmenter is not None else ()
        self.mapper: OnlineMapper | None = None

    def open(self, capacity: int, K: np.ndarray) -> None:
        self.mapper = OnlineMapper(
            capacity,
            K,
            self.proj,
            self.ensemble,
            segmenter=self.segmenter,
            predict_every=self.predict_every,
            precision=self.precision,
            prediction_points=self.prediction_points,
            predictor=self.predictor,
        )

    def reset(self, i: int, truth: HouseTruth) -> None:
        self.mapper.reset(i, tuple(truth.frame.origin), truth.frame.shape)

    def copy(self, src: int, dst: int) -> None:
        self.mapper.copy_row(src, dst)

    def step(self, agents, obs, poses) -> None:
        labels = self.mapper.labels(obs.get("rgb"), obs["semantic"])
        self.mapper.step(agents, obs["depth"], labels, poses)

    def view(self, i: int, sigma: bool) -> MapView:
        gm, seen = self.mapper.maps[i], self.mapper.counts[i]
        return MapView(
            mu=self.mapper.mu(i).numpy(),
            sigma=gm.uncertainty[0].clamp(min=0).sqrt().numpy() if sigma else None,
            occupancy=gm.occupancy[0, OCCUPIED].numpy(),
            obstacles=seen.obstacles().numpy(),
            unknown=(~seen.observed()).numpy(),
            labels=seen.label_counts(recent=True).numpy(),
        )


@register
class L2MMaps(_OnlineMaps):
    """The L2M ensemble's predictions, registered into each agent's global map (thesis 2.3).
    ``prediction_points`` (default 10): where the agent observed labelled points, μ is revised
    by them, the prediction weighted as that many points — what the agent saw counts, whatever
    the ensemble makes of it (None: μ is the fused prediction alone, as in the thesis)."""

    name = "l2m"
    needs_ensemble = True

    @classmethod
    def from_config(cls, cfg, camera_height_m):
        from mapping.evaluate import load_ensemble

        ensemble = load_ensemble(cfg.checkpoints, cfg.model)
        kw = _online_kw(cfg, camera_height_m)
        return cls(ensemble, kw.pop("proj"), prediction_points=cfg.prediction_points, **kw)

    def __init__(
        self,
        ensemble,
        proj: ProjectionConfig,
        segmenter=None,
        prediction_points: float | None = PREDICTION_POINTS,
        **kw,
    ):
        if ensemble is None:
            raise ValueError("L2MMaps needs an ensemble (ProjectionMaps is the map without one)")
        super().__init__(proj, ensemble, segmenter, prediction_points=prediction_points, **kw)


@register
class PerfectMaps(_OnlineMaps):
    """L2M with a perfect predictor: at the steps the ensemble would predict, the ground truth's
    egocentric crop at the agent's pose (the training labels' definition,
    :func:`mjnav.datagen.semantic_crop`, and its spatial classes) takes the ensemble's output —
    one-hot, σ = 0 — registered and fused into the global maps exactly as L2M's. Everything
    else (the segmenter's labels, the revision of μ by them, the agent, the stop) is L2M's: the
    row bounds what any predictor of L2M's 64 × 64 crop could add in this architecture."""

    name = "l2m_perfect"

    @classmethod
    def from_config(cls, cfg, camera_height_m):
        kw = _online_kw(cfg, camera_height_m)
        return cls(kw.pop("proj"), prediction_points=cfg.prediction_points, **kw)

    def __init__(
        self,
        proj: ProjectionConfig,
        segmenter=None,
        prediction_points: float | None = PREDICTION_POINTS,
        **kw,
    ):
        super().__init__(
            proj, None, segmenter, prediction_points=prediction_points, predictor=self.crops, **kw
        )
        self.truths: list[HouseTruth | None] = []

    def open(self, capacity: int, K: np.ndarray) -> None:
        self.truths = [None] * capacity
        super().open(capacity, K)

    def reset(self, i: int, truth: HouseTruth) -> None:
        if truth.semantic is None:
            raise ValueError("PerfectMaps needs the house's semantic grid (HouseTruth.semantic)")
        self.truths[i] = truth
        super().reset(i, truth)

    def copy(self, src: int, dst: int) -> None:
        self.truths[dst] = self.truths[src]
        super().copy(src, dst)

    def crop(self, i: int, pose: np.ndarray, proj: ProjectionConfig) -> np.ndarray:
        """(S, S) ground-truth categories around ``pose`` in agent ``i``'s house."""
        t = self.truths[i]
        return t.frame.egocentric_crop(t.semantic, pose, proj.size, proj.cell_m, VOID)

    def crops(self, agents: list[int], poses: torch.Tensor, proj: ProjectionConfig):
        """The predictor (:class:`mapping.online.Predictor`): one-hot spatial classes and
        categories of each agent's ground-truth crop."""
        sem = np.stack([self.crop(i, p, proj) for i, p in zip(agents, poses.numpy(), strict=True)])
        sem = torch.as_tensor(sem.astype(np.int64))
        occ = torch.as_tensor(occupancy_crop(sem.numpy()).astype(np.int64))
        one_hot = torch.nn.functional.one_hot
        return (
            one_hot(occ, 3).permute(0, 3, 1, 2).float(),
            one_hot(sem, proj.num_classes).permute(0, 3, 1, 2).float(),
        )


@register
class ProjectionMaps(_OnlineMaps):
    """The projection alone (no prediction beyond the field of view); the agent explores the
    nearest frontier until a target is seen (the frontier baseline)."""

    name = "frontier"

    @classmethod
    def from_config(cls, cfg, camera_height_m):
        kw = _online_kw(cfg, camera_height_m)
        return cls(kw.pop("proj"), **kw)

    def __init__(self, proj: ProjectionConfig, segmenter=None, **kw):
        super().__init__(proj, None, segmenter, **kw)

    def agent(self, targets, truth, cfg):
        return super().agent(targets, truth, replace(cfg, strategy="frontier"))


@register
class TrueMaps(MapSource):
    """The ground-truth map: μ one-hot, σ = 0, the true (inflated, finer) navigation grid."""

    name = "oracle"
    observes = False

    @classmethod
    def from_config(cls, cfg, camera_height_m):
        return cls()

    def open(self, capacity: int, K: np.ndarray) -> None:
        self.truths: list[HouseTruth | None] = [None] * capacity

    def reset(self, i: int, truth: HouseTruth) -> None:
        self.truths[i] = truth

    def step(self, agents, obs, poses) -> None:
        pass

    def copy(self, src: int, dst: int) -> None:
        self.truths[dst] = self.truths[src]

    def view(self, i: int, sigma: bool) -> MapView:
        t = self.truths[i]
        return MapView(t.mu, np.zeros_like(t.mu) if sigma else None)

    def agent(self, targets, truth, cfg):
        # the navigation grid already holds where the agent's centre fits (at cell centres):
        # shrunk by one cell, for where in its cell the centre may be
        nav_cell = truth.nav_frame.cell_m
        planner = replace(cfg.planner, cell_m=nav_cell, agent_radius_m=nav_cell)
        agent = MultiObjectAgent(
            targets, truth.frame, truth.nav_free, truth.nav_frame, replace(cfg, planner=planner)
        )
        agent.map_free, agent.map_passable = truth.map_free, truth.map_passable
        agent.space = truth.nav_space
        return agent
