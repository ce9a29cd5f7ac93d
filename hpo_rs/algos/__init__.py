"""Trainer adapters behind one protocol."""
