"""The drag flight of ``mimic.flight`` in torch, differentiable: where a released object lands.

``a = -g e_z - k |v| v``, RK4 of step ``h`` (the same scheme as ``mimic.flight.integrate``), the
landing point on the first descending crossing of ``z = plane_z`` by linear interpolation within
the crossing step (error ~ |a| h^2 / 8: about 5 um at h = 2 ms). Gradients flow to the release
position, velocity and drag (the crossing step itself is picked without gradient). It is the
building block of the loss that makes a policy's release state imply its target
(``mimic.policies.physics_loss``).
"""

from __future__ import annotations

import torch

from mimic.physics import GRAVITY


def land_on_plane(
    p0: torch.Tensor,
    v0: torch.Tensor,
    k: torch.Tensor | float,
    plane_z: torch.Tensor | float,
    gravity: float = GRAVITY,
    h: float = 0.002,
    max_time: float = 4.0,
) -> torch.Tensor:
    """Landing points [B, 3] of flights from positions ``p0`` [B, 3] and velocities ``v0``
    [B, 3] (drag ``k`` 1/m and plane heights, scalars or [B]); NaN rows for flights that do not
    come down through the plane within ``max_time``."""
    b = p0.shape[0]
    kk = torch.as_tensor(k, dtype=p0.dtype, device=p0.device).expand(b)[:, None]
    plane = torch.as_tensor(plane_z, dtype=p0.dtype, device=p0.device).expand(b)
    gz = torch.tensor([0.0, 0.0, gravity], dtype=p0.dtype, device=p0.device)

    def acc(u: torch.Tensor) -> torch.Tensor:
        return -kk * torch.linalg.vector_norm(u, dim=1, keepdim=True) * u - gz

    p, v = p0, v0
    landed = torch.full((b, 3), float("nan"), dtype=p0.dtype, device=p0.device)
    done = torch.zeros(b, dtype=torch.bool, device=p0.device)
    for _ in range(int(round(max_time / h))):
        a1 = acc(v)
        a2 = acc(v + 0.5 * h * a1)
        a3 = acc(v + 0.5 * h * a2)
        a4 = acc(v + h * a3)
        p1 = p + h * (v + h / 6.0 * (a1 + a2 + a3))
        v1 = v + h / 6.0 * (a1 + 2.0 * (a2 + a3) + a4)
        z0, z1 = p[:, 2] - plane, p1[:, 2] - plane
        hit = (z0 >= 0) & (z1 < 0) & ~done
        if bool(hit.any()):
            # the fall of the step, 1 where it does not cross (no 0/0 whose NaN gradient would
            # reach every row through torch.where)
            fall = torch.where(hit, z0 - z1, torch.ones_like(z0))
            frac = (z0 / fall).clamp(0.0, 1.0)[:, None]
            landed = torch.where(hit[:, None], p + frac * (p1 - p), landed)
            done = done | hit
            if bool(done.all()):
                break
        p, v = p1, v1
    return landed
