"""Trajectory evaluation: association, alignment, ATE / RTE / drift, aggregation."""

from mario_fg.eval.metrics import METRIC_KEYS, Evaluation, aggregate, evaluate_trajectories, rte_cdf

__all__ = ["METRIC_KEYS", "Evaluation", "aggregate", "evaluate_trajectories", "rte_cdf"]
