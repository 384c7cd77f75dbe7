import numpy as np

from embevo.monitor.stats import best_drops, first_reaching, median_iqr, percent


def test_first_generation_reaching_the_threshold_is_one_based():
    assert first_reaching(np.array([4000, 4499, 4500, 4600]), 4500) == 3
    assert first_reaching(np.array([4000, 4100]), 4500) is None


def test_best_drops_count_falls_of_more_than_100():
    assert best_drops(np.array([4600, 4499, 4500, 4399, 4300, 4696])) == 2  # 101 twice, not 99
    assert best_drops(np.array([4696, 4595, 4494])) == 2


def test_median_iqr():
    assert median_iqr([1, 2, 3, 4, 5]) == (3.0, 2.0, 4.0)


def test_a_tiny_share_keeps_two_significant_digits():
    assert percent(0.4567) == "45.7 %"
    assert percent(0.001) == "0.1 %"
    assert percent(0.0) == "0.0 %"
    # a robot's coverage of the 102.5 m arena: one decimal would show 0.0 %
    assert percent(4.5e-5) == "0.0045 %"
    assert percent(1.78e-4) == "0.018 %"
