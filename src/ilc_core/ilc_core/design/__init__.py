"""Designing learning filters from an identified loop (``ilc design``), ROS-free."""

from .filter_pair import (DesignCurves, FilterPairDesign, LearningForm, design_curves,
                          design_filter_pairs)

__all__ = ["DesignCurves", "FilterPairDesign", "LearningForm", "design_curves",
           "design_filter_pairs"]
