"""File input and output: tables, results folders (atomic), provenance."""
