"""Tests of embevo/monitor/."""
