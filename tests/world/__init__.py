"""Tests of embevo/world/."""
