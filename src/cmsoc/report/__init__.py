"""Reports: figures and files, always written atomically."""
