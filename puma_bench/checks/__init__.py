"""Checks of the benchmark itself: the validity science and the speed benchmark."""
