import numpy as np
import pytest

from embevo.seeding import generator
from embevo.selection import (
    STRATEGIES,
    Inheritance,
    Role,
    make_strategy,
    plan_by_id,
    shared_plan,
)

RNG = np.random.default_rng(0)


def plan(name, fitness, scores=None, **params):
    strategy = make_strategy(name, **params)
    fitness = np.asarray(fitness, dtype=float)
    return strategy.plan(fitness, fitness if scores is None else np.asarray(scores, float), RNG)


def test_elitist_best_survives_and_all_mate_with_it():
    assert plan("elitist", [4300, 4600, 4100, 4600, 4200, 4000]) == (
        Role("mate", 1), Role("survive"), Role("mate", 1), Role("mate", 1),
        Role("mate", 1), Role("mate", 1))


def test_asexual_others_become_copies_of_the_best():
    roles = plan("asexual", [1, 2, 9, 3, 4, 5])
    assert roles[2] == Role("survive")
    assert all(r == Role("copy", 2) for i, r in enumerate(roles) if i != 2)


def test_inheritance_protects_robots_at_least_as_fit_as_the_best_average_robot():
    strategy = Inheritance(window=3)
    histories = [[4500, 4500, 4500], [4000, 4100, 4550], [4200, 4200, 4200],
                 [4300, 4300, 4300], [4650, 3900, 4000], [4400, 4400, 4500]]
    scores = np.array([strategy.score(h) for h in histories])
    fitness = np.array([h[-1] for h in histories], dtype=float)
    roles = strategy.plan(fitness, scores, RNG)
    assert roles[0] == Role("survive")           # best mean, 4500
    assert roles[1] == Role("survive")           # 4550 >= 4500 this generation: protected
    assert roles[5] == Role("survive")           # equal to the best's fitness: protected
    assert roles[2] == roles[3] == roles[4] == Role("mate", 0)


def test_inheritance_a_lucky_one_off_does_not_win_on_average():
    strategy = Inheritance(window=3)
    steady, lucky = [4600, 4600, 4550], [4000, 4050, 4690]
    scores = np.array([strategy.score(steady), strategy.score(lucky)])
    roles = strategy.plan(np.array([4550.0, 4690.0]), scores, RNG)
    assert roles == (Role("survive"), Role("survive"))
    assert scores.argmax() == 0


def test_inheritance_window_uses_only_the_last_k_generations():
    assert Inheritance(window=3).score([0, 0, 10, 20, 30]) == 20
    assert Inheritance(window=3).score([30]) == 30


def test_ties_go_to_the_lowest_position():
    assert plan("elitist", [5, 9, 9])[1] == Role("survive")


@pytest.mark.parametrize("name", ["tournament", "roulette"])
def test_random_strategies_keep_the_fittest_and_never_self_mate(name):
    rng = np.random.default_rng(4)
    strategy = make_strategy(name)
    fitness = np.array([10.0, 50, 20, 40, 30, 0])
    partners = []
    for _ in range(300):
        roles = strategy.plan(fitness, fitness, rng)
        assert roles[1] == Role("survive")
        for i, role in enumerate(roles):
            if i != 1:
                assert role.kind == "mate" and role.partner != i
                partners.append(role.partner)
    counts = np.bincount(partners, minlength=6)
    assert counts[1] > counts[5]  # the fitter partner is chosen more often


def test_tournament_of_size_two_picks_the_better_of_two():
    """Robot 0 draws two of the others {1, 2, 3} (scores 2, 3, 4): the pairs (1, 2),
    (1, 3), (2, 3) are equally likely, and the better of each wins, so robot 1 never
    wins, robot 2 wins a third of the time and robot 3 two thirds."""
    rng = np.random.default_rng(1)
    fitness = np.array([1.0, 2, 3, 4])
    partners = [make_strategy("tournament", size=2).plan(fitness, fitness, rng)[0].partner
                for _ in range(3000)]
    counts = {p: partners.count(p) for p in set(partners)}
    assert set(counts) == {2, 3}
    assert abs(counts[2] / 3000 - 1 / 3) < 0.03          # 3.5 standard errors
    roles = make_strategy("tournament", size=3).plan(fitness, fitness, rng)
    assert roles[0] == Role("mate", 3)  # the three others: the best of them wins


def test_plan_by_id_names_partners_by_robot_id():
    roles = plan_by_id(make_strategy("elitist"), [6, 2, 4], [1, 3, 2], [1, 3, 2], RNG)
    assert roles == {2: Role("survive"), 4: Role("mate", 2), 6: Role("mate", 2)}


@pytest.mark.parametrize("name", ["tournament", "roulette"])
def test_a_shared_plan_is_the_plan_of_a_fresh_shared_generator_and_read_only(name):
    strategy = make_strategy(name)
    ids, fitness, scores = (1, 2, 3, 4, 5, 6), (5, 9, 1, 7, 3, 9), (5.0, 9.0, 1.0, 7.0, 3.0, 9.0)
    plans = {g: shared_plan(strategy, ids, fitness, scores, 77, g) for g in range(20)}
    for g, shared in plans.items():
        assert dict(shared) == plan_by_id(strategy, ids, fitness, scores, generator(77, g))
        assert shared_plan(strategy, ids, fitness, scores, 77, g) is shared
    assert len({tuple(p.items()) for p in plans.values()}) > 1
    with pytest.raises(TypeError):
        plans[0][1] = Role("survive")


def test_registry_is_complete_and_rejects_unknown_names():
    assert set(STRATEGIES) == {"elitist", "inheritance", "asexual", "tournament", "roulette"}
    for name in STRATEGIES:
        assert make_strategy(name).name == name
    with pytest.raises(ValueError, match="allowed: elitist"):
        make_strategy("lottery")
