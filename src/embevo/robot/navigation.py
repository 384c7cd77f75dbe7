"""The navigation control (section 2.2): a RAM network configured from the chromosome."""

from __future__ import annotations

import numpy as np

from embevo.ramnet import NetworkSpec, compile_tables


class NavigationControl:
    """Maps the sensor module's 16-line code to a command through the RAM network.

    The network is compiled to its 2^16-entry table on first use after each
    reconfiguration; `load_table` accepts a table compiled elsewhere (in a batch).
    """

    def __init__(self, spec: NetworkSpec, connectivity: np.ndarray) -> None:
        self.spec, self.connectivity = spec, connectivity
        self._bits: np.ndarray | None = None
        self._table: np.ndarray | None = None

    def reconfigure(self, network_bits: np.ndarray) -> None:
        """Write new neuron contents; the old table is discarded."""
        self._bits = np.array(network_bits, dtype=np.uint8)
        self._table = None

    def __getstate__(self) -> dict:
        return {**self.__dict__, "_table": None}

    def load_table(self, table: np.ndarray) -> None:
        self._table = np.asarray(table, dtype=np.uint8)

    @property
    def table(self) -> np.ndarray:
        if self._table is None:
            if self._bits is None:
                raise RuntimeError("the navigation control has not been configured")
            self._table = compile_tables(self.spec, self.connectivity, self._bits)
        return self._table

    def command(self, code: int) -> int:
        return int(self.table[code])
