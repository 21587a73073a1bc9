"""Presentation: figures (Figure objects), file writers and the markdown reports."""
