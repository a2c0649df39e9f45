"""Files: recordings (MCAP), skill files (JSON), profiles (TOML), run directories."""
