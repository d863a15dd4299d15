"""Physics and numerics of the fly line (Gatti-Bono & Perkins 2002); numpy/scipy only, no ROS."""
