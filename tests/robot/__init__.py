"""Tests of embevo/robot/."""
