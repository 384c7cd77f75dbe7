"""Tests of embevo/radio/."""
