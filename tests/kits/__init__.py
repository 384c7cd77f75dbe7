"""What the tests share: helpers that run commands, brokers, worlds, dashboards,
mating seasons and runs, and that damage stores."""
