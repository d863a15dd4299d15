"""Visualisation of casts: the rerun log (:mod:`flycast_ros.viz.rerun_log`)."""
