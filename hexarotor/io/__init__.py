"""What a run leaves: Rerun recordings, JSON summaries, checked output paths, and the strict JSON and TOML writers."""
