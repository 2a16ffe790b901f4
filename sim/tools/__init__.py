"""Maintenance scripts for the sim package's vendored data."""
