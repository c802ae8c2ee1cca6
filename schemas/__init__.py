"""Data contracts of activeface: Arrow table schemas and dataset-version metadata."""
