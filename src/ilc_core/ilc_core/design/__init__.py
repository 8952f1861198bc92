"""Designing learning filters from an identified loop (``ilc design``), ROS-free."""

from .filter_pair import FilterPairDesign, design_filter_pairs

__all__ = ["FilterPairDesign", "design_filter_pairs"]
