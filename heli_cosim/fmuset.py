"""One object that opens the FMUs of a build and hands out masters.

:class:`FmuSet` maps model names to ``.fmu`` paths of one FMI version
(2.0 or 3.0), extracts each FMU the first time it is needed (and only
then), checks that the file holds the model it is named for, of that
version, and keeps one :class:`~heli_cosim.master.Master` per
controller, whose instances are reused across runs.  Closing the set frees
every instance and removes every extracted folder, and the folder of a set
made from file contents.
"""

from __future__ import annotations

from pathlib import Path
from typing import Dict, Mapping, Optional

from . import scratch
from .errors import FmuLoadError
from .fmu import FmuFile
from .master import Master, ProgressCallback, RunResult
from .names import DEFAULT_CONTROLLER, DEFAULT_FMI_VERSION, PLANT_FMU
from .scenario import Scenario, fmi_version_problem

__all__ = ["FmuSet", "simulate"]


class FmuSet:
    """The FMU files at ``paths`` (``{model name: path}``), FMI 2.0 or FMI 3.0
    FMUs as ``fmi_version`` says: a file of the other version is an
    :class:`~heli_cosim.errors.FmuLoadError` naming it and both versions."""

    def __init__(self, paths: Mapping[str, Path], fmi_version: int = DEFAULT_FMI_VERSION):
        if fmi_version_problem(fmi_version):
            raise ValueError(f"FMI version must be 2 or 3, got {fmi_version!r}")
        self.fmi_version = fmi_version
        self.paths: Dict[str, Path] = {name: Path(p) for name, p in paths.items()}
        self._files: Dict[str, FmuFile] = {}
        self._masters: Dict[str, Master] = {}
        self._owned_folder: Optional[Path] = None  # removed on close

    @classmethod
    def from_blobs(cls, blobs: Mapping[str, bytes], folder: Optional[Path] = None,
                   fmi_version: int = DEFAULT_FMI_VERSION) -> "FmuSet":
        """A set of FMI ``fmi_version`` FMUs from their file contents (what a
        sweep worker receives), written once into ``folder``; by default into a
        new private temporary folder that the set owns and removes on
        :meth:`close`."""
        owned = folder is None
        folder = scratch.private_folder("fmus_") if owned else Path(folder)
        try:
            paths = {}
            for name, blob in blobs.items():
                paths[name] = folder / f"{name}.fmu"
                paths[name].write_bytes(blob)
        except BaseException:
            if owned:
                scratch.remove(folder)
            raise
        fmus = cls(paths, fmi_version)
        fmus._owned_folder = folder if owned else None
        return fmus

    def file(self, name: str) -> FmuFile:
        """The opened FMU of model ``name`` (:class:`~heli_cosim.errors.FmuLoadError`
        when it is missing, unreadable, of another model or of another FMI version)."""
        if name not in self._files:
            if name not in self.paths:
                raise FmuLoadError(f"no {name}.fmu in this build (run 'heli-cosim build')")
            self._files[name] = FmuFile(self.paths[name], name, fmi_version=self.fmi_version)
        return self._files[name]

    def sections(self, controller: str = DEFAULT_CONTROLLER) -> Dict[str, FmuFile]:
        """``{"plant": ..., "controller": ...}``: the files behind a scenario's sections."""
        return {"plant": self.file(PLANT_FMU), "controller": self.file(controller)}

    def master(self, controller: str = DEFAULT_CONTROLLER) -> Master:
        """The master of ``controller`` with the plant, created once."""
        if controller not in self._masters:
            self._masters[controller] = Master(self.file(controller), self.file(PLANT_FMU))
        return self._masters[controller]

    def close(self) -> None:
        for master in self._masters.values():
            master.close()
        for f in self._files.values():
            f.close()
        self._masters.clear()
        self._files.clear()
        if self._owned_folder is not None:
            scratch.remove(self._owned_folder)
            self._owned_folder = None

    def __enter__(self) -> "FmuSet":
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False


def simulate(scenario: Scenario, fmu_paths: Mapping[str, Path],
             progress: Optional[ProgressCallback] = None) -> RunResult:
    """Run one scenario on the FMUs of a build (``{model name: path}``, as
    :func:`heli_cosim.build.ensure_built` returns, of the scenario's
    ``fmi_version``); a convenience for scripts."""
    with FmuSet(fmu_paths, scenario.fmi_version) as fmus:
        return fmus.master(scenario.controller_fmu).run(scenario, progress)
