"""The fine-to-coarse network (paper, "Architecture Design", Fig. "Architecture overview").

    X_S (B, P, 3) --PatchEncoder--> f_l (B, N, D) --ViT 1--> f_g (B, N, D)
    [f_g, l_c] (B, N + M, D) --ViT 2--> keep the M cuboid tokens --> f_c (B, M, D)
    f_c --shared heads--> r (B, M, 4), t (B, M, 3), s (B, M, 3), existence logit (B, M), gamma = sigmoid(logit)

M is the number of *active* cuboid latents. The model holds kappa_max learnable latents l_c and a
persistent boolean buffer `active` (kappa_max,) saved in every checkpoint. Pruning clears entries of
`active`; a pruned latent's token is dropped from ViT 2, so it costs nothing and gets no gradient.
Outputs always come with `index` (M,): the global latent index of each predicted cuboid, which stays the
same across shapes and through pruning (the co-segmentation and colours rely on it).

Ablations (paper, "Ablation Study and Analysis"), cfg.architecture:
    two_vits     the paper's model above
    single_vit   one ViT with encoder_layers + decoder_layers layers on [l_c, f_l]; keep the M latent tokens
    no_latents   one ViT with encoder_layers + decoder_layers layers on f_l; every output token is a cuboid
                 (M = N = num_centres: requires kappa_max == num_centres); token m belongs to the m-th FPS centre
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from fine2coarse.config import Config
from fine2coarse.encoder import PatchEncoder
from fine2coarse.geometry import normalize_quaternion
from fine2coarse.transformer import ViT

# DECISION: shapes are normalised to unit bounding-box diagonal and centred, so they fit in [-0.5, 0.5]^3.
# Translations t = TRANSLATION_RANGE * tanh(.) cover that cube; half-sizes s = floor + HALF_SIZE_RANGE * sigmoid(.)
# reach a half-extent of 0.5 (a cuboid as large as the whole cube).
TRANSLATION_RANGE = 0.5
HALF_SIZE_RANGE = 0.5
# DECISION: the half-size head starts at s ~ 0.1 (sigmoid(b) * 0.5 = 0.1), cuboids a fifth of the shape.
HALF_SIZE_INIT = 0.1


class CuboidHeads(nn.Module):
    """Fully connected heads shared by all cuboids (as in CAS). f_c (B, M, D) -> dict of cuboid parameters."""

    def __init__(self, width: int, min_half_size: float):
        super().__init__()
        self.min_half_size = min_half_size
        self.rotation = nn.Linear(width, 4)
        self.translation = nn.Linear(width, 3)
        self.half_size = nn.Linear(width, 3)
        self.existence = nn.Sequential(nn.Linear(width, 32), nn.LeakyReLU(0.2), nn.Linear(32, 1))
        with torch.no_grad():
            # The identity rotation at the start: bias (w, x, y, z) = (1, 0, 0, 0) and small weights.
            self.rotation.weight.mul_(0.1)
            self.rotation.bias.copy_(torch.tensor([1.0, 0.0, 0.0, 0.0]))
            p = (HALF_SIZE_INIT - min_half_size) / HALF_SIZE_RANGE
            self.half_size.bias.fill_(math.log(p / (1 - p)))
            self.existence[-1].bias.zero_()

    def forward(self, f_c: Tensor) -> dict[str, Tensor]:
        logit = self.existence(f_c).squeeze(-1)  # (B, M)
        return {
            "rotation": normalize_quaternion(self.rotation(f_c)),  # (B, M, 4) unit (w, x, y, z)
            "translation": TRANSLATION_RANGE * torch.tanh(self.translation(f_c)),  # (B, M, 3)
            # The floor keeps every cuboid non-degenerate (no zero area or volume).
            "half_size": self.min_half_size + HALF_SIZE_RANGE * torch.sigmoid(self.half_size(f_c)),  # (B, M, 3)
            "existence_logit": logit,  # (B, M)
            "existence": torch.sigmoid(logit),  # (B, M) gamma
        }


class Fine2CoarseNet(nn.Module):
    """Surface points (B, P, 3) -> cuboids of the active latents. See the module docstring."""

    def __init__(self, cfg: Config):
        super().__init__()
        self.cfg = cfg
        self.architecture = cfg.architecture
        D = cfg.width
        if cfg.architecture == "no_latents" and cfg.kappa_max != cfg.num_centres:
            raise ValueError(
                f"architecture 'no_latents' predicts one cuboid per centre: kappa_max ({cfg.kappa_max}) must equal "
                f"num_centres ({cfg.num_centres})"
            )
        self.encoder = PatchEncoder(cfg.num_centres, cfg.num_neighbours, D, cfg.patch_hidden)
        layers = cfg.encoder_layers + cfg.decoder_layers
        if cfg.architecture == "two_vits":
            self.vit1 = ViT(D, cfg.encoder_layers, cfg.heads, cfg.mlp_ratio)
            self.vit2 = ViT(D, cfg.decoder_layers, cfg.heads, cfg.mlp_ratio)
        else:
            self.vit1 = ViT(D, layers, cfg.heads, cfg.mlp_ratio)
            self.vit2 = None
        if cfg.architecture != "no_latents":
            # l_c: learnable cuboid latents, random vectors at the start (paper, "Abstract cuboid features").
            self.latents = nn.Parameter(torch.randn(cfg.kappa_max, D) * cfg.latent_init_std)
        else:
            self.latents = None
        self.heads = CuboidHeads(D, cfg.min_half_size)
        self.register_buffer("active", torch.ones(cfg.kappa_max, dtype=torch.bool))

    # --------------------------------------------------------------------------------------------
    @property
    def num_latents(self) -> int:
        return int(self.active.numel())

    def active_index(self) -> Tensor:
        """Global indices of the active latents, ascending. -> (M,) int64."""
        return torch.nonzero(self.active, as_tuple=False).squeeze(-1)

    @torch.no_grad()
    def prune(self, keep: Tensor) -> int:
        """Deactivate the active latents where `keep` (M,) is False (M = current active count). Returns M after."""
        keep = torch.as_tensor(keep, dtype=torch.bool, device=self.active.device)
        idx = self.active_index()
        if keep.shape != idx.shape:
            raise ValueError(f"prune: expected a mask over the {idx.numel()} active latents, got {tuple(keep.shape)}")
        if not bool(keep.any()):
            raise ValueError("prune: refusing to deactivate every latent")
        self.active[idx[~keep]] = False
        return int(self.active.sum())

    # --------------------------------------------------------------------------------------------
    def encode(self, points: Tensor, start: Tensor | None = None) -> Tensor:
        """Local features f_l (B, N, D). start: FPS start indices (B,) (see PatchEncoder.forward)."""
        return self.encoder(points, start)[0]

    def cuboid_features(self, f_l: Tensor) -> Tensor:
        """f_l (B, N, D) -> f_c (B, M, D) for the M active latents, by cfg.architecture."""
        B, N, D = f_l.shape
        idx = self.active_index()
        if self.architecture == "no_latents":
            return self.vit1(f_l)[:, idx]
        l_c = self.latents[idx][None].expand(B, -1, -1)  # (B, M, D): pruned latents are not even read
        M = l_c.shape[1]
        if self.architecture == "two_vits":
            f_g = self.vit1(f_l)  # (B, N, D) global shape features
            return self.vit2(torch.cat([f_g, l_c], 1))[:, N:]  # discard the tokens at the positions of f_g
        return self.vit1(torch.cat([l_c, f_l], 1))[:, :M]  # single_vit ablation

    def forward(self, points: Tensor, start: Tensor | None = None) -> dict[str, Tensor]:
        """points (B, P, 3) -> dict: rotation (B, M, 4), translation (B, M, 3), half_size (B, M, 3),
        existence_logit (B, M), existence (B, M), index (M,).

        start: FPS start indices (B,); without it FPS is deterministic in eval mode, random in training mode.
        """
        out = self.heads(self.cuboid_features(self.encode(points, start)))
        out["index"] = self.active_index()
        return out


def build_model(cfg: Config) -> Fine2CoarseNet:
    """The network for `cfg`."""
    return Fine2CoarseNet(cfg)


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())
