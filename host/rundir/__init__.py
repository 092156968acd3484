"""Run directory: frames.blf, signals.csv, events.jsonl, summary.json, plots/*.png."""
from host.rundir.writers import (
    RECORD_FILES,
    EventLog,
    RunDir,
    RunDirExistsError,
    SignalWriter,
    check_not_recorded,
    new_run_dir,
    recorded_files,
)

__all__ = ["RECORD_FILES", "EventLog", "RunDir", "RunDirExistsError", "SignalWriter", "check_not_recorded",
           "new_run_dir", "recorded_files"]
