"""Helpers shared by test modules in more than one file (datasets, reference readers, byte-level
edits of recordings): plain functions, imported as ``tests.helpers.<topic>``. Fixtures live in the
conftest.py files instead; a test module never imports another test module."""
