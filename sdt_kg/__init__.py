"""sdt_kg package."""
