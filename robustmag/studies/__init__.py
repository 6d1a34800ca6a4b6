"""Studies: each module has run(out_dir, quick=False) -> Path of the report folder."""
