"""Tests of embevo/cli/."""
