"""The lowest layer: paths and config files, the settings and their schemas, provenance, cores, threads and
process lifecycle."""
