"""DE/rand/1/bin ask / tell (Eqs. 6-8)."""

import pytest
import torch

from mrpm_cli.config import DEConfig
from mrpm_cli.learners.de import DEParams, accept, ask, draw_donors, init_population, tell


def _gen(seed: int = 0) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


@pytest.mark.parametrize("P", [4, 5, 10])
def test_donors_are_distinct_and_not_the_target(P):
    g = _gen()
    seen = torch.zeros(P, P)
    for _ in range(300):
        r = draw_donors(P, g)
        assert r.shape == (P, 3)
        full = torch.cat([torch.arange(P)[:, None], r], dim=1)  # (P, 4): i, r1, r2, r3
        assert (full.sort(dim=1).values.diff(dim=1) > 0).all()
        seen.scatter_add_(1, r, torch.ones_like(r, dtype=seen.dtype))
    assert (seen.diagonal() == 0).all()
    off = seen[~torch.eye(P, dtype=torch.bool)]
    assert (off > 0).all()  # every other individual is a donor sometimes


def test_too_small_population_is_rejected():
    with pytest.raises(ValueError):
        draw_donors(3, _gen())


def test_every_trial_has_a_crossover_element():
    g = _gen(1)
    pop = torch.randn(10, 50)
    for _ in range(50):
        trial = ask(pop, g, DEParams(f_s=0.48, c_r=0.25))
        assert ((trial != pop).sum(dim=1) >= 1).all()


def test_cr_zero_changes_exactly_one_element():
    g = _gen(2)
    pop = torch.randn(8, 30)
    for _ in range(20):
        trial = ask(pop, g, DEParams(f_s=0.5, c_r=0.0))
        assert ((trial != pop).sum(dim=1) == 1).all()


def test_cr_one_gives_the_mutant_of_eq7():
    pop = torch.randn(6, 4)
    g1, g2 = _gen(3), _gen(3)
    trial = ask(pop, g1, DEParams(f_s=0.7, c_r=1.0))
    r = draw_donors(6, g2)
    torch.testing.assert_close(trial, pop[r[:, 2]] + 0.7 * (pop[r[:, 1]] - pop[r[:, 0]]))


def test_greedy_selection_keeps_the_better_and_ties_keep_the_trial():
    pop, trial = torch.zeros(4, 2), torch.ones(4, 2)
    fit = torch.tensor([1.0, 5.0, 3.0, 2.0])
    trial_fit = torch.tensor([2.0, 4.0, 3.0, 2.5])
    new_pop, new_fit = tell(pop, fit, trial, trial_fit)
    assert accept(fit, trial_fit).tolist() == [True, False, True, True]
    assert new_pop[:, 0].tolist() == [1.0, 0.0, 1.0, 1.0]
    assert new_fit.tolist() == [2.0, 5.0, 3.0, 2.5]


def test_de_converges_on_a_quadratic():
    g = _gen(4)
    target = torch.tensor([0.5, -1.0, 2.0])
    f = lambda x: -((x - target) ** 2).sum(dim=1)  # noqa: E731
    pop = init_population(6, torch.full((3,), -5.0), torch.full((3,), 5.0), g)
    params = DEParams.from_config(DEConfig(population=6, f_s=0.6, c_r=0.9))
    fit = f(pop)
    for _ in range(300):
        trial = ask(pop, g, params)
        pop, fit = tell(pop, f(pop), trial, f(trial))  # parents re-evaluated each generation
    best = pop[fit.argmax()]
    assert (best - target).abs().max() < 1e-2


def test_ask_is_deterministic_with_a_seeded_generator():
    pop = torch.randn(10, 20)
    a = ask(pop, _gen(7))
    b = ask(pop, _gen(7))
    c = ask(pop, _gen(8))
    assert torch.equal(a, b) and not torch.equal(a, c)
