"""One run: its execution, its results files and the public tuning problem with its recorder."""
