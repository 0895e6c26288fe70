"""Bridges to other FE programs (optional extras)."""
