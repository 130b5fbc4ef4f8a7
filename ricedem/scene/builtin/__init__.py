"""Built-in scene files (TOML), shipped as package data."""
