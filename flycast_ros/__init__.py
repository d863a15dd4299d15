"""flycast_ros: real-time fly line casting simulator (Gatti-Bono & Perkins 2002 elastica)."""

__version__ = "0.1.0"
