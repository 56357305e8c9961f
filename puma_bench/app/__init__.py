"""The application: the command line, its config checks, sweeper, launcher, callbacks, folders and runs listing."""
