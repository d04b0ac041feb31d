"""Preprocessing of the auxiliary streams (paper section 3.2) and frame conversions."""
