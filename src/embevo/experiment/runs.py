"""Which kind of run a config makes: the chapter's embedded GA (`runner.Run`) or a central
baseline (`central_run.CentralRun`, a config with `[central]`). Everything that starts or
resumes a run goes through here."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from embevo.experiment.central_run import CentralRun
from embevo.experiment.config import Config, ConfigError, parse_config
from embevo.experiment.runner import Run, RunError
from embevo.monitor.store import STORE_NAME, Store


def run_kind(config: Config) -> type[Run]:
    """The class that runs `config`."""
    return CentralRun if config.central is not None else Run


def start_run(config: Config, out: Path, force: bool = False, provenance: dict | None = None,
              replicates: Sequence[int] | None = None) -> Run:
    """A new run of `config` in `out` (`Run.start`)."""
    return run_kind(config).start(config, out, force=force, provenance=provenance,
                                  replicates=replicates)


def resume_run(out: Path) -> Run:
    """The run in `out`, of the kind its stored config makes (`Run.resume`)."""
    path = Path(out) / STORE_NAME
    if not path.is_file():
        raise RunError(f"{out} holds no run ({STORE_NAME} is missing)")
    store = Store.open_readonly(path)
    try:
        config = parse_config(store.meta()["config"], str(path))
    except ConfigError as error:
        raise RunError(f"{error} (the stored config)") from None
    finally:
        store.close()
    return run_kind(config).resume(out)
