"""One robot's evolved controller as C99 for a microcontroller (and for a robot process).

`controller` holds what is exported (network size, connectivity, chromosome), `source`
writes it as C text, `bundle` adds the ATmega328P firmware around it, `toolchain` builds
and runs it (gcc for the host, avr-gcc and simavr for the microcontroller). It reads the
core only: what a robot is configured by, never how a run is recorded.
"""
