"""Team and member fitness (SPEC §3, Eq. 11)."""

from __future__ import annotations

import torch


def team_fitness(success: torch.Tensor, damaged: torch.Tensor, surviving: torch.Tensor,
                 completion_time: torch.Tensor, horizon: float) -> torch.Tensor:
    """F_T = D*1e4 + N_def1*1e3 + (T - T_c if Succ else T_c): (B,)."""
    t_c = completion_time
    time_term = torch.where(success, horizon - t_c, t_c)
    return damaged * 1e4 + surviving * 1e3 + time_term


def member_fitness(n_intercepts: torch.Tensor, running: torch.Tensor,
                   last_intercept_time: torch.Tensor, horizon: float) -> torch.Tensor:
    """F_m = n_int0(i)*1e4 + Run_i*1e3 + (T - T_int(i)), T_int = T without interceptions:
    (B, n_def)."""
    t_int = torch.where(n_intercepts > 0, last_intercept_time,
                        torch.full_like(last_intercept_time, horizon))
    return n_intercepts * 1e4 + running * 1e3 + (horizon - t_int)
