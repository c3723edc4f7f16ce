"""Studies as a library: what the scripts under experiments/ and the CLI run."""
