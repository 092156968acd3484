"""The sequence language: TOML steps validated against a bench (``load_sequence``), never executed as code.
Step types are registered in ``host.sequence.registry`` (the built-in ones in ``host.run.steps``)."""
from host.sequence.schema import Ref, Sequence, Step
from host.sequence.validate import find_device, load_sequence, paired_loadcell, paired_motor

__all__ = ["STEP_TYPES", "Ref", "Sequence", "Step", "load_sequence", "find_device", "paired_motor",
           "paired_loadcell"]


def __getattr__(name: str):
    """``STEP_TYPES``: the registered step type names (read from the registry when asked)."""
    if name == "STEP_TYPES":
        import host.sequence.registry as registry

        return registry.types()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
