"""Networks: PoseNet, the four inertial-odometry backbones, the multi-sensor fusion module.

Inputs are dicts of (B, C, L) float tensors at 200 Hz, one entry per sensor stream
(:data:`STREAM_CHANNELS`); what the channels hold and in which frame is fixed by
:mod:`mario_fg.nets.features`. Normalisation layers are GroupNorm (per sample) rather than
BatchNorm: identical in training and inference, exact under DDP, batch-size independent.

Outputs (dict):
* TLIO / EqNIO: ``mean`` (B,3) displacement (m) over the window in the heading frame of the
  state before the window, ``logstd`` (B,3) log sigma (m); EqNIO adds ``yaw`` (B,), the
  canonical frame, in which ``logstd`` is diagonal.
* RoNIN: ``mean`` (B,3) velocity (m/s) at the window's last sample in its heading frame.
* AirIO: ``mean`` (B,T',3) body-frame velocity (m/s) at samples 0, 9, 18, ... of the window.
* PoseNet: ``pos`` (B,L,9,3) joint positions (m), ``rot6d`` (B,L,9,6) (see ``features``); the gait
  PoseNet adds ``contact`` (B,L,2) foot-contact logits and ``foot_vel`` (B,L,2,3) m/s.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from mario_fg.nets.config import ARCHS, FUSIONS, N_JOINTS, POSE_IN_CHANNELS, SENSOR_SETS, ModelConfig, stream_channels
from mario_fg.nets.rotations import matrix_to_6d, rotate_xy, sixd_to_matrix

__all__ = ["ARCHS", "FUSIONS", "SENSOR_SETS", "EqNIO", "IONet", "ModelConfig", "PoseNet", "PoseNetV1", "build_model", "init_from_base", "make_posenet", "posenet_submodule", "stream_channels"]

def _groups(c: int) -> int:
    return 4 if c % 4 == 0 else 1


class CausalConv1d(nn.Conv1d):
    """Conv1d padded on the left only: output t depends on inputs <= t."""

    def __init__(self, cin: int, cout: int, kernel: int, dilation: int = 1) -> None:
        super().__init__(cin, cout, kernel, dilation=dilation)
        self.left = (kernel - 1) * dilation

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return super().forward(F.pad(x, (self.left, 0)))


class CausalEncoder(nn.Module):
    """Small causal temporal CNN for one stream: (B,C,L) -> (B,E,L), receptive field 13 samples."""

    def __init__(self, cin: int, cout: int) -> None:
        super().__init__()
        self.net = nn.Sequential(CausalConv1d(cin, cout, 5), nn.GELU(), CausalConv1d(cout, cout, 5, dilation=2), nn.GELU())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


# ----------------------------------------------------------------------------------- PoseNet
class TemporalEncoder(nn.Module):
    """Causal dilated CNN at 1/``DOWN`` of the input rate: (B,C,L) -> (B,H,ceil(L/4)).

    A causal stride-4 stem (step j sees input samples 4j-3 .. 4j), then kernel-5 convolutions with
    dilations 1, 2, 4, 8 (GELU, residual). Receptive field 4 * (1 + 4 * 15) = 244 input samples
    (1.22 s at 200 Hz): longer than a stride (two steps, about 1.1 s at 1.85 steps/s), so every
    output sees a whole gait cycle.
    """

    DOWN = 4
    DILATIONS = (1, 2, 4, 8)

    def __init__(self, cin: int, hidden: int) -> None:
        super().__init__()
        self.inp = nn.Conv1d(cin, hidden, self.DOWN, stride=self.DOWN)
        self.convs = nn.ModuleList(CausalConv1d(hidden, hidden, 5, dilation=d) for d in self.DILATIONS)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        n = x.shape[-1]
        h = self.inp(F.pad(x, (self.DOWN - 1, (-(n + self.DOWN - 1)) % self.DOWN)))
        for conv in self.convs:
            h = h + F.gelu(conv(h))
        return h


class PoseNet(nn.Module):
    """Gait-aware PoseNet: dilated causal CNN and GRU at 50 Hz (receptive field of the CNN 244
    samples), heads held over the 4 samples of each step (causal). Heads per 200 Hz sample: 9 joint
    positions relative to the device in H(t) (m), foot contact logits (left, right foot), each foot's
    velocity relative to the device in H(t) (m/s, the stance-leg cue of :mod:`mario_fg.graph.gait`),
    then a second GRU on [features, positions] -> 9 joint rotations (6D). Every head is used:
    positions, contact and foot velocity by the gait cues, rotations, contact and foot velocity by
    the fusion's pose stream.
    """

    out_channels = N_JOINTS * 6 + 2 + 6

    arch = "gait"

    def __init__(self, hidden: int = 48) -> None:
        super().__init__()
        self.enc = TemporalEncoder(POSE_IN_CHANNELS, hidden)
        self.gru = nn.GRU(hidden, hidden, batch_first=True)
        self.head_pos = nn.Linear(hidden, N_JOINTS * 3)
        self.head_gait = nn.Linear(hidden, 2 + 6)
        self.gru_rot = nn.GRU(hidden + N_JOINTS * 3, hidden, batch_first=True)
        self.head_rot = nn.Linear(hidden, N_JOINTS * 6)

    def forward(self, batch: dict[str, torch.Tensor], rotations: bool = True) -> dict[str, torch.Tensor]:
        """Every head; without ``rotations`` the rotation GRU is skipped and ``rot6d`` left out
        (the gait cues read positions, contact and foot velocity only: half the GRU work)."""
        x = batch["pose"]
        b, _, n = x.shape
        f = self.enc(x).transpose(1, 2)
        h, _ = self.gru(f)
        pos = self.head_pos(h)
        gait = self.head_gait(h)

        def up(y: torch.Tensor) -> torch.Tensor:
            return y.repeat_interleave(TemporalEncoder.DOWN, dim=1)[:, :n]

        out = {"pos": up(pos).reshape(b, n, N_JOINTS, 3), "contact": up(gait[..., :2]), "foot_vel": up(gait[..., 2:]).reshape(b, n, 2, 3)}
        if rotations:
            g, _ = self.gru_rot(torch.cat([h, pos], dim=-1))
            out["rot6d"] = up(self.head_rot(g)).reshape(b, n, N_JOINTS, 6)
        return out

    def pose_features(self, x: torch.Tensor) -> torch.Tensor:
        """(B,9,L) PoseNet input -> (B,62,L): orthonormalised 6D joint rotations (54), foot contact
        probabilities (2), foot velocities relative to the device (6, m/s): the fusion's pose stream."""
        out = self.forward({"pose": x})
        rot = matrix_to_6d(sixd_to_matrix(out["rot6d"])).flatten(2)
        return torch.cat([rot, torch.sigmoid(out["contact"]), out["foot_vel"].flatten(2)], dim=-1).transpose(1, 2)


class PoseNetV1(nn.Module):
    """The first PoseNet (``ModelConfig.posenet_arch = "v1"``, models shipped before the gait PoseNet):
    causal CNN (receptive field 13 samples) -> GRUs -> 9 joint positions -> GRUs -> 9 joint rotations (6D)."""

    arch = "v1"

    def __init__(self, hidden: int = 32) -> None:
        super().__init__()
        self.cnn = CausalEncoder(POSE_IN_CHANNELS, hidden)
        self.gru_pos = nn.GRU(hidden, hidden, num_layers=2, batch_first=True)
        self.head_pos = nn.Linear(hidden, N_JOINTS * 3)
        self.gru_rot = nn.GRU(hidden + N_JOINTS * 3, hidden, num_layers=2, batch_first=True)
        self.head_rot = nn.Linear(hidden, N_JOINTS * 6)

    def forward(self, batch: dict[str, torch.Tensor], rotations: bool = True) -> dict[str, torch.Tensor]:
        """Joint positions and (with ``rotations``) rotations; the gait cues read the positions only."""
        x = batch["pose"]
        b, _, n = x.shape
        f = self.cnn(x).transpose(1, 2)
        h, _ = self.gru_pos(f)
        pos = self.head_pos(h)
        out = {"pos": pos.reshape(b, n, N_JOINTS, 3)}
        if rotations:
            g, _ = self.gru_rot(torch.cat([f, pos], dim=-1))
            out["rot6d"] = self.head_rot(g).reshape(b, n, N_JOINTS, 6)
        return out

    out_channels = N_JOINTS * 6

    def pose_features(self, x: torch.Tensor) -> torch.Tensor:
        """(B,9,L) PoseNet input -> (B,54,L) orthonormalised 6D joint rotations, the fusion's pose stream."""
        rot = self.forward({"pose": x})["rot6d"]
        rot = matrix_to_6d(sixd_to_matrix(rot))
        return rot.flatten(2).transpose(1, 2)


# --------------------------------------------------------------------------------- backbones
class BasicBlock1D(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int) -> None:
        super().__init__()
        self.conv1 = nn.Conv1d(cin, cout, 3, stride, 1, bias=False)
        self.n1 = nn.GroupNorm(_groups(cout), cout)
        self.conv2 = nn.Conv1d(cout, cout, 3, 1, 1, bias=False)
        self.n2 = nn.GroupNorm(_groups(cout), cout)
        self.down = None
        if stride != 1 or cin != cout:
            self.down = nn.Sequential(nn.Conv1d(cin, cout, 1, stride, bias=False), nn.GroupNorm(_groups(cout), cout))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.n1(self.conv1(x)))
        y = self.n2(self.conv2(y))
        return F.relu(y + (x if self.down is None else self.down(x)))


class TLIOBackbone(nn.Module):
    """ResNet1D with BasicBlocks [2,2,2,2] (widths w, 2w, 4w, 4w), pooled; displacement + log sigma."""

    def __init__(self, cin: int, width: int) -> None:
        super().__init__()
        w = [width, 2 * width, 4 * width, 4 * width]
        self.stem = nn.Sequential(nn.Conv1d(cin, w[0], 7, 2, 3, bias=False), nn.GroupNorm(_groups(w[0]), w[0]), nn.ReLU(), nn.MaxPool1d(3, 2, 1))
        blocks, c = [], w[0]
        for i, cout in enumerate(w):
            blocks += [BasicBlock1D(c, cout, 1 if i == 0 else 2), BasicBlock1D(cout, cout, 1)]
            c = cout
        self.blocks = nn.Sequential(*blocks)
        self.mean = nn.Linear(c, 3)
        self.logstd = nn.Linear(c, 3)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        h = self.blocks(self.stem(x)).mean(dim=-1)
        return {"mean": self.mean(h), "logstd": self.logstd(h)}


class AirIOBackbone(nn.Module):
    """CNN (kernel 7, stride 3, twice) + BiGRU; body velocity + log sigma per output step (every 9 samples)."""

    def __init__(self, cin: int, width: int) -> None:
        super().__init__()
        self.cnn = nn.Sequential(
            nn.Conv1d(cin, width, 7, 3, 3), nn.GroupNorm(_groups(width), width), nn.GELU(),
            nn.Conv1d(width, 2 * width, 7, 3, 3), nn.GroupNorm(_groups(2 * width), 2 * width), nn.GELU(),
        )
        self.gru = nn.GRU(2 * width, width, batch_first=True, bidirectional=True)
        self.mean = nn.Linear(2 * width, 3)
        self.logstd = nn.Linear(2 * width, 3)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        h, _ = self.gru(self.cnn(x).transpose(1, 2))
        return {"mean": self.mean(h), "logstd": self.logstd(h)}


class RoNINBackbone(nn.Module):
    """RoNIN-LSTM: input projection, 2-layer bidirectional LSTM; 3-D velocity at the last sample."""

    def __init__(self, cin: int, width: int) -> None:
        super().__init__()
        self.proj = nn.Linear(cin, width)
        self.lstm = nn.LSTM(width, width, num_layers=2, batch_first=True, bidirectional=True)
        self.mean = nn.Linear(2 * width, 3)
        self.logstd = nn.Linear(2 * width, 3)

    def forward(self, x: torch.Tensor) -> dict[str, torch.Tensor]:
        h, _ = self.lstm(self.proj(x.transpose(1, 2)))
        last = h[:, -1]
        return {"mean": self.mean(last), "logstd": self.logstd(last)}


BACKBONES: dict[str, type[nn.Module]] = {"tlio": TLIOBackbone, "eqnio": TLIOBackbone, "airio": AirIOBackbone, "ronin": RoNINBackbone}


# ------------------------------------------------------------------------------------ fusion
GATE_SCALE = 10.0
"""Scale of the gated fusion's raw gate (fused channels times ``GATE_SCALE * gate``); the gate starts
open at ``1 / GATE_SCALE``. It started closed (0) until the networks trained from Base showed that a
closed gate stays closed: its only gradient is the correlation of still-random fused features with
the error (RoNIN +All: raw gate at most 0.003 after training, +All no better than Base trained as
long). Identity at the start now comes from the backbone's zeroed weights on the fused channels
(:func:`init_from_base`), whose gradient is the error times the fused features (a zero convolution)."""


class FusionInput(nn.Module):
    """Turns the stream dict into the backbone's (B,C,L) input.

    ``gated`` (default): the primary-IMU channels pass through unchanged (a residual path: the
    backbone sees exactly Base's input) and ``fused_width`` extra channels, a causal CNN per stream,
    per-step concatenation and a 2-layer per-step MLP, are appended after a per-channel gate
    (``GATE_SCALE``). Started from Base's weights (:func:`init_from_base`) the backbone's weights on
    the fused channels are zero, so the outputs equal Base's and the extra inputs are learned in.
    ``mid`` (the paper's): the same encoders and MLP without the residual path or gate (the
    backbone sees only the MLP's output). ``early``: raw channels concatenated (ablation).
    ``xattn``: as ``mid``, plus cross-attention with pose features as queries and primary-IMU
    features as keys/values (ablation). A single stream (sensor set ``base``) passes through
    unchanged: the original backbone.
    """

    def __init__(self, streams: tuple[str, ...], channels: dict[str, int], fusion: str, enc_width: int, fused_width: int) -> None:
        super().__init__()
        self.streams = streams
        self.fusion = fusion if len(streams) > 1 else "none"
        if self.fusion == "none":
            self.out_channels = channels[streams[0]]
        elif self.fusion == "early":
            self.out_channels = sum(channels[s] for s in streams)
        else:
            self.encoders = nn.ModuleDict({s: CausalEncoder(channels[s], enc_width) for s in streams})
            n_in = enc_width * len(streams)
            if self.fusion == "xattn":
                if "pose" not in streams:
                    raise ValueError("cross-attention fusion needs the pose stream")
                self.attn = nn.MultiheadAttention(enc_width, 2, batch_first=True)
                n_in += enc_width
            self.mlp = nn.Sequential(nn.Conv1d(n_in, fused_width, 1), nn.GELU(), nn.Conv1d(fused_width, fused_width, 1))
            self.out_channels = fused_width
            if self.fusion == "gated":
                self.gate = nn.Parameter(torch.full((fused_width, 1), 1.0 / GATE_SCALE))
                """Raw gate; the fused channels are scaled by ``GATE_SCALE * gate``."""
                self.out_channels = channels[streams[0]] + fused_width

    def forward(self, x: dict[str, torch.Tensor]) -> torch.Tensor:
        if self.fusion == "none":
            return x[self.streams[0]]
        if self.fusion == "early":
            return torch.cat([x[s] for s in self.streams], dim=1)
        feats = [self.encoders[s](x[s]) for s in self.streams]
        if self.fusion == "xattn":
            q = feats[self.streams.index("pose")].transpose(1, 2)
            kv = feats[self.streams.index("imu")].transpose(1, 2)
            att, _ = self.attn(q, kv, kv, need_weights=False)
            feats.append(att.transpose(1, 2))
        fused = self.mlp(torch.cat(feats, dim=1))
        if self.fusion == "gated":
            return torch.cat([x[self.streams[0]], GATE_SCALE * self.gate * fused], dim=1)
        return fused


class IONet(nn.Module):
    """Fusion input (with a frozen PoseNet for the pose stream) followed by a backbone."""

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        cfg.check()
        self.cfg = cfg
        streams = SENSOR_SETS[cfg.sensors]
        channels = stream_channels(cfg.arch)
        self.posenet: PoseNet | PoseNetV1 | None = None
        if "pose" in streams:
            self.posenet = make_posenet(cfg)
            self.posenet.requires_grad_(False)
            channels["pose"] = self.posenet.out_channels
        self.inputs = FusionInput(streams, channels, cfg.fusion, cfg.enc_width, cfg.fused_width)
        self.backbone = BACKBONES[cfg.arch](self.inputs.out_channels, cfg.width)

    def train(self, mode: bool = True) -> IONet:
        super().train(mode)
        if self.posenet is not None:
            self.posenet.eval()
        return self

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        x = dict(batch)
        if self.posenet is not None:
            with torch.no_grad():
                x["pose"] = self.posenet.pose_features(batch["pose"])
        return self.backbone(self.inputs(x))


class FrameNet(nn.Module):
    """SO(2)-equivariant frame from the primary IMU window in a gravity-aligned frame.

    Input (B,9,L): gyro, accel and the device forward axis, 3-vectors in the window's frame.
    Per-step yaw-invariant scalars (vertical components, horizontal norms, horizontal dot and
    cross products of each pair) -> CNN -> three weights per step; the frame vector
    u = sum_t w_a a_xy + w_g g_xy + w_f f_xy rotates with the input, and yaw = atan2(u_y, u_x).
    """

    def __init__(self, width: int) -> None:
        super().__init__()
        self.net = nn.Sequential(nn.Conv1d(12, width, 5, 1, 2), nn.GELU(), nn.Conv1d(width, width, 5, 1, 2), nn.GELU(), nn.Conv1d(width, 3, 1))

    def forward(self, imu: torch.Tensor) -> torch.Tensor:
        vecs = [imu[:, 0:3], imu[:, 3:6], imu[:, 6:9]]
        hs = [v[:, :2] for v in vecs]
        inv = [v[:, 2] for v in vecs] + [h.norm(dim=1) for h in hs]
        for i, j in ((0, 1), (0, 2), (1, 2)):
            inv += [(hs[i] * hs[j]).sum(1), hs[i][:, 0] * hs[j][:, 1] - hs[i][:, 1] * hs[j][:, 0]]
        w = self.net(torch.stack(inv, dim=1))
        u = sum(w[:, k : k + 1] * hs[k] for k in range(3)).mean(dim=-1)
        return torch.atan2(u[:, 1], u[:, 0])


class EqNIO(nn.Module):
    """EqNIO: predict a yaw frame, canonicalise the vector streams, regress with TLIO, rotate back."""

    VECTOR_STREAMS = ("imu", "imu2")

    def __init__(self, cfg: ModelConfig) -> None:
        super().__init__()
        self.cfg = cfg
        self.frame = FrameNet(cfg.width)
        self.inner = IONet(cfg)

    @staticmethod
    def rotate_streams(batch: dict[str, torch.Tensor], yaw: torch.Tensor) -> dict[str, torch.Tensor]:
        """Rotate every 3-vector (gyro, accel, forward axis) of the vector streams about +Z by ``yaw`` (B,)."""
        out = dict(batch)
        for s in EqNIO.VECTOR_STREAMS:
            if s in batch:
                x = batch[s]
                out[s] = torch.cat([rotate_xy(x[:, k : k + 3], yaw, dim=1) for k in range(0, x.shape[1], 3)], dim=1)
        return out

    def forward(self, batch: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
        yaw = self.frame(batch["imu"])
        out = self.inner(self.rotate_streams(batch, -yaw))
        return {"mean": rotate_xy(out["mean"], yaw), "logstd": out["logstd"], "yaw": yaw}


def make_posenet(cfg: ModelConfig) -> PoseNet | PoseNetV1:
    """The PoseNet of ``cfg`` (``posenet_arch``: ``gait`` or the first ``v1``)."""
    return PoseNet(cfg.pose_hidden) if cfg.posenet_arch == "gait" else PoseNetV1(cfg.pose_hidden)


def build_model(cfg: ModelConfig) -> nn.Module:
    """The network for ``cfg`` (PoseNet, IONet or EqNIO), randomly initialised."""
    cfg.check()
    if cfg.arch == "posenet":
        return make_posenet(cfg)
    if cfg.arch == "eqnio":
        return EqNIO(cfg)
    return IONet(cfg)


def posenet_submodule(model: nn.Module) -> PoseNet | None:
    """The frozen PoseNet inside a fused model (None if it has none)."""
    inner = model.inner if isinstance(model, EqNIO) else model
    return getattr(inner, "posenet", None)


def init_from_base(model: nn.Module, base_state: dict[str, torch.Tensor]) -> list[str]:
    """Copy a Base model's weights (``state_dict`` of the same arch, sensor set ``base``) into ``model``.

    Parameters with equal shapes are copied; the backbone's first layer, which has more input
    channels with gated fusion, gets Base's weights on the primary-IMU channels (the first ones)
    and zero on the fused channels, so the model's outputs equal Base's while the fused
    channels' weights still get a gradient. Returns the copied parameter names.
    """
    own = model.state_dict()
    copied = []
    for k, v in base_state.items():
        key = k if k in own else k.replace("backbone.", "inner.backbone.", 1) if k.startswith("backbone.") else k
        if key not in own:
            continue
        tgt = own[key]
        if tgt.shape == v.shape:
            own[key] = v.clone()
        elif tgt.dim() == v.dim() and tgt.dim() >= 2 and tgt.shape[0] == v.shape[0] and tgt.shape[2:] == v.shape[2:] and tgt.shape[1] > v.shape[1]:
            own[key] = torch.zeros_like(tgt)
            own[key][:, : v.shape[1]] = v
        else:
            continue
        copied.append(key)
    model.load_state_dict(own)
    return copied
