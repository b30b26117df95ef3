"""Elite selection: x_e from the best member per slot, replacing the two weakest teams."""

import torch

from mrpm_cli.learners.elite import replace_weakest, select_elites
from mrpm_cli.policies.networks import TeamActors


def test_hand_made_fitness_table():
    # 5 teams, 3 slots
    member = torch.tensor([[10., 0., 3.],
                           [20., 1., 2.],
                           [5., 9., 1.],
                           [0., 2., 8.],
                           [1., 9., 0.]])  # slot 1 tie between teams 2 and 4 -> team 2
    team = torch.tensor([300., 100., 500., 50., 400.])
    choice = select_elites(member, team)
    assert choice.best_per_slot.tolist() == [1, 2, 3]
    assert (choice.worst, choice.second_worst) == (3, 1)

    actors = TeamActors(5, 3, 6, 3, 4, generator=torch.Generator().manual_seed(0))
    pop = actors.flat()
    per = pop.view(5, 3, actors.agent_dim)
    x_e = actors.compose(choice.best_per_slot)  # from the population before replacement
    x_pg = torch.randn(actors.dim)
    new = replace_weakest(pop, choice, x_e, x_pg)
    torch.testing.assert_close(new[1].view(3, -1), torch.stack([per[1, 0], per[2, 1], per[3, 2]]))
    torch.testing.assert_close(new[3], x_pg)
    torch.testing.assert_close(new[[0, 2, 4]], pop[[0, 2, 4]])
    torch.testing.assert_close(actors.flat(), pop)  # the input is not modified
    # MRPM-we: no x_e, only x_PG replaces the worst
    we = replace_weakest(pop, choice, None, x_pg)
    torch.testing.assert_close(we[1], pop[1])
    torch.testing.assert_close(we[3], x_pg)


def test_team_fitness_ties_are_deterministic():
    choice = select_elites(torch.zeros(4, 2), torch.tensor([1., 0., 0., 2.]))
    assert (choice.worst, choice.second_worst) == (1, 2)
    assert choice.best_per_slot.tolist() == [0, 0]
