"""Trajectory estimators: strapdown integration and the factor-graph estimators."""
