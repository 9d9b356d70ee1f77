"""The shipped model readings, as package data (TOML files; see docs/MODEL.md)."""
