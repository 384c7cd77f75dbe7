"""Tests of embevo/experiment/."""
