"""The radio: frames with CRC-16, a simulated 1200 bit/s shared medium, transports."""
