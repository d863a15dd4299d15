"""Scenario configuration: YAML in msg_configs/, validated once, turned into core objects."""
