"""The ``ambidex run`` arguments a sweep gives each of its trials: one record, held by both the
sweep (``executive.sweep.SweepSpec``) and every trial (``executive.sweep_trial.TrialSpec``)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class RunArguments:
    """What every trial of a sweep runs: the tree and the ``ambidex run`` options but the seed
    and the run directory (picklable: Ray tasks receive it inside their trial).

    Attributes:
        tree: tree file, as the child sees it from ``cwd`` [path].
        scene: ``--scene`` or None (the tree's).
        events: ``--events`` timeline file or None.
        overrides: ``--set NAME=VALUE`` items.
        scene_options: ``--scene-option KEY=VALUE`` items.
        max_time_s: ``--max-time`` [s] (simulated) or None.
        rate_hz: ``--rate`` [Hz] or None (the CLI's default).
        cwd: working directory of the child (relative tree and timeline paths resolve there).
    """

    tree: str
    scene: str | None = None
    events: str | None = None
    overrides: tuple[str, ...] = ()
    scene_options: tuple[str, ...] = ()
    max_time_s: float | None = None
    rate_hz: float | None = None
    cwd: str = "."

    def cli_options(self) -> list[str]:
        """The ``ambidex run`` options these arguments set (after ``run TREE``), in CLI form."""
        argv: list[str] = []
        if self.scene is not None:
            argv += ["--scene", self.scene]
        if self.events is not None:
            argv += ["--events", self.events]
        for item in self.overrides:
            argv += ["--set", item]
        for item in self.scene_options:
            argv += ["--scene-option", item]
        if self.max_time_s is not None:
            argv += ["--max-time", f"{self.max_time_s:g}"]
        if self.rate_hz is not None:
            argv += ["--rate", f"{self.rate_hz:g}"]
        return argv
