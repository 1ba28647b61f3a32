"""Bundled benchmark problems: MJCF models with their TOML problem sidecars."""
