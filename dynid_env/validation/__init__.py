"""Stage 7, validation: torque prediction of an identified model on another recording."""

__all__: list[str] = []
