"""Pieces every layer may use: error types, input checks, table schemas."""
