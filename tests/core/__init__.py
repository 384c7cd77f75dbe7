"""Tests of the pure core: the modules at the top of embevo/."""
