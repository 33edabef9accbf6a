"""Accuracy report of the EMG classifier, laid out like the paper's Table 1 (system C).

A scripted session is a sequence of trials, each a contraction of a chosen class (or rest) held
for a while with rest between. The class a trial is counted for is the first command the event
filter emits during it: the right class is correct, another class an error, none a
no-detection (for a rest trial, any command is an error and none is correct).
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass

from ambidex.errors import SkillError
from skills.operator.emg_classes import EmgClass


@dataclass(frozen=True)
class Trial:
    """One scripted contraction (or rest) of the session.

    Attributes:
        emg_class: what the operator was asked to do.
        start_s: start of the contraction [s].
        end_s: end of the contraction [s].
    """

    emg_class: EmgClass
    start_s: float
    end_s: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "emg_class", EmgClass(self.emg_class))
        if self.end_s <= self.start_s:
            raise SkillError(f"trial ends at {self.end_s} s, not after its start {self.start_s} s")


def contraction_session(
    classes: Sequence[EmgClass], hold_s: float = 2.0, rest_s: float = 2.0, start_s: float = 1.0
) -> tuple[list[tuple[float, EmgClass]], list[Trial]]:
    """A schedule of class changes and its trials: each class held ``hold_s`` [s], then rest."""
    if hold_s <= 0 or rest_s <= 0:
        raise SkillError(f"hold_s and rest_s must be > 0, got {hold_s}, {rest_s}")
    schedule: list[tuple[float, EmgClass]] = [(0.0, EmgClass.REST)]
    trials: list[Trial] = []
    t = start_s
    for c in classes:
        schedule.append((t, c))
        schedule.append((t + hold_s, EmgClass.REST))
        trials.append(Trial(c, t, t + hold_s))
        t += hold_s + rest_s
    return schedule, trials


@dataclass(frozen=True)
class AccuracyRow:
    """Counts for one class.

    Attributes:
        emg_class: the commanded class.
        trials: number of trials.
        correct: trials whose first command was right (for rest: no command).
        errors: trials whose first command was another class.
        no_detections: contraction trials with no command.
    """

    emg_class: EmgClass
    trials: int
    correct: int
    errors: int
    no_detections: int

    @property
    def accuracy(self) -> float:
        """correct / trials, in [0, 1] (1 for no trials)."""
        return self.correct / self.trials if self.trials else 1.0


@dataclass(frozen=True)
class AccuracyReport:
    """Per-class rows and the totals."""

    rows: tuple[AccuracyRow, ...]

    @property
    def trials(self) -> int:
        """All trials."""
        return sum(r.trials for r in self.rows)

    @property
    def correct(self) -> int:
        """All correct trials."""
        return sum(r.correct for r in self.rows)

    @property
    def accuracy(self) -> float:
        """Overall accuracy in [0, 1]."""
        return self.correct / self.trials if self.trials else 1.0

    def row(self, emg_class: EmgClass) -> AccuracyRow:
        """The row of one class."""
        for r in self.rows:
            if r.emg_class == emg_class:
                return r
        raise SkillError(f"no trials of class '{emg_class}' in the report")

    def to_markdown(self) -> str:
        """The table as Markdown: class, trials, correct, errors, no detection, accuracy."""
        lines = [
            "| class | trials | correct | errors | no detection | accuracy |",
            "|---|---|---|---|---|---|",
        ]
        for r in self.rows:
            lines.append(
                f"| {r.emg_class.value} | {r.trials} | {r.correct} | {r.errors} | "
                f"{r.no_detections} | {100 * r.accuracy:.1f} % |"
            )
        lines.append(f"| all | {self.trials} | {self.correct} | | | {100 * self.accuracy:.1f} % |")
        return "\n".join(lines)


def score_session(
    trials: Sequence[Trial], commands: Sequence[tuple[float, EmgClass]], grace_s: float = 0.5
) -> AccuracyReport:
    """Score the commands a decoder emitted against the scripted trials.

    Args:
        trials: the scripted session.
        commands: (decision time [s], class) of every command emitted, in time order.
        grace_s: a command up to this long after a trial's end still counts for it [s]
            (one decision window).
    """
    outcomes: dict[EmgClass, Counter[str]] = {}
    for trial in trials:
        seen = [k for t, k in commands if trial.start_s <= t < trial.end_s + grace_s]
        if trial.emg_class == EmgClass.REST:
            outcome = "errors" if seen else "correct"
        elif not seen:
            outcome = "no_detections"
        else:
            outcome = "correct" if seen[0] == trial.emg_class else "errors"
        outcomes.setdefault(trial.emg_class, Counter())[outcome] += 1
    rows = tuple(
        AccuracyRow(
            k,
            trials=sum(outcomes[k].values()),
            correct=outcomes[k]["correct"],
            errors=outcomes[k]["errors"],
            no_detections=outcomes[k]["no_detections"],
        )
        for k in EmgClass
        if k in outcomes
    )
    return AccuracyReport(rows)
