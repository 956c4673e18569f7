"""contributors."""
