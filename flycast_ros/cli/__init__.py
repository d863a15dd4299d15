"""Command-line adapters around the core."""
