"""Readers and writers: image sequences, plans and (later) foreign formats."""
