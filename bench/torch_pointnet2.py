"""Plain-PyTorch baseline of the grasp module (backbone + heads + train step).

Same layer sizes, LayerNorm, channels-last layout and ball-query semantics as
``mjx_preafford.nets.pointnet2`` / ``networks`` / ``losses`` (first K in-radius
points in index order, padded with the first found), written with ordinary
torch ops only (no ``pointnet2_ops`` CUDA extension, no ``torch.compile``), so
the benchmark compares frameworks rather than hand-written kernels.  FPS is a
Python loop of torch ops, as in pure-PyTorch PointNet++ ports.

Only used by ``bench/bench_networks.py``; torch is imported lazily there.
"""

from __future__ import annotations

import torch
import torch.nn as nn
import torch.nn.functional as F


def _sq_dist(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """``(B, M, 3), (B, N, 3) -> (B, M, N)`` exact squared distances (no TF32 matmul)."""
    d2 = (a[:, :, None, 0] - b[:, None, :, 0]).square_()
    for i in (1, 2):
        d2.add_((a[:, :, None, i] - b[:, None, :, i]).square_())
    return d2


def gather_points(x: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``x (B, N, C)``, ``idx (B, *M)`` -> ``(B, *M, C)``."""
    b = torch.arange(x.shape[0], device=x.device).view(-1, *([1] * (idx.dim() - 1)))
    return x[b, idx]


@torch.no_grad()
def farthest_point_sample(xyz: torch.Tensor, n_samples: int) -> torch.Tensor:
    """``(B, N, 3) -> (B, S)`` long; starts at index 0, ties to the lowest index."""
    b, n, _ = xyz.shape
    out = torch.empty(b, n_samples, dtype=torch.long, device=xyz.device)
    min_d = torch.full((b, n), float("inf"), device=xyz.device)
    last = torch.zeros(b, dtype=torch.long, device=xyz.device)
    ar = torch.arange(b, device=xyz.device)
    for s in range(n_samples):
        out[:, s] = last
        d = ((xyz - xyz[ar, last][:, None, :]) ** 2).sum(-1)
        min_d = torch.minimum(min_d, d)
        last = torch.argmax(min_d, dim=-1)
    return out


@torch.no_grad()
def ball_query(xyz: torch.Tensor, centres: torch.Tensor, radius: float, k: int) -> torch.Tensor:
    """``(B, N, 3), (B, S, 3) -> (B, S, K)`` long, pointnet2_ops semantics."""
    inside = _sq_dist(centres, xyz) < radius * radius
    counts = torch.cumsum(inside, dim=-1, dtype=torch.int32)  # (B, S, N)
    del inside
    total = counts[..., -1:]
    slot = torch.arange(k, dtype=torch.int32, device=xyz.device)
    targets = (slot + 1).expand(*counts.shape[:-1], k).contiguous()
    idx = torch.searchsorted(counts, targets, side="left")  # first n with count >= j+1
    idx = torch.where(slot < total, idx, idx[..., :1])
    return torch.where(total > 0, idx, torch.zeros_like(idx))


def three_nn_interpolate(q: torch.Tensor, known: torch.Tensor, feats: torch.Tensor,
                         eps: float = 1e-8) -> torch.Tensor:
    with torch.no_grad():
        d2 = _sq_dist(q, known)
        d2, idx = torch.topk(d2, 3, dim=-1, largest=False)
        recip = 1.0 / (d2.clamp_min(0).sqrt() + eps)
        w = recip / recip.sum(-1, keepdim=True)
    return (gather_points(feats, idx) * w[..., None]).sum(-2)


class SharedMLP(nn.Sequential):
    def __init__(self, c_in, widths, norm="layer"):
        layers = []
        for c in widths:
            layers += [nn.Linear(c_in, c)]
            if norm == "layer":
                layers += [nn.LayerNorm(c, eps=1e-6)]  # flax's LayerNorm eps
            layers += [nn.ReLU(inplace=True)]
            c_in = c
        super().__init__(*layers)


class PointNet2SSG(nn.Module):
    """Mirror of ``mjx_preafford.nets.pointnet2.PointNet2SSG`` (takes its config)."""

    def __init__(self, cfg, c_in: int = 4):
        super().__init__()
        self.cfg = cfg
        self.sa, self.fp = nn.ModuleList(), nn.ModuleList()
        chans = [c_in]
        for widths in cfg.sa_mlps:
            self.sa.append(SharedMLP(3 + chans[-1], widths, cfg.norm))
            chans.append(widths[-1])
        fp_in = {}
        out_next = chans[-1]
        for lvl in reversed(range(len(cfg.n_centres))):
            fp_in[lvl] = out_next + chans[lvl]
            out_next = cfg.fp_mlps[lvl][-1]
        self.fp = nn.ModuleList(SharedMLP(fp_in[lvl], cfg.fp_mlps[lvl], cfg.norm)
                                for lvl in range(len(cfg.n_centres)))
        head = [nn.Linear(cfg.fp_mlps[0][-1], cfg.feat_dim, bias=False)]
        if cfg.norm == "layer":
            head.append(nn.LayerNorm(cfg.feat_dim, eps=1e-6))
        self.head = nn.Sequential(*head, nn.ReLU(inplace=True))

    def forward(self, xyz, feats):
        cfg = self.cfg
        l_xyz, l_feats = [xyz], [feats]
        for lvl, mlp in enumerate(self.sa):
            src_xyz, src_feats = l_xyz[-1], l_feats[-1]
            cidx = farthest_point_sample(src_xyz, cfg.n_centres[lvl])
            centres = gather_points(src_xyz, cidx)
            nbr = ball_query(src_xyz, centres, cfg.radii[lvl], cfg.n_neighbours[lvl])
            rel = gather_points(src_xyz, nbr) - centres[:, :, None, :]
            h = mlp(torch.cat([rel, gather_points(src_feats, nbr)], dim=-1))
            l_xyz.append(centres)
            l_feats.append(h.max(dim=2).values)
        for lvl in reversed(range(len(cfg.n_centres))):
            interp = three_nn_interpolate(l_xyz[lvl], l_xyz[lvl + 1], l_feats[lvl + 1])
            l_feats[lvl] = self.fp[lvl](torch.cat([interp, l_feats[lvl]], dim=-1))
        return self.head(l_feats[0])


def _mlp(c_in, widths):
    layers = []
    for i, c in enumerate(widths):
        layers.append(nn.Linear(c_in, c))
        if i < len(widths) - 1:
            layers.append(nn.LeakyReLU())
        c_in = c
    return nn.Sequential(*layers)


def rotation_6d_to_matrix(x6):
    b1 = F.normalize(x6[..., :3], dim=-1, eps=1e-8)
    a2 = x6[..., 3:]
    b2 = F.normalize(a2 - (b1 * a2).sum(-1, keepdim=True) * b1, dim=-1, eps=1e-8)
    return torch.stack([b1, b2, torch.cross(b1, b2, dim=-1)], dim=-1)


class GraspModuleNets(nn.Module):
    """Mirror of ``ModuleNets`` for ``action="grasp"`` (6-D orientation)."""

    def __init__(self, cfg):
        super().__init__()
        self.cfg = cfg
        f, e, h, lat = cfg.backbone.feat_dim, cfg.enc_dim, cfg.hidden_dim, cfg.latent_dim
        self.backbone = PointNet2SSG(cfg.backbone)
        self.point_encoder = nn.Linear(3, e)
        self.action_encoder = nn.Linear(6, e)
        self.affordance_head = _mlp(f + e, (h, 1))
        self.critic_head = _mlp(f + e + e, (h, 1))
        self.enc_trunk = _mlp(f + e + e, (h, h))
        self.mu, self.logvar = nn.Linear(h, lat), nn.Linear(h, lat)
        self.decoder = _mlp(f + e + lat, (h, h, 6))

    @staticmethod
    def canonical(a6):
        r = rotation_6d_to_matrix(a6)
        return torch.cat([r[..., :, 0], r[..., :, 1]], dim=-1)

    def critic(self, f_s, p, a6):
        x = torch.cat([f_s, self.point_encoder(p), self.action_encoder(self.canonical(a6))], -1)
        return self.critic_head(x)[..., 0]

    def loss(self, batch, n_aff: int, w):
        xyz, idx, act = batch["xyz"], batch["contact_idx"], batch["action"]
        feats = self.backbone(xyz, torch.cat([xyz, batch["flag"][..., None]], -1))
        b = torch.arange(xyz.shape[0], device=xyz.device)
        f_s, p = feats[b, idx], xyz[b, idx]
        fp = self.point_encoder(p)
        # critic (C2): BCE on the success label
        l_c = F.binary_cross_entropy_with_logits(self.critic(f_s, p, act), batch["target"])
        # proposal: cVAE, geodesic + KL
        fm = self.action_encoder(self.canonical(act))
        hdn = F.leaky_relu(self.enc_trunk(torch.cat([f_s, fp, fm], -1)))
        mu, logvar = self.mu(hdn), self.logvar(hdn)
        z = mu + torch.exp(0.5 * logvar) * torch.randn_like(mu)
        recon = self.decoder(torch.cat([f_s, fp, z], -1))
        r_t, r_p = rotation_6d_to_matrix(act), rotation_6d_to_matrix(recon)
        tr = (r_t * r_p).sum((-2, -1))
        l_geo = torch.acos(torch.clamp(0.5 * (tr - 1), -1 + 1e-6, 1 - 1e-6)).mean()
        l_kl = (0.5 * (mu * mu + logvar.exp() - 1 - logvar).sum(-1)).mean()
        # affordance: L1 to the mean critic over n proposals (no grad target)
        with torch.no_grad():
            fs_n = f_s[:, None].expand(-1, n_aff, -1)
            p_n = p[:, None].expand(-1, n_aff, -1)
            z_n = torch.randn(*fs_n.shape[:2], self.cfg.latent_dim, device=xyz.device)
            acts = self.decoder(torch.cat([fs_n, self.point_encoder(p_n), z_n], -1))
            tgt = torch.sigmoid(self.critic(fs_n, p_n, acts)).mean(-1)
        aff = torch.sigmoid(self.affordance_head(torch.cat([f_s, fp], -1))[..., 0])
        l_a = (aff - tgt).abs().mean()
        return w.critic * l_c + w.geometric * l_geo + w.kl * l_kl + w.affordance * l_a


def make_torch_train_step(net_cfg, train_cfg, device):
    """-> ``(model, step(batch) -> loss tensor)``; Adam(weight_decay) as the JAX side."""
    model = GraspModuleNets(net_cfg).to(device)
    opt = torch.optim.Adam(model.parameters(), lr=train_cfg.learning_rate,
                           weight_decay=train_cfg.weight_decay)

    def step(batch):
        opt.zero_grad(set_to_none=True)
        loss = model.loss(batch, train_cfg.n_affordance_samples, train_cfg.weights)
        loss.backward()
        opt.step()
        return loss.detach()

    return model, step
