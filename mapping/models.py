"""L2M's networks: a UNet with a ResNet-18-style encoder, an optional convolutional LSTM at the
bottleneck (thesis figure A.1), the hierarchical occupancy → semantics model (eq. 2.1) and the
ensemble whose variance is the uncertainty (eq. 2.2).

Shapes: inputs (B, T, C, S, S) windows of T steps (T = 1 for single frames); outputs logits of
the same batch and time layout. ``width`` scales every layer: 64 is ResNet-18's (L2M's full
model), the default 8 trains on a CPU.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn
from torch.nn import functional as F
from torch.nn.utils.fusion import fuse_conv_bn_eval


@dataclass
class UNetConfig:
    """Schema of ``model:`` in ``conf/mapping/default.yaml`` (and ``conf/mapping/full_width.yaml``)."""

    width: int = 8  # 4 members ≈ 1.7 M parameters; 64 is L2M's full width (GPU)
    lstm: bool = False
    squeeze_semantic: int = 8  # 1×1 conv channels for the 27-class projection (0: none)
    # an ablation beside the faithful model (not L2M's): each output class's logit gets a
    # learned gain times the observed projection of that class (occupancy: unknown / occupied /
    # free; semantics: the cell's label shares), so what the camera saw reaches the output
    # without passing the UNet; the gains start at 0 (the model is then the faithful one, and
    # ``init=`` from faithful weights starts where they were)
    observed_skip: bool = False


class BasicBlock(nn.Module):
    """ResNet's basic residual block."""

    def __init__(self, cin: int, cout: int, stride: int):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, 1, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, 1, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.skip = None
        if stride != 1 or cin != cout:
            self.skip = nn.Sequential(
                nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        y = self.bn2(self.conv2(y))
        return F.relu(y + (x if self.skip is None else self.skip(x)))


class ResNetEncoder(nn.Module):
    """ResNet-18's layout (stem + 4 stages of 2 blocks) at ``width`` base channels; returns the
    feature maps at strides 1 (stem, no down-sampling for small crops), 2, 4, 8, 16."""

    def __init__(self, cin: int, width: int):
        super().__init__()
        w = width
        self.stem = nn.Sequential(
            nn.Conv2d(cin, w, 3, 1, 1, bias=False), nn.BatchNorm2d(w), nn.ReLU(inplace=True)
        )
        chans = [w, 2 * w, 4 * w, 8 * w]
        stages, prev = [], w
        for c in chans:
            stages.append(nn.Sequential(BasicBlock(prev, c, 2), BasicBlock(c, c, 1)))
            prev = c
        self.stages = nn.ModuleList(stages)
        self.channels = [w] + chans

    def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
        feats = [self.stem(x)]
        for stage in self.stages:
            feats.append(stage(feats[-1]))
        return feats


class ConvLSTMCell(nn.Module):
    """A convolutional LSTM cell. At the bottleneck (4×4 cells for a 64×64 crop) the gates are
    1×1 convolutions: spatial mixing is the encoder's and decoder's job, and 3×3 gates would
    more than double the default ensemble's parameters."""

    def __init__(self, channels: int, kernel: int = 1):
        super().__init__()
        self.gates = nn.Conv2d(2 * channels, 4 * channels, kernel, 1, kernel // 2)

    def forward(self, x: torch.Tensor, state: tuple[torch.Tensor, torch.Tensor] | None):
        h, c = state if state is not None else (torch.zeros_like(x), torch.zeros_like(x))
        i, f, o, g = self.gates(torch.cat([x, h], 1)).chunk(4, 1)
        c = torch.sigmoid(f) * c + torch.sigmoid(i) * torch.tanh(g)
        h = torch.sigmoid(o) * torch.tanh(c)
        return h, (h, c)


class UNet(nn.Module):
    """ResNet-UNet mapping (B, T, cin, S, S) → (B, T, cout, S, S) logits; with ``lstm`` the
    bottleneck features run through a ConvLSTM over the T steps."""

    def __init__(self, cin: int, cout: int, cfg: UNetConfig):
        super().__init__()
        self.encoder = ResNetEncoder(cin, cfg.width)
        ch = self.encoder.channels  # [w, w, 2w, 4w, 8w]
        self.lstm = ConvLSTMCell(ch[-1]) if cfg.lstm else None
        ups = []
        prev = ch[-1]
        for skip in reversed(ch[:-1]):
            ups.append(
                nn.Sequential(
                    nn.Conv2d(prev + skip, skip, 3, 1, 1, bias=False),
                    nn.BatchNorm2d(skip),
                    nn.ReLU(inplace=True),
                )
            )
            prev = skip
        self.ups = nn.ModuleList(ups)
        self.head = nn.Conv2d(prev, cout, 1)

    def forward(self, x: torch.Tensor, state=None, return_state: bool = False):
        b, t = x.shape[:2]
        feats = self.encoder(x.flatten(0, 1))
        bottom = feats[-1]
        if self.lstm is not None:
            seq = bottom.view(b, t, *bottom.shape[1:])
            outs = []
            for k in range(t):
                h, state = self.lstm(seq[:, k], state)
                outs.append(h)
            bottom = torch.stack(outs, 1).flatten(0, 1)
        y = bottom
        for up, skip in zip(self.ups, reversed(feats[:-1]), strict=True):
            y = F.interpolate(y, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            y = up(torch.cat([y, skip], 1))
        out = self.head(y).view(b, t, -1, *x.shape[-2:])
        return (out, state) if return_state else out


class HierarchicalMapper(nn.Module):
    """f = (F^o, F^s) (eq. 2.1): F^o maps the projected occupancy (3 channels) to occupancy over
    the whole crop; F^s maps F^o's probabilities ⊕ the semantic projection (C channels, first
    squeezed by a 1×1 conv: most of the 27 channels are empty in any one crop, and the squeeze
    keeps F^s's first layer small) to C-class semantics."""

    def __init__(self, num_classes: int = 27, cfg: UNetConfig | None = None):
        super().__init__()
        self.cfg = cfg = cfg or UNetConfig()
        self.num_classes = num_classes
        self.occupancy = UNet(3, 3, cfg)
        sq = cfg.squeeze_semantic
        self.squeeze = nn.Conv2d(num_classes, sq, 1) if sq else None
        self.semantic = UNet(3 + (sq or num_classes), num_classes, cfg)
        if cfg.observed_skip:
            self.occupancy_gain = nn.Parameter(torch.zeros(3))
            self.semantic_gain = nn.Parameter(torch.zeros(num_classes))

    def forward(self, spatial: torch.Tensor, semantic: torch.Tensor, states=(None, None)):
        """spatial (B, T, 3, S, S), semantic (B, T, C, S, S) → (occupancy logits, semantic
        logits, states); ``states`` carry the LSTMs across calls (a sliding window)."""
        occ, s_o = self.occupancy(spatial, states[0], return_state=True)
        if self.cfg.observed_skip:
            occ = occ + _skip(self.occupancy_gain, spatial)
        sem_in = semantic
        if self.squeeze is not None:
            sem_in = self.squeeze(semantic.flatten(0, 1)).view(
                *semantic.shape[:2], -1, *semantic.shape[-2:]
            )
        x = torch.cat([occ.softmax(2), sem_in], 2)
        sem, s_s = self.semantic(x, states[1], return_state=True)
        if self.cfg.observed_skip:
            sem = sem + _skip(self.semantic_gain, semantic)
        return occ, sem, (s_o, s_s)


# The skip's gains are stored divided by this: Adam moves a parameter by ≈ lr per step whatever
# its scale, so at lr 1e-3 a plain gain would need thousands of steps — a CPU run's whole budget
# — to reach the logits' scale (a few units); scaled, a few hundred.
SKIP_SCALE = 10.0


def _skip(gain: torch.Tensor, projection: torch.Tensor) -> torch.Tensor:
    """(B, T, K, S, S) logits to add: per class k, ``SKIP_SCALE · gain_k · projection_k``."""
    return (SKIP_SCALE * gain).to(projection.dtype).view(1, 1, -1, 1, 1) * projection


class Ensemble(nn.Module):
    """n independently initialised hierarchical mappers; mean probabilities and per-class
    variance (eq. 2.2)."""

    def __init__(
        self, n: int = 4, num_classes: int = 27, cfg: UNetConfig | None = None, seed: int = 0
    ):
        super().__init__()
        members = []
        for i in range(n):
            torch.manual_seed(seed + i)
            members.append(HierarchicalMapper(num_classes, cfg))
        self.members = nn.ModuleList(members)

    @torch.no_grad()
    def step(self, spatial: torch.Tensor, semantic: torch.Tensor, states: list | None = None):
        """One step (T = 1) of every member with its LSTM states carried: returns the
        :meth:`predict` dict for (B, 3|C, S, S) inputs and the members' new states."""
        states = states or [(None, None)] * len(self.members)
        moments, new = _Moments(), []
        for m, st in zip(self.members, states, strict=True):
            o, s, st = m(spatial.unsqueeze(1), semantic.unsqueeze(1), st)
            # softmax over channels of a channels-last tensor is torch's slow path: copy first
            # (in float32: logits are bfloat16 under ``inference_precision("bf16")``)
            o, s = o[:, 0].float().contiguous(), s[:, 0].float().contiguous()
            moments.add(o.softmax(1), s.softmax(1))
            new.append(st)
        return moments.result(), new

    @property
    def has_lstm(self) -> bool:
        return self.members[0].occupancy.lstm is not None

    @torch.no_grad()
    def predict(self, spatial: torch.Tensor, semantic: torch.Tensor) -> dict[str, torch.Tensor]:
        """Mean occupancy and semantic probabilities and their variances over the members:
        occupancy (B, T, 3, S, S), semantic (B, T, C, S, S), *_var alike."""
        moments = _Moments()
        for m in self.members:
            o, s, _ = m(spatial, semantic)
            moments.add(o.float().softmax(2), s.float().softmax(2))
        return moments.result()

    def for_inference(self) -> Ensemble:
        """Make this ensemble fast for inference, in place: eval mode, every BatchNorm folded
        into the convolution before it, weights in channels-last layout (oneDNN's fast path on
        CPUs). Outputs equal the plain model's to float rounding; the state dict changes (no
        BatchNorm entries), so save checkpoints before, never after."""
        return prepare_for_inference(self)


class _Moments:
    """Running mean and (population) variance of the members' probabilities, accumulated one
    member at a time by Welford's update (no (n, B, …) stack — ``Tensor.var`` over a leading
    dim is slow on CPU — and exact zeros for identical members)."""

    def __init__(self):
        self.n, self.stats = 0, None

    def add(self, occupancy: torch.Tensor, semantic: torch.Tensor) -> None:
        self.n += 1
        pair = (occupancy, semantic)
        if self.stats is None:
            self.stats = [
                (p.clone(memory_format=torch.contiguous_format), torch.zeros_like(p)) for p in pair
            ]
            return
        for (mean, m2), p in zip(self.stats, pair, strict=True):
            delta = p - mean
            mean.add_(delta, alpha=1.0 / self.n)
            m2.addcmul_(delta, p - mean)

    def result(self) -> dict[str, torch.Tensor]:
        out = {}
        for name, (mean, m2) in zip(("occupancy", "semantic"), self.stats, strict=True):
            out[name] = mean
            out[name + "_var"] = (m2 / self.n).clamp_min_(0).contiguous()
        return out


PRECISIONS = ("fp32", "bf16")


def inference_precision(precision: str):
    """The context networks run in at inference: ``fp32`` (exact, the default) or ``bf16``
    (bfloat16 autocast on the CPU: convolutions on AMX / AVX-512-BF16 units, 1.8× faster for
    the 4-member ensemble on this project's CPU; outputs differ from fp32 in the low bits —
    see docs/mapping.md for what it changes in F1). :meth:`Ensemble.step` / ``predict`` return
    float32 either way; LSTM states may come back in bfloat16."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision={precision!r}: use one of {', '.join(PRECISIONS)}")
    return torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16")


def prepare_for_inference(module: nn.Module) -> nn.Module:
    """In place: eval mode, every BatchNorm folded (:func:`fold_batchnorm`), channels-last."""
    fold_batchnorm(module.eval())
    return module.to(memory_format=torch.channels_last)


def fold_batchnorm(module: nn.Module) -> nn.Module:
    """Fold (in place) each eval-mode BatchNorm2d into the Conv2d it follows — in a Sequential,
    or a :class:`BasicBlock`'s conv/bn pairs — and put an Identity in its place."""
    if isinstance(module, BasicBlock):
        for conv, bn in (("conv1", "bn1"), ("conv2", "bn2")):
            fused = fuse_conv_bn_eval(getattr(module, conv).eval(), getattr(module, bn).eval())
            setattr(module, conv, fused)
            setattr(module, bn, nn.Identity())
    if isinstance(module, nn.Sequential):
        items = list(module)
        for k in range(len(items) - 1):
            if isinstance(items[k], nn.Conv2d) and isinstance(items[k + 1], nn.BatchNorm2d):
                module[k] = fuse_conv_bn_eval(items[k].eval(), items[k + 1].eval())
                module[k + 1] = nn.Identity()
    for child in module.children():
        fold_batchnorm(child)
    return module


def count_parameters(module: nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())
